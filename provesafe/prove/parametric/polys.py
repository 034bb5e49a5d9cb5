"""Polynomial conditions over state and parameters: ``Cond``, clearing denominators, dimensions.

A ``Cond`` is ``expr >= 0`` (``> 0`` when strict) where ``expr`` is a rational function of the
state variables (v, vL, u, w, gap, ...) and the parameters (h, d_min, a_i, a_h, a_max, v_max)
whose denominator has a sign fixed by the parameters' signs (a product of powers of a_i, a_h,
h and numbers). ``polynomial`` multiplies such an expression by its positive denominator, so every
condition and every margin becomes a polynomial with rational coefficients, compared with 0.

Every quantity has an SI dimension (m^L s^T): a monomial's dimension is the sum of its symbols'
dimensions (``weight``). The claims are dimensionally consistent, so a certificate only needs
products of conditions of the target's dimension (``certificate``).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from ...vocabulary import SYMBOLS

Dim2 = tuple[Fraction, Fraction]

KR = sp.Symbol("K", real=True, nonnegative=True)
"""The horizon slot index as a real variable (K >= 0 covers every slot; ``horizon``), dimensionless."""

#: dimension (length exponent, time exponent) of every symbol a claim may use
_DIMS: dict[str, Dim2] = {n: (d.length, d.time) for n, (d, _) in SYMBOLS.items()}
_DIMS.update({"u": (Fraction(1), Fraction(-1)), "w": (Fraction(1), Fraction(-1))})


class NotPolynomial(Exception):
    """An expression outside the polynomial method (a sign-indefinite denominator, sqrt, cos, ...)."""


@dataclass(frozen=True)
class Cond:
    """``expr >= 0`` (``> 0`` when strict), with a label naming where it comes from."""

    expr: sp.Expr
    strict: bool
    label: str

    def negated(self, label: str | None = None) -> Cond:
        """The complement: ``-expr > 0`` for a non-strict condition, ``-expr >= 0`` for a strict one."""
        return Cond(-self.expr, not self.strict, label or f"not ({self.label})")

    def text(self) -> str:
        return f"{sp.sstr(self.expr)} {'>' if self.strict else '>='} 0"


def symbol_dim(s: sp.Symbol) -> Dim2 | None:
    return _DIMS.get(s.name)


def xrep(e: sp.Basic, rule: dict[sp.Basic, sp.Basic]) -> sp.Basic:
    """``e.xreplace(rule)`` that rebuilds max/min unevaluated (sympy's Max compares symbolic arguments
    pairwise on construction, which dominated the run); ``numeric`` evaluates them at numbers."""
    if e in rule:
        return rule[e]
    if not e.args:
        return e
    args = [xrep(a, rule) for a in e.args]
    if all(a is b for a, b in zip(args, e.args, strict=True)):
        return e
    if isinstance(e, (sp.Max, sp.Min)):
        if all(a.is_number for a in args):
            return e.func(*args)
        return e.func(*args, evaluate=False)
    return e.func(*args)


def numeric(e: sp.Basic, values: dict[sp.Basic, sp.Basic]) -> sp.Basic:
    """The exact value of *e* at *values* (max/min evaluated)."""
    return xrep(e, values)


def _clear(expr: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """(num, den) with expr = num/den: den the lcm of the terms' denominators (fast path), else together."""
    e = sp.expand(expr)
    dens = [t.as_numer_denom()[1] for t in sp.Add.make_args(e)]
    if all(d.is_number or ((d.is_Mul or d.is_Pow or d.is_Symbol) and not d.has(sp.Add)) for d in dens):
        den = functools.reduce(sp.lcm, dens, sp.Integer(1))
        return sp.expand(e * den), den
    return sp.fraction(sp.together(e))


