"""Dimensional analysis of sympy expressions over the vocabulary.

:func:`dimension` returns the SI dimension (a :class:`~provesafe.vocabulary.Dim`, i.e. the
exponents of m and s) of an expression, and raises
:class:`~provesafe.errors.DimensionError` when the expression adds, compares or takes the
cosine of quantities whose dimensions do not allow it.  :func:`require_dimension` checks a
field against the dimension it must have (e.g. a safe distance must be a length).

Rules: numbers are dimensionless; a symbol has the dimension the vocabulary gives its name;
the terms of a sum and the arguments of Max / Min must share one dimension (a constant fits
any dimension: it is read in SI units of what it is added to, so ``Max(0, v - vL)`` is a speed and
``D0 + 1`` adds one metre); a product multiplies dimensions; a power
needs a rational exponent (``sqrt`` is the power 1/2); ``Abs`` keeps the dimension of its
argument; ``exp``, ``log`` and the (inverse) trigonometric and hyperbolic functions need a
dimensionless argument and are dimensionless; ``atan2(y, x)`` needs y and x of one dimension.
Anything else is rejected.
"""

from __future__ import annotations

from collections.abc import Mapping
from fractions import Fraction

import sympy as sp
from sympy.functions.elementary.hyperbolic import HyperbolicFunction
from sympy.functions.elementary.trigonometric import InverseTrigonometricFunction, TrigonometricFunction

from provesafe.errors import DimensionError, did_you_mean
from provesafe.vocabulary import ACCEL, DIMENSIONLESS, LENGTH, SPEED, SYMBOLS, TIME, Dim

__all__ = ["describe", "dimension", "require_dimension"]

_VOCABULARY_DIMS: dict[str, Dim] = {name: dim for name, (dim, _meaning) in SYMBOLS.items()}

_NAMED: dict[Dim, str] = {
    LENGTH: "a length",
    TIME: "a time",
    SPEED: "a speed",
    ACCEL: "an acceleration",
}

#: functions whose argument must be dimensionless and whose value is dimensionless
_TRANSCENDENTAL: tuple[type, ...] = (TrigonometricFunction, InverseTrigonometricFunction,
                                     HyperbolicFunction, sp.exp, sp.log)


def describe(dim: Dim) -> str:
    """A dimension in words, e.g. ``a length (m)`` or ``of dimension m^2``."""
    if dim == DIMENSIONLESS:
        return "dimensionless"
    if dim in _NAMED:
        return f"{_NAMED[dim]} ({dim})"
    return f"of dimension {dim}"


def dimension(expr: sp.Expr, *, field: str = "expression", source: str | None = None,
              dims: Mapping[str, Dim] | None = None) -> Dim:
    """The SI dimension of *expr*; a Symbol is looked up by its name in *dims*.

    *dims* defaults to the vocabulary (:data:`provesafe.vocabulary.SYMBOLS`).  *field* and
    *source* say where the expression came from and are carried by the error.

    Raises :class:`~provesafe.errors.DimensionError` when the expression is not dimensionally
    consistent, uses a symbol not in *dims*, or uses a construct without a dimension rule.
    """
    table = _VOCABULARY_DIMS if dims is None else dims
    return _Analysis(expr, field=field, source=source, dims=table).dim(expr)


def require_dimension(expr: sp.Expr, expected: Dim, *, field: str, source: str | None = None,
                      dims: Mapping[str, Dim] | None = None) -> None:
    """Raise :class:`~provesafe.errors.DimensionError` unless *expr* has dimension *expected*."""
    actual = dimension(expr, field=field, source=source, dims=dims)
    if actual != expected and not (isinstance(expr, sp.Expr) and expr.is_number):
        raise DimensionError(
            f"{field} must be {describe(expected)} but is {describe(actual)}",
            source=source, field=field, value=sp.sstr(expr),
            hint="Check the units of every term (distances in m, speeds in m/s, "
                 "accelerations in m/s^2, times in s).")


