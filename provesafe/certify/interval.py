"""Vectorised interval arithmetic with outward rounding (numpy float64).

An ``Interval`` holds two arrays ``lo <= hi``; every operation rounds its result outward by at
least one ulp toward -inf / +inf (``down``/``up``), which is rigorous for IEEE round-to-nearest
(+, -, * and integer powers built from *, each with error <= 1/2 ulp). Constants are exact
rationals enclosed by the two neighbouring floats. ``evaluate(expr, env)`` walks a sympy tree
(Add, Mul, integer Pow, Max, Min, Abs, rationals, symbols) over all cells at once; any other node
raises ``Unsupported`` (the engine then leaves those cells ``unknown``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

NEG_INF = -np.inf
POS_INF = np.inf


class Unsupported(Exception):
    """The expression has a node interval arithmetic here does not bound."""


_REL = 2.0 ** -51  # > 1 ulp relative: x -/+ |x| 2^-51 rounds to at least one ulp below / above x
_ABS = 2.0 ** -1074  # the smallest subnormal: covers results that underflowed


def down(x: np.ndarray) -> np.ndarray:
    """A float at least one ulp below x (outward rounding of a result with error <= 1/2 ulp).

    |x| 2^-51 is exact (a power-of-two scaling) and lies in (1, 2] ulp of x, so x minus it rounds
    to a float <= x - 1 ulp; cheaper than ``np.nextafter`` and as rigorous (slightly wider)."""
    return x - (np.abs(x) * _REL + _ABS)


def up(x: np.ndarray) -> np.ndarray:
    """A float at least one ulp above x (see ``down``)."""
    return x + (np.abs(x) * _REL + _ABS)


@functools.lru_cache(maxsize=65536)
def fraction_enclosure(c: Fraction) -> tuple[float, float]:
    """The floats (lo, hi) with lo <= c <= hi, equal when c is a float."""
    f = float(c)
    exact = Fraction(f)
    lo = f if exact <= c else float(np.nextafter(f, NEG_INF))
    hi = f if exact >= c else float(np.nextafter(f, POS_INF))
    return lo, hi


@dataclass(frozen=True)
class Interval:
    """Arrays of lower and upper bounds (same shape)."""

    lo: np.ndarray
    hi: np.ndarray

    @staticmethod
    def point(c: Fraction, shape: tuple[int, ...]) -> Interval:
        lo, hi = fraction_enclosure(c)
        return Interval(np.full(shape, lo), np.full(shape, hi))

    def __add__(self, other: Interval) -> Interval:
        return Interval(down(self.lo + other.lo), up(self.hi + other.hi))

    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __sub__(self, other: Interval) -> Interval:
        return self + (-other)

    def __mul__(self, other: Interval) -> Interval:
        p = (self.lo * other.lo, self.lo * other.hi, self.hi * other.lo, self.hi * other.hi)
        lo = np.minimum(np.minimum(p[0], p[1]), np.minimum(p[2], p[3]))
        hi = np.maximum(np.maximum(p[0], p[1]), np.maximum(p[2], p[3]))
        # 0 * inf gives nan: treat as unbounded
        lo = np.where(np.isnan(lo), NEG_INF, lo)
        hi = np.where(np.isnan(hi), POS_INF, hi)
        return Interval(down(lo), up(hi))

    def scale(self, c: Fraction) -> Interval:
        """Multiplication by an exact rational constant."""
        clo, chi = fraction_enclosure(c)
        if clo == chi:
            a, b = self.lo * clo, self.hi * clo
            if clo >= 0:
                return Interval(down(a), up(b))
            return Interval(down(b), up(a))
        return self * Interval(np.full(self.lo.shape, clo), np.full(self.lo.shape, chi))

    def power(self, n: int) -> Interval:
        """Integer power n >= 0 (tight for even n: the range of x^n over the interval)."""
        if n < 0:
            raise Unsupported("negative power")
        if n == 0:
            return Interval(np.ones_like(self.lo), np.ones_like(self.hi))
        if n == 1:
            return self
        if n % 2 == 1:  # odd: monotone
            return Interval(_pow_down(self.lo, n), _pow_up(self.hi, n))
        alo, ahi = np.abs(self.lo), np.abs(self.hi)
        mag_lo = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(alo, ahi))
        mag_hi = np.maximum(alo, ahi)
        return Interval(_pow_down_nonneg(mag_lo, n), _pow_up_nonneg(mag_hi, n))

    def maximum(self, other: Interval) -> Interval:
        return Interval(np.maximum(self.lo, other.lo), np.maximum(self.hi, other.hi))

    def minimum(self, other: Interval) -> Interval:
        return Interval(np.minimum(self.lo, other.lo), np.minimum(self.hi, other.hi))

    def absolute(self) -> Interval:
        alo, ahi = np.abs(self.lo), np.abs(self.hi)
        lo = np.where((self.lo <= 0) & (self.hi >= 0), 0.0, np.minimum(alo, ahi))
        return Interval(lo, np.maximum(alo, ahi))


def _pow_up_nonneg(x: np.ndarray, n: int) -> np.ndarray:
    out = x
    for _ in range(n - 1):
        out = up(out * x)
    return out


def _pow_down_nonneg(x: np.ndarray, n: int) -> np.ndarray:
    out = x
    for _ in range(n - 1):
        out = np.maximum(down(out * x), 0.0)
    return out


def _pow_up(x: np.ndarray, n: int) -> np.ndarray:
    """Upper bound of x^n for odd n (any sign)."""
    mag = np.abs(x)
    return np.where(x >= 0, _pow_up_nonneg(mag, n), -_pow_down_nonneg(mag, n))


def _pow_down(x: np.ndarray, n: int) -> np.ndarray:
    mag = np.abs(x)
    return np.where(x >= 0, _pow_down_nonneg(mag, n), -_pow_up_nonneg(mag, n))


Env = Mapping[str, Interval]
_Node = Callable[[Env, tuple[int, ...]], Interval]


@functools.lru_cache(maxsize=8192)
def compile_interval(expr: sp.Expr) -> _Node:
    """A closure evaluating *expr* in interval arithmetic over an environment of intervals."""
    return _build(expr)


def evaluate(expr: sp.Expr, env: Env) -> Interval:
    """Bounds of *expr* over the boxes given by *env* (name -> Interval, all the same shape)."""
    shape = next(iter(env.values())).lo.shape
    return compile_interval(expr)(env, shape)


def _build(e: sp.Basic) -> _Node:
    if isinstance(e, sp.Symbol):
        name = e.name

        def sym(env: Env, shape: tuple[int, ...]) -> Interval:
            return env[name]

        return sym
    if isinstance(e, sp.Rational):
        c = Fraction(int(e.p), int(e.q))
        return lambda env, shape: Interval.point(c, shape)
    if isinstance(e, sp.Add):
        parts = [_build(a) for a in e.args]

        def add(env: Env, shape: tuple[int, ...]) -> Interval:
            out = parts[0](env, shape)
            for p in parts[1:]:
                out = out + p(env, shape)
            return out

        return add
    if isinstance(e, sp.Mul):
        coeff, rest = e.as_coeff_Mul()
        if isinstance(coeff, sp.Rational) and coeff != 1:
            c = Fraction(int(coeff.p), int(coeff.q))
            inner = _build(rest)
            return lambda env, shape: inner(env, shape).scale(c)
        parts = [_build(a) for a in e.args]

        def mul(env: Env, shape: tuple[int, ...]) -> Interval:
            out = parts[0](env, shape)
            for p in parts[1:]:
                out = out * p(env, shape)
            return out

        return mul
    if isinstance(e, sp.Pow) and isinstance(e.exp, sp.Integer) and int(e.exp) >= 0:
        base = _build(e.base)
        n = int(e.exp)
        return lambda env, shape: base(env, shape).power(n)
    if isinstance(e, (sp.Max, sp.Min)):
        parts = [_build(a) for a in e.args]
        is_max = isinstance(e, sp.Max)

        def extreme(env: Env, shape: tuple[int, ...]) -> Interval:
            out = parts[0](env, shape)
            for p in parts[1:]:
                nxt = p(env, shape)
                out = out.maximum(nxt) if is_max else out.minimum(nxt)
            return out

        return extreme
    if isinstance(e, sp.Abs):
        inner = _build(e.args[0])
        return lambda env, shape: inner(env, shape).absolute()
    raise Unsupported(f"no interval rule for {type(e).__name__}: {e}")
