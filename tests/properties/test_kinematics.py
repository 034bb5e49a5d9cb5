"""Properties of the motion model of eq. (1): limits, exactness and vectorisation."""

from __future__ import annotations

import math
import warnings
from fractions import Fraction

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.kinematics import SpeedRange, UnicycleState, speed_bounds, step_1d, step_unicycle

positions = st.floats(-1e3, 1e3)
headings = st.floats(-math.pi, math.pi)
speeds = st.floats(0.0, 50.0)
periods = st.floats(0.01, 1.0)
small_rates = st.floats(1e-6, 1e-2).flatmap(lambda w: st.sampled_from([w, -w]))

exact = st.fractions(min_value=-100, max_value=100, max_denominator=1000)
exact_speeds = st.fractions(min_value=0, max_value=50, max_denominator=1000)
exact_rates = st.one_of(st.just(Fraction(0)), st.fractions(min_value=-3, max_value=3, max_denominator=1000))
exact_periods = st.fractions(min_value=Fraction(1, 100), max_value=1, max_denominator=1000)


def _close(expected: float, actual: float, tol: float) -> bool:
    return abs(expected - actual) <= tol * max(1.0, abs(expected))


# -- examples -----------------------------------------------------------------------------

def test_quarter_turn_is_exact() -> None:
    """A quarter circle of arc length 1 ends at (2/pi, 2/pi) heading pi/2."""
    end = step_unicycle(UnicycleState(0, 0, 0), 1, sp.pi / 2, 1)
    assert (2 / sp.pi, 2 / sp.pi, sp.pi / 2) == tuple(sp.simplify(c) for c in (end.x, end.y, end.theta))


def test_straight_step_for_zero_turn_rate() -> None:
    """With omega == 0 the pose advances along the heading and the heading is kept."""
    end = step_unicycle(UnicycleState(1.0, 2.0, 0.5), 10.0, 0.0, 0.1)
    assert UnicycleState(1.0 * math.cos(0.5) + 1.0, 1.0 * math.sin(0.5) + 2.0, 0.5) == end


def test_exact_inputs_give_sympy_results() -> None:
    """Fraction inputs give sympy results without floats; heading and 1-D step stay rational."""
    end = step_unicycle(UnicycleState(Fraction(1), Fraction(2), Fraction(1, 3)), Fraction(5), Fraction(1, 2),
                        Fraction(1, 10))
    assert all(isinstance(c, sp.Basic) and not c.atoms(sp.Float) for c in (end.x, end.y, end.theta))
    assert sp.Rational(1, 3) + sp.Rational(1, 20) == end.theta
    assert Fraction(7, 2) == step_1d(Fraction(1), Fraction(5), Fraction(1, 2))


def test_symbolic_turn_rate_uses_sinc_form() -> None:
    """A symbolic omega that may be zero gives a form that is right at omega == 0 too."""
    w = sp.Symbol("w", real=True)
    end = step_unicycle(UnicycleState(0, 0, 0), 3, w, 2)
    assert 6 == end.x.subs(w, 0)
    assert 0 == end.y.subs(w, 0)


def test_speed_bounds_examples() -> None:
    """Eqs. (3)-(4): braking stops at zero and acceleration stops at v_max."""
    assert SpeedRange(Fraction(0), Fraction(2)) == speed_bounds(Fraction(1), Fraction(-8), Fraction(2),
                                                                Fraction(30), Fraction(1, 2))
    assert SpeedRange(Fraction(49, 2), Fraction(30)) == speed_bounds(Fraction(29), Fraction(-9), Fraction(4),
                                                                     Fraction(30), Fraction(1, 2))


# -- properties ---------------------------------------------------------------------------

@settings(max_examples=200)
@given(positions, positions, headings, speeds, small_rates, periods)
def test_turn_converges_to_straight_step(x: float, y: float, theta: float, v: float, omega: float,
                                         h: float) -> None:
    """As omega -> 0 the unicycle step approaches the straight step, within an explicit bound.

    With u = omega h / 2 and sinc(u) = sin(u)/u,
    x_turn - x_straight = v h (sinc(u) cos(theta + u) - cos theta), and
    |sinc(u) - 1| <= u^2/6 and |cos(theta + u) - cos(theta)| <= |u| give
    |dx|, |dy| <= v h (|omega| h / 2 + omega^2 h^2 / 24) = C |omega| with C = v h^2 (1/2 + |omega| h / 24).
    """
    start = UnicycleState(x, y, theta)
    turning = step_unicycle(start, v, omega, h)
    straight = step_unicycle(start, v, 0.0, h)
    bound = v * h * h * (0.5 + abs(omega) * h / 24) * abs(omega)
    slack = 1e-12 * (1 + abs(x) + abs(y) + v * h)
    assert abs(turning.x - straight.x) <= bound + slack
    assert abs(turning.y - straight.y) <= bound + slack
    assert abs((turning.theta - straight.theta) - omega * h) <= 1e-12 * (1 + abs(theta))


