"""Compilation of protocol expressions: (a) numpy functions, (b) exact rational evaluators.

Both are built from the sympy tree, never from text. ``numpy_function`` uses ``sympy.lambdify``
(cached per expression and argument list); ``exact_function`` builds nested closures that
evaluate over ``fractions.Fraction`` with no rounding (Max, Min, Abs and integer powers; any
other node falls back to an exact sympy evaluation).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from .ball import Ball, Undecided, rmax, rmin
from .ball import sqrt as ball_sqrt

Number = Fraction | int


@functools.lru_cache(maxsize=4096)
def _lambdify(expr: sp.Expr, names: tuple[str, ...]) -> Callable[..., Any]:
    syms = [_symbol_in(expr, n) for n in names]
    return sp.lambdify(syms, expr, modules=[{"Max": np.maximum, "Min": np.minimum}, "numpy"])


def _symbol_in(expr: sp.Expr, name: str) -> sp.Symbol:
    for s in expr.free_symbols:
        if s.name == name:  # type: ignore[attr-defined]
            return s  # type: ignore[return-value]
    return sp.Symbol(name)


def numpy_function(expr: sp.Expr, names: Sequence[str]) -> Callable[..., Any]:
    """A vectorised numpy function of the named symbols (extra symbols must have been substituted)."""
    free = {s.name for s in expr.free_symbols}  # type: ignore[attr-defined]
    missing = free - set(names)
    if missing:
        raise ValueError(f"expression still has symbols {sorted(missing)}; substitute parameters first")
    fn = _lambdify(expr, tuple(names))
    if free:
        return fn
    const = float(expr)  # a constant: broadcast to the shape of the first argument

    def constant(*args: Any) -> Any:
        return np.full(np.shape(args[0]), const) if args else const

    return constant


def exact_function(expr: sp.Expr, names: Sequence[str]) -> Callable[..., Fraction | sp.Expr]:
    """An exact evaluator: ``f(*fractions) -> Fraction`` (or an exact sympy number for sqrt etc.).

    Arguments may also be ``ball.Ball`` enclosures (the non-rational part of an exact replay): the result
    is then a Ball enclosing the value; Max/Min enclose without deciding an order, a square root is
    enclosed, and any other non-polynomial node raises ``ball.Undecided``."""
    index = {n: i for i, n in enumerate(names)}
    free = {s.name for s in expr.free_symbols}  # type: ignore[attr-defined]
    missing = free - set(names)
    if missing:
        raise ValueError(f"expression still has symbols {sorted(missing)}; substitute parameters first")
    node = _build(expr, index)

    def evaluate(*args: Number) -> Fraction | sp.Expr:
        return node(tuple(a if isinstance(a, Ball) else Fraction(a) for a in args))

    return evaluate


_Node = Callable[[tuple[Fraction, ...]], Any]


def _build(e: sp.Basic, index: dict[str, int]) -> _Node:
    if isinstance(e, sp.Symbol):
        i = index[e.name]
        return lambda xs: xs[i]
    if isinstance(e, sp.Rational):
        c = Fraction(int(e.p), int(e.q))
        return lambda xs: c
    if isinstance(e, sp.Add):
        parts = [_build(a, index) for a in e.args]
        return lambda xs: sum((p(xs) for p in parts), Fraction(0))
    if isinstance(e, sp.Mul):
        parts = [_build(a, index) for a in e.args]

        def mul(xs: tuple[Fraction, ...]) -> Any:
            out: Any = Fraction(1)
            for p in parts:
                out = out * p(xs)
            return out

        return mul
    if isinstance(e, sp.Pow) and isinstance(e.exp, sp.Integer):
        base = _build(e.base, index)
        n = int(e.exp)
        return lambda xs: base(xs) ** n
    if isinstance(e, (sp.Max, sp.Min)):
        parts = [_build(a, index) for a in e.args]
        pick = rmax if isinstance(e, sp.Max) else rmin
        return lambda xs: pick([p(xs) for p in parts])
    if isinstance(e, sp.Abs):
        inner = _build(e.args[0], index)
        return lambda xs: abs(inner(xs))
    # anything else (sqrt, cos, ...): exact sympy evaluation of the node
    syms = sorted(e.free_symbols, key=lambda s: s.name)  # type: ignore[attr-defined]
    pos = [index[s.name] for s in syms]  # type: ignore[attr-defined]

    root = (_build(e.base, index) if isinstance(e, sp.Pow) and e.exp == sp.Rational(1, 2) else None)

    def symbolic(xs: tuple[Fraction, ...]) -> Any:
        if any(isinstance(x, Ball) for x in xs):
            if root is not None:
                return ball_sqrt(root(xs))
            raise Undecided(f"no enclosure for the node {type(e).__name__} of an exact formula")
        sub = {s: sp.Rational(xs[i].numerator, xs[i].denominator) for s, i in zip(syms, pos, strict=True)}
        return e.xreplace(sub)

    return symbolic


def to_fraction(x: Any) -> Fraction:
    """An exact sympy rational or Fraction as a Fraction (raises for irrational values); a ``Ball`` (the
    enclosure of a non-rational value in an exact replay) passes through."""
    if isinstance(x, Fraction | Ball):
        return x  # type: ignore[return-value]
    if isinstance(x, int):
        return Fraction(x)
    if isinstance(x, sp.Rational):
        return Fraction(int(x.p), int(x.q))
    raise TypeError(f"{x!r} is not rational")
