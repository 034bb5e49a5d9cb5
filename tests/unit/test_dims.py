"""Dimensional analysis of expressions over the vocabulary."""

from __future__ import annotations

from fractions import Fraction

import pytest
import sympy as sp

from provesafe.dims import describe, dimension, require_dimension
from provesafe.errors import DimensionError
from provesafe.vocabulary import ACCEL, DIMENSIONLESS, LENGTH, SPEED, SYM, TIME, Dim

v, vL, a, h, d_min = (SYM[n] for n in ("v", "vL", "a", "h", "d_min"))
a_i, a_h = SYM["a_i"], SYM["a_h"]

D0 = (v**2 - vL**2) / (-2 * a) + (v - vL) * h - a * h**2 / 2 + d_min
D1_TERM = sp.Rational(3, 2) * (a_h - a_i) * h**2 * vL / (-a_i * h)


@pytest.mark.parametrize(("expr", "expected"), [
    (D0, LENGTH),
    (D1_TERM, LENGTH),
    (sp.sqrt(-2 * a * d_min), SPEED),
    (sp.Max(d_min, v * h), LENGTH),
    (sp.Min(v, vL), SPEED),
    (sp.Max(0, v - vL), SPEED),
    (sp.Abs(v - vL) * h, LENGTH),
    (v / h, ACCEL),
    (h, TIME),
    (sp.Rational(3, 2), DIMENSIONLESS),
    (sp.sqrt(2) * sp.pi, DIMENSIONLESS),
    (sp.sqrt(v * h), Dim(Fraction(1, 2), Fraction(0))),
    (sp.cos(v / vL) * d_min, LENGTH),
    (sp.exp(-h * v / d_min), DIMENSIONLESS),
    (sp.atan2(v, vL), DIMENSIONLESS),
])
def test_dimension_of_expression(expr: sp.Expr, expected: Dim) -> None:
    """An expression has the dimension its terms give it."""
    assert expected == dimension(expr)


def test_sum_of_speed_and_time_names_both_terms() -> None:
    """Adding a speed and a time is refused, naming both terms and their dimensions."""
    with pytest.raises(DimensionError) as info:
        dimension(v + h, field="D0", source="variant.toml")
    message = info.value.message
    assert "v [m s^-1]" in message
    assert "h [s]" in message
    assert "have different dimensions" in message
    assert ("D0", "variant.toml") == (info.value.field, info.value.source)


def test_inconsistent_distance_names_offending_term() -> None:
    """A distance with one term in m/s names that term."""
    with pytest.raises(DimensionError) as info:
        dimension(D0 + v)
    assert "v [m s^-1]" in info.value.message
    assert "[m]" in info.value.message


def test_max_of_length_and_speed_is_refused() -> None:
    """Max of a length and a speed is refused."""
    with pytest.raises(DimensionError, match=r"arguments of Max .* have different dimensions"):
        dimension(sp.Max(d_min, v))


def test_cos_of_dimensional_argument_is_refused() -> None:
    """The argument of cos must be dimensionless."""
    with pytest.raises(DimensionError) as info:
        dimension(sp.cos(v / h))
    assert "the argument of cos must be dimensionless but is m s^-2" == info.value.message


def test_constant_term_takes_the_dimension_it_is_added_to() -> None:
    """A bare constant in a sum or Max is read in SI units of the other terms."""
    assert SPEED == dimension(v + 1)
    assert LENGTH == dimension(D0 + 1)
    assert LENGTH == dimension(sp.Max(2, d_min))
    require_dimension(sp.Integer(5), LENGTH, field="distances.D0")
    with pytest.raises(DimensionError, match="different dimensions"):
        dimension(v + h + 1)


@pytest.mark.parametrize("expr", [v**h, 2**v, sp.Eq(v, vL), sp.Function("f")(v), sp.zoo * v])
def test_expression_without_rule_is_refused(expr: sp.Basic) -> None:
    """A construct without a dimension rule is refused."""
    with pytest.raises(DimensionError):
        dimension(expr)


def test_unknown_symbol_is_refused() -> None:
    """A symbol missing from the dimension table is refused with a hint."""
    with pytest.raises(DimensionError, match="the symbol q has no known dimension"):
        dimension(sp.Symbol("q") * h)


def test_custom_dimension_table() -> None:
    """A symbol is looked up by name in a given table."""
    k = sp.Symbol("k", integer=True)
    dims = {"k": DIMENSIONLESS, "vL": SPEED, "a": ACCEL, "h": TIME}
    assert SPEED == dimension(vL + (k + 1) * a * h, dims=dims)
    with pytest.raises(DimensionError):
        dimension(v, dims=dims)


def test_require_dimension_accepts_and_refuses() -> None:
    """A field of the required dimension passes; another names both dimensions."""
    require_dimension(D0, LENGTH, field="distances.D0")
    with pytest.raises(DimensionError) as info:
        require_dimension(v * h / h, LENGTH, field="distances.D0", source="v.toml")
    assert "distances.D0 must be a length (m) but is a speed (m s^-1)" == info.value.message
    assert ("distances.D0", "v.toml") == (info.value.field, info.value.source)


def test_describe() -> None:
    """Dimensions are named in words where they have a common name."""
    assert "a length (m)" == describe(LENGTH)
    assert "an acceleration (m s^-2)" == describe(ACCEL)
    assert "dimensionless" == describe(DIMENSIONLESS)
    assert "of dimension m^2" == describe(LENGTH * LENGTH)