@settings(max_examples=100, deadline=None)
@given(exact, exact, exact, exact_speeds, exact_rates, exact_periods, st.booleans())
def test_exact_step_agrees_with_numpy(x: Fraction, y: Fraction, theta: Fraction, v: Fraction,
                                      omega: Fraction, h: Fraction, as_sympy: bool) -> None:
    """The exact unicycle step (Fraction or sympy inputs) agrees with numpy floats within 1e-9."""
    inputs = (x, y, theta, v, omega, h)
    if as_sympy:
        inputs = tuple(sp.Rational(q.numerator, q.denominator) for q in inputs)  # type: ignore[assignment]
    ex, ey, etheta, ev, eomega, eh = inputs
    exact_end = step_unicycle(UnicycleState(ex, ey, etheta), ev, eomega, eh)
    floats = [np.array([float(q)]) for q in (x, y, theta, v, omega, h)]
    float_end = step_unicycle(UnicycleState(*floats[:3]), *floats[3:])
    pairs = zip(exact_end.__dict__.values(), float_end.__dict__.values(), strict=True)
    for exact_value, float_value in pairs:
        assert isinstance(exact_value, sp.Basic)
        assert _close(float(sp.N(exact_value, 30)), float(float_value[0]), 1e-9)
    assert sp.Rational(omega * h + theta) == exact_end.theta


@settings(max_examples=200)
@given(exact, exact, exact_periods)
def test_step_1d_exact_agrees_with_numpy(x: Fraction, v: Fraction, h: Fraction) -> None:
    """step_1d is exact for Fractions and agrees with numpy floats within 1e-12 of the magnitude."""
    exact_end = step_1d(x, v, h)
    float_end = step_1d(np.array([float(x)]), np.array([float(v)]), float(h))
    assert isinstance(exact_end, Fraction)
    assert x + v * h == exact_end
    scale = max(1.0, abs(float(x)), abs(float(v * h)))
    assert abs(float(exact_end) - float(float_end[0])) <= 1e-12 * scale


bounds_rows = st.tuples(
    st.fractions(min_value=0, max_value=40, max_denominator=100),     # v_prev
    st.fractions(min_value=-10, max_value=-1, max_denominator=100),   # a_min
    st.fractions(min_value=0, max_value=5, max_denominator=100),      # a_max
    st.fractions(min_value=1, max_value=40, max_denominator=100),     # v_max
    st.fractions(min_value=Fraction(1, 100), max_value=1, max_denominator=100),  # h
)


@settings(max_examples=100)
@given(st.lists(bounds_rows, min_size=1, max_size=20))
def test_speed_bounds_fraction_matches_numpy(rows: list[tuple[Fraction, ...]]) -> None:
    """speed_bounds on Fractions equals the numpy evaluation elementwise, and follows eqs. (3)-(4)."""
    columns = [np.array([float(row[i]) for row in rows]) for i in range(5)]
    vectorised = speed_bounds(*columns)
    for i, (v_prev, a_min, a_max, v_max, h) in enumerate(rows):
        scalar = speed_bounds(v_prev, a_min, a_max, v_max, h)
        assert isinstance(scalar.lower, Fraction)
        assert isinstance(scalar.upper, Fraction)
        assert max(Fraction(0), v_prev + a_min * h) == scalar.lower
        assert min(v_max, v_prev + a_max * h) == scalar.upper
        assert _close(float(scalar.lower), float(vectorised.lower[i]), 1e-12)
        assert _close(float(scalar.upper), float(vectorised.upper[i]), 1e-12)


rates = st.one_of(st.just(0.0), st.sampled_from([1.0, -1.0, 0.5]), st.floats(-2.0, 2.0), small_rates)
unicycle_rows = st.tuples(positions, positions, headings, speeds, rates, periods)


@settings(max_examples=100)
@given(st.lists(unicycle_rows, min_size=1, max_size=30), st.lists(st.booleans(), min_size=30, max_size=30))
def test_vectorised_step_matches_scalar_without_warnings(rows: list[tuple[float, ...]],
                                                         zero_mask: list[bool]) -> None:
    """The numpy step equals the scalar step elementwise (omega == 0 included) and warns about nothing."""
    rows = [row[:4] + ((0.0,) if zero else (row[4],)) + row[5:]
            for row, zero in zip(rows, zero_mask, strict=False)]
    columns = [np.array([row[i] for row in rows]) for i in range(6)]
    with warnings.catch_warnings(), np.errstate(divide="raise", over="raise", invalid="raise"):
        warnings.simplefilter("error")
        end = step_unicycle(UnicycleState(*columns[:3]), *columns[3:])
    for i, (x, y, theta, v, omega, h) in enumerate(rows):
        scalar = step_unicycle(UnicycleState(x, y, theta), v, omega, h)
        tol = 1e-12 * (1 + abs(x) + abs(y) + v * h)
        assert abs(scalar.x - end.x[i]) <= tol
        assert abs(scalar.y - end.y[i]) <= tol
        assert abs(scalar.theta - end.theta[i]) <= 1e-12 * (1 + abs(theta))
        if omega == 0.0:
            assert theta == end.theta[i]
            assert v * h * np.cos(theta) + x == end.x[i]


@pytest.mark.parametrize("omega", [0.0, 1e-300, 5e-324, -5e-324])
def test_tiny_turn_rates_do_not_divide_by_zero(omega: float) -> None:
    """A turn rate that underflows gives the straight step, in numpy and in scalar floats."""
    with warnings.catch_warnings(), np.errstate(divide="raise", over="raise", invalid="raise"):
        warnings.simplefilter("error")
        vector = step_unicycle(UnicycleState(np.array([0.0]), 0.0, 0.3), 10.0, np.array([omega]), 0.5)
        scalar = step_unicycle(UnicycleState(0.0, 0.0, 0.3), 10.0, omega, 0.5)
    assert math.isclose(5 * math.cos(0.3), vector.x[0], rel_tol=1e-15)
    assert math.isclose(5 * math.cos(0.3), scalar.x, rel_tol=1e-15)
    assert math.isclose(5 * math.sin(0.3), scalar.y, rel_tol=1e-15)
