"""Ball enclosures: decided comparisons, Undecided on overlap, rigorous bounds, text round trip."""

from __future__ import annotations

import math
from fractions import Fraction as F

import pytest
from hypothesis import given
from hypothesis import strategies as st

from provesafe import ball
from provesafe.ball import Ball, Undecided, certainly, precision, rmax, rmin
from provesafe.compile import exact_function
from provesafe.kinematics import UnicycleState, step_unicycle, step_unicycle_enclosed
from provesafe.vocabulary import SYM


def third() -> Ball:
    with precision():
        return Ball(F(1, 3))


def test_decided_comparisons() -> None:
    """Disjoint enclosures compare like their real values, mixed with Fractions, ints and floats."""
    b = third()
    assert b < F(1, 2) and b > 0 and b <= 1 and b >= 0.25
    assert not (b > F(1, 2))
    assert b != F(1, 2)


def test_overlapping_enclosures_are_undecided() -> None:
    """A comparison with a value inside the ball raises Undecided; certainly() reads it as False."""
    b = third()
    with pytest.raises(Undecided):
        _ = b < F(1, 3)
    with pytest.raises(Undecided):
        _ = b == F(1, 3)
    assert not certainly(lambda: b >= F(1, 3))


def test_exact_points_compare_exactly() -> None:
    """A ball of an exact binary value equals that value."""
    assert Ball(F(1, 4)) == F(1, 4)
    assert not (Ball(F(1, 4)) < F(1, 4))


def test_rmin_encloses_without_deciding() -> None:
    """rmin of overlapping values needs no order: the result encloses the minimum."""
    b = third()
    m = rmin(b, F(1, 3))
    assert isinstance(m, Ball)
    assert m.lower <= F(1, 3) <= m.upper
    assert F(2) == rmax([F(1), F(2)])


def test_division_by_an_enclosure_of_zero_is_undecided() -> None:
    """1/b is undecided when b's enclosure contains 0."""
    with precision():
        tiny = Ball(F(1, 3)) - F(1, 3)
    with pytest.raises(Undecided):
        _ = 1 / tiny


@given(st.fractions(min_value=-100, max_value=100, max_denominator=10**6))
def test_bounds_contain_the_value(q: F) -> None:
    """lower <= q <= upper, also after outward rounding to 30 digits, and the text round trip keeps that."""
    with precision():
        b = Ball(q) * 3 / 3
    lo, hi = b.bounds()
    assert b.lower <= q <= b.upper
    assert lo <= b.lower and b.upper <= hi
    back = Ball.parse(b.text())
    assert back.lower <= q <= back.upper


def test_trigonometry_encloses_math() -> None:
    """sin and cos of a rational are balls containing the float values (to float accuracy), exact at 0."""
    with precision():
        s, c = ball.sin(F(1, 2)), ball.cos(F(1, 2))
    assert isinstance(s, Ball) and isinstance(c, Ball)
    assert abs(float(s) - math.sin(0.5)) < 1e-15 and abs(float(c) - math.cos(0.5)) < 1e-15
    assert s.width < 1e-70
    assert F(0) == ball.sin(F(0)) and F(1) == ball.cos(F(0)) and F(1) == ball.sinc(F(0))


def test_precision_is_restored() -> None:
    """precision() raises python-flint's working precision only inside the block."""
    from flint import ctx

    before = ctx.prec
    with precision(300):
        assert ctx.prec >= 300
    assert before == ctx.prec


def test_unicycle_enclosure_contains_the_float_step() -> None:
    """eq. (1) on enclosures agrees with the float step; straight motion at heading 0 stays exact."""
    with precision():
        st_ = UnicycleState(F(0), F(0), F(0))
        out = step_unicycle_enclosed(st_, F(10), F(3, 10), F(1, 100))
        straight = step_unicycle_enclosed(st_, F(10), F(0), F(1, 100))
    flt = step_unicycle(UnicycleState(0.0, 0.0, 0.0), 10.0, 0.3, 0.01)
    assert abs(float(out.x) - flt.x) < 1e-15 and abs(float(out.y) - flt.y) < 1e-15
    assert F(3, 1000) == out.theta
    assert (F(1, 10), F(0), F(0)) == (straight.x, straight.y, straight.theta)


def test_exact_function_accepts_balls() -> None:
    """A compiled exact formula evaluated on a ball gives a ball enclosing the value."""
    v = SYM["v"]
    fn = exact_function(v ** 2 / 2 + v, ["v"])
    assert F(3, 2) == fn(F(1))
    with precision():
        out = fn(third())
    assert isinstance(out, Ball)
    assert out.lower <= F(1, 18) + F(1, 3) <= out.upper


def test_bounds_are_tight_outside_the_precision_block() -> None:
    """Exact bounds read after the computation (python-flint back at 53 bits) keep the ball's tightness."""
    b = third()
    lo, hi = b.bounds()
    assert lo <= F(1, 3) <= hi
    assert hi - lo <= F(2, 10**30)
    assert b.upper - b.lower < F(1, 10**70)