@functools.lru_cache(maxsize=20000)
def polynomial(expr: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """(p, d): expr = p / d with p a polynomial and d > 0 a product of parameter powers and a number.

    Raises NotPolynomial when the denominator's sign is not fixed by the parameters' signs."""
    if expr.has(sp.Max, sp.Min):
        raise NotPolynomial("max/min left in a polynomial")
    num, den = _clear(expr)
    if den.free_symbols and not (den.is_positive or den.is_negative):
        raise NotPolynomial(f"denominator {sp.sstr(den)} has no fixed sign")
    if not den.is_positive and not den.is_negative and (den.is_zero or not den.is_number):
        raise NotPolynomial(f"denominator {sp.sstr(den)} has no fixed sign")
    if den.is_negative:
        num, den = -num, -den
    num = sp.expand(num)
    if num.has(sp.Max, sp.Min, sp.Abs, sp.Pow) and any(
            isinstance(x, sp.Pow) and not (x.exp.is_Integer and x.exp > 0) for x in num.atoms(sp.Pow)):
        raise NotPolynomial(f"not a polynomial: {sp.sstr(num)[:120]}")
    if num.has(sp.Max, sp.Min):
        raise NotPolynomial("max/min left in a polynomial")
    for f in num.atoms(sp.Function):
        raise NotPolynomial(f"function {f.func} in a polynomial")
    return num, den


#: parameters whose sign is strict (> 0 or < 0): a condition may be divided by their powers
_STRICT_SIGN = {"h": 1, "a_i": -1, "a_h": -1, "a_max": 1, "v_max": 1, "W": 1}


@functools.lru_cache(maxsize=20000)
def reduced(p: sp.Expr) -> sp.Expr:
    """*p* divided by its positive numeric content and by the largest power of each strictly signed
    parameter dividing every term (the sign kept): ``h*(v - w) >= 0`` becomes ``v - w >= 0``."""
    p = sp.expand(p)
    if p == 0 or p.is_number:
        return p
    terms = sp.Add.make_args(p)
    out = p
    sign = 1
    for s in sorted(p.free_symbols, key=lambda x: x.name):  # type: ignore[attr-defined]
        sg = _STRICT_SIGN.get(s.name)  # type: ignore[attr-defined]
        if sg is None:
            continue
        e = min(int(t.as_powers_dict().get(s, 0)) for t in terms)
        if e > 0:
            out = sp.expand(out / s ** e)
            if sg < 0 and e % 2:
                sign = -sign
    if out.is_number:
        return p
    content, prim = sp.Poly(out, *sorted(out.free_symbols, key=lambda x: x.name)).primitive()  # type: ignore
    return sp.expand(sign * prim.as_expr()) if content > 0 else sp.expand(-sign * prim.as_expr())


def weight(monomial: dict[sp.Symbol, int]) -> Dim2 | None:
    L, T = Fraction(0), Fraction(0)
    for s, e in monomial.items():
        d = symbol_dim(s)
        if d is None:
            return None
        L += d[0] * e
        T += d[1] * e
    return (L, T)


@functools.lru_cache(maxsize=20000)
def poly_dim(p: sp.Expr) -> Dim2 | None:
    """The dimension shared by every monomial of the polynomial *p* (None: not homogeneous / unknown)."""
    p = sp.expand(p)
    syms = sorted(p.free_symbols, key=lambda s: s.name)  # type: ignore[attr-defined]
    if not syms:
        return None
    dims = set()
    for term in sp.Add.make_args(p):
        powers = term.as_powers_dict()
        mono = {s: int(powers.get(s, 0)) for s in syms if powers.get(s, 0)}
        if not mono:
            return None  # a constant term: a number fits no fixed dimension
        d = weight(mono)
        if d is None:
            return None
        dims.add(d)
    return dims.pop() if len(dims) == 1 else None


def pretty(c: Cond) -> str:
    """The condition with its denominator cleared and its positive factors divided out, as text."""
    try:
        if c.expr.has(sp.Max, sp.Min):
            return c.text()
        p, _ = polynomial(c.expr)
        p = reduced(p)
    except NotPolynomial:
        return c.text()
    if sp.expand(p - SYM_D_MIN) == 0:
        return "d_min > 0" if c.strict else "d_min >= 0"
    neg = sp.expand(-p)
    # prefer the form with fewer minus signs
    if str(neg).count("-") < str(p).count("-"):
        return f"{sp.sstr(neg)} {'<' if c.strict else '<='} 0"
    return f"{sp.sstr(p)} {'>' if c.strict else '>='} 0"


SYM_D_MIN = sp.Symbol("d_min", real=True, nonnegative=True)
