"""Interval arithmetic: outward-rounded float bounds contain the exact rational value."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from provesafe.certify import exact
from provesafe.certify.interval import Interval, evaluate, fraction_enclosure
from provesafe.compile import exact_function

x, y = sp.symbols("x y", real=True)
EXPRS = [
    x**2 / 16 + x / 100 - y**2 / 16 - y / 100 + sp.Rational(5001, 2500),
    sp.Max(0, x - sp.Rational(2, 25)) ** 2 / 12 - sp.Max(0, y - sp.Rational(3, 50)) / 50,
    (x - y) ** 3 * sp.Rational(1, 3) - sp.Abs(x * y - 1) + sp.Min(x, 2 * y),
]
rationals = st.fractions(min_value=-50, max_value=50, max_denominator=10**6)


@given(st.sampled_from(EXPRS), rationals, rationals, rationals, rationals)
def test_interval_contains_exact_value(expr, a, b, c, d):
    """The interval bound over a box contains the exact value at every corner and the centre."""
    (xl, xh), (yl, yh) = sorted((a, b)), sorted((c, d))
    env = {"x": Interval(np.array([fraction_enclosure(xl)[0]]), np.array([fraction_enclosure(xh)[1]])),
           "y": Interval(np.array([fraction_enclosure(yl)[0]]), np.array([fraction_enclosure(yh)[1]]))}
    iv = evaluate(expr, env)
    f = exact_function(expr, ["x", "y"])
    for px, py in [(xl, yl), (xl, yh), (xh, yl), (xh, yh), ((xl + xh) / 2, (yl + yh) / 2)]:
        value = f(px, py)
        assert Fraction(float(iv.lo[0])) <= value <= Fraction(float(iv.hi[0]))


@given(st.sampled_from(EXPRS), rationals, rationals, rationals, rationals)
def test_exact_lower_bound_is_below_the_values(expr, a, b, c, d):
    """The exact lower bound (monotone corners, concavity, exact intervals) is below every value."""
    (xl, xh), (yl, yh) = sorted((a, b)), sorted((c, d))
    cell = ((xl, xh), (yl, yh))
    piece = exact.exact_case(expr, ["x", "y"], cell)
    lo = exact.lower_bound(piece, ["x", "y"], cell).lo
    f = exact_function(expr, ["x", "y"])
    for px, py in [(xl, yl), (xl, yh), (xh, yl), (xh, yh), ((xl + xh) / 2, (yl + yh) / 2)]:
        assert lo <= f(px, py)


def test_constant_enclosure_is_exact_for_floats():
    """A rational that is a float is enclosed by itself; 1/10 by its two float neighbours."""
    assert (0.5, 0.5) == fraction_enclosure(Fraction(1, 2))
    lo, hi = fraction_enclosure(Fraction(1, 10))
    assert Fraction(lo) < Fraction(1, 10) < Fraction(hi)