class _Analysis:
    def __init__(self, whole: sp.Expr, *, field: str, source: str | None,
                 dims: Mapping[str, Dim]) -> None:
        self.whole = whole
        self.field = field
        self.source = source
        self.dims = dims

    def _error(self, message: str, hint: str | None = None) -> DimensionError:
        return DimensionError(
            message, source=self.source, field=self.field, value=sp.sstr(self.whole),
            hint=hint or "Check the units of every term (distances in m, speeds in m/s, "
                         "accelerations in m/s^2, times in s).")

    def dim(self, expr: sp.Basic) -> Dim:
        if isinstance(expr, sp.Symbol):
            return self._symbol(expr)
        if isinstance(expr, sp.Expr) and expr.is_number:
            return self._number(expr)
        if isinstance(expr, sp.Add):
            return self._same(expr.args, "terms", "")
        if isinstance(expr, (sp.Max, sp.Min)):
            name = type(expr).__name__
            return self._same(expr.args, "arguments", f" of {name}")
        if isinstance(expr, sp.Mul):
            result = DIMENSIONLESS
            for factor in expr.args:
                result = result * self.dim(factor)
            return result
        if isinstance(expr, sp.Pow):
            return self._power(expr)
        if isinstance(expr, sp.Abs):
            return self.dim(expr.args[0])
        if isinstance(expr, sp.atan2):
            self._same(expr.args, "arguments", " of atan2")
            return DIMENSIONLESS
        if isinstance(expr, _TRANSCENDENTAL):
            return self._transcendental(expr)
        raise self._error(f"{sp.sstr(expr)} ({type(expr).__name__}) has no dimension rule",
                          "Use + - * / **, sqrt, Max, Min, Abs or elementary functions.")

    def _symbol(self, symbol: sp.Symbol) -> Dim:
        if symbol.name not in self.dims:
            raise self._error(f"the symbol {symbol.name} has no known dimension",
                              did_you_mean(symbol.name, list(self.dims)))
        return self.dims[symbol.name]

    def _number(self, number: sp.Expr) -> Dim:
        # a closed-form number such as 3/2, sqrt(2) or pi; reject the non-finite ones
        if number.has(sp.zoo, sp.nan, sp.oo, -sp.oo):
            raise self._error(f"{sp.sstr(number)} is not a finite number")
        return DIMENSIONLESS

    def _same(self, args: tuple[sp.Basic, ...], kind: str, where: str) -> Dim:
        first: tuple[sp.Basic, Dim] | None = None
        for arg in args:
            if isinstance(arg, sp.Expr) and arg.is_number:
                # a constant term is read in SI units of the quantity it is added to (0 has every dimension)
                self._number(arg)
                continue
            dim = self.dim(arg)
            if first is None:
                first = (arg, dim)
            elif dim != first[1]:
                raise self._error(
                    f"{kind}{where} {sp.sstr(first[0])} [{first[1]}] and {sp.sstr(arg)} [{dim}] "
                    "have different dimensions")
        return DIMENSIONLESS if first is None else first[1]

    def _power(self, expr: sp.Pow) -> Dim:
        base, exponent = expr.args
        base_dim = self.dim(base)
        if isinstance(exponent, sp.Rational):
            return base_dim ** Fraction(int(exponent.p), int(exponent.q))
        if isinstance(exponent, sp.Float) and base_dim != DIMENSIONLESS:
            exact = sp.Rational(exponent)  # the exact binary value of the float
            return base_dim ** Fraction(int(exact.p), int(exact.q))
        exponent_dim = self.dim(exponent)
        if base_dim == DIMENSIONLESS and exponent_dim == DIMENSIONLESS:
            return DIMENSIONLESS
        if exponent_dim != DIMENSIONLESS:
            raise self._error(f"the exponent of {sp.sstr(expr)} must be dimensionless but is "
                              f"{exponent_dim}")
        raise self._error(f"the power {sp.sstr(expr)} raises {sp.sstr(base)} [{base_dim}] to a "
                          "non-constant exponent, which has no dimension",
                          "Use a rational constant exponent such as 2 or 1/2.")

    def _transcendental(self, expr: sp.Basic) -> Dim:
        name = type(expr).__name__
        for arg in expr.args:
            arg_dim = self.dim(arg)
            if arg_dim != DIMENSIONLESS:
                raise self._error(f"the argument of {name} must be dimensionless but is {arg_dim}",
                                  f"Divide the argument {sp.sstr(arg)} by a quantity of the same "
                                  "dimension.")
        return DIMENSIONLESS
