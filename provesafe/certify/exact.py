"""Exact rational interval arithmetic (``fractions.Fraction``), independent of the float code.

Used for the few cells the vectorised float bounds leave open, and by the certificate checker. The interval
ends are python-flint ``fmpq`` rationals (exact, like ``Fraction``, about ten times faster); results leave this
module as ``Fraction``.
``bound(expr, cell)`` is the natural interval extension of the sympy tree over a cell of exact
rational bounds; ``lower_bound(expr, names, cell)`` sharpens it for polynomial pieces: a variable
whose partial derivative has a fixed sign on the cell is moved to the end where the polynomial is
smallest, one variable after the other (the minimum of a polynomial monotone in every variable is
a corner, which is then evaluated exactly); a variable in which the piece is concave takes its
minimum at one of its ends (both are bounded). A sum with Max/Min terms left on the cell (clips whose decision
is a curve through it, e.g. the floor max(d_min', f) of a repaired distance) is bounded through its clips
(``paired_pieces``): a +Max and a -Max of equal arity are paired argument by argument, so what the two clips
share cancels exactly, and a lone clip is distributed over its arguments; every piece is bounded the same way.
"""

from __future__ import annotations

import functools
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy as sp
from flint import fmpq

ExactBox = Sequence[tuple[Fraction, Fraction]]


class ExactUnsupported(Exception):
    """A node exact interval arithmetic does not bound."""


@dataclass(frozen=True)
class FI:
    """A closed interval with exact rational ends."""

    lo: Any
    hi: Any

    def __add__(self, o: FI) -> FI:
        return FI(self.lo + o.lo, self.hi + o.hi)

    def __mul__(self, o: FI) -> FI:
        p = (self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi)
        return FI(min(p), max(p))

    def power(self, n: int) -> FI:
        if n == 0:
            return FI(fmpq(1), fmpq(1))
        if n % 2 == 1:
            return FI(self.lo ** n, self.hi ** n)
        a, b = abs(self.lo), abs(self.hi)
        lo = fmpq(0) if self.lo <= 0 <= self.hi else min(a, b)
        return FI(lo ** n, max(a, b) ** n)


def bound(expr: sp.Expr, env: Mapping[str, FI]) -> FI:
    """The natural interval extension of *expr* with exact rational arithmetic."""
    e = expr
    if isinstance(e, sp.Symbol):
        return env[e.name]
    if isinstance(e, sp.Rational):
        c = fmpq(int(e.p), int(e.q))
        return FI(c, c)
    if isinstance(e, sp.Add):
        out = bound(e.args[0], env)
        for a in e.args[1:]:
            out = out + bound(a, env)
        return out
    if isinstance(e, sp.Mul):
        out = bound(e.args[0], env)
        for a in e.args[1:]:
            out = out * bound(a, env)
        return out
    if isinstance(e, sp.Pow) and isinstance(e.exp, sp.Integer) and int(e.exp) >= 0:
        return bound(e.base, env).power(int(e.exp))
    if isinstance(e, (sp.Max, sp.Min)):
        parts = [bound(a, env) for a in e.args]
        if isinstance(e, sp.Max):
            return FI(max(p.lo for p in parts), max(p.hi for p in parts))
        return FI(min(p.lo for p in parts), min(p.hi for p in parts))
    if isinstance(e, sp.Abs):
        x = bound(e.args[0], env)
        a, b = abs(x.lo), abs(x.hi)
        return FI(fmpq(0) if x.lo <= 0 <= x.hi else min(a, b), max(a, b))
    raise ExactUnsupported(f"no exact interval rule for {type(e).__name__}: {e}")


def _bound2(expr: sp.Expr, env: Mapping[str, FI]) -> FI:
    """The tightest of the natural extensions of the expanded, nested (Horner) and factored forms."""
    from .bounds import factor_form, horner_form

    out = bound(expr, env)
    for form in (horner_form(expr), factor_form(expr)):
        if form is not expr:
            b = bound(form, env)
            out = FI(max(out.lo, b.lo), min(out.hi, b.hi))
    return out


def env_of(names: Sequence[str], cell: ExactBox) -> dict[str, FI]:
    return {n: FI(_q(lo), _q(hi)) for n, (lo, hi) in zip(names, cell, strict=True)}


def _q(x: Any) -> Any:
    """An exact rational as ``fmpq``."""
    x = Fraction(x)
    return fmpq(x.numerator, x.denominator)


def _f(x: Any) -> Fraction:
    """An ``fmpq`` (or any exact rational) as ``Fraction``."""
    if isinstance(x, Fraction):
        return x
    return Fraction(int(x.p), int(x.q))


@functools.lru_cache(maxsize=4096)
def _gradient(expr: sp.Expr, names: tuple[str, ...]) -> tuple[sp.Expr, ...] | None:
    syms = [sp.Symbol(n, real=True) for n in names]
    by_name = {s.name: s for s in expr.free_symbols}  # type: ignore[attr-defined]
    actual = [by_name.get(n, s) for n, s in zip(names, syms, strict=True)]
    if expr.has(sp.Max, sp.Min, sp.Abs) or not expr.is_polynomial(*actual):
        return None
    return tuple(sp.expand(sp.diff(expr, s)) for s in actual)


@dataclass(frozen=True)
class ExactBound:
    """A rigorous lower bound of an expression over a cell; ``point``: where it is attained when
    the bound is the exact minimum (a corner of a monotone polynomial piece)."""

    lo: Fraction
    point: tuple[Fraction, ...] | None
    method: str


@functools.lru_cache(maxsize=4096)
def _curvature(expr: sp.Expr, names: tuple[str, ...]) -> tuple[sp.Expr, ...] | None:
    if _gradient(expr, names) is None:
        return None
    by_name = {s.name: s for s in expr.free_symbols}  # type: ignore[attr-defined]
    return tuple(sp.expand(sp.diff(expr, by_name[n], 2)) if n in by_name else sp.Integer(0) for n in names)


def _monotone(expr: sp.Expr, names: tuple[str, ...], env: dict[str, FI]) -> dict[str, FI]:
    grad = _gradient(expr, names)
    fixed = dict(env)
    if grad is None:
        return fixed
    for _ in range(len(names)):
        changed = False
        for n, g in zip(names, grad, strict=True):
            iv = fixed[n]
            if iv.lo == iv.hi:
                continue
            gb = _bound2(g, fixed) if g != 0 else FI(fmpq(0), fmpq(0))
            if gb.lo >= 0:
                fixed[n], changed = FI(iv.lo, iv.lo), True
            elif gb.hi <= 0:
                fixed[n], changed = FI(iv.hi, iv.hi), True
        if not changed:
            break
    return fixed


def _lower(expr: sp.Expr, names: tuple[str, ...], env: dict[str, FI], depth: int) -> tuple[Any, dict[str, FI]]:
    fixed = _monotone(expr, names, env)
    best = _bound2(expr, fixed).lo
    if depth <= 0 or all(fixed[n].lo == fixed[n].hi for n in names):
        return best, fixed
    curv = _curvature(expr, names) or ()
    for n, c in zip(names, curv, strict=False):
        iv = fixed[n]
        if iv.lo == iv.hi or bound(c, fixed).hi > 0:
            continue
        lows = []
        for end in (iv.lo, iv.hi):
            sub = dict(fixed)
            sub[n] = FI(end, end)
            lows.append(_lower(expr, names, sub, depth - 1)[0])
        best = max(best, min(lows))
    return best, fixed


def lower_bound(expr: sp.Expr, names: Sequence[str], cell: ExactBox) -> ExactBound:
    """A rigorous exact lower bound of *expr* over *cell* (see the module docstring)."""
    names = tuple(names)
    if isinstance(expr, sp.Max):  # min of a max >= max of the mins
        parts = [lower_bound(a, names, cell) for a in expr.args]
        best = max(parts, key=lambda b: b.lo)
        return ExactBound(best.lo, None, "max-of-pieces")
    env = env_of(names, cell)
    if _gradient(expr, names) is None:
        natural = _f(bound(expr, env).lo)
        paired = _paired_lower(expr, names, cell)
        if paired is not None and paired > natural:
            return ExactBound(paired, None, "paired-clips")
        return ExactBound(natural, None, "interval")
    lo, fixed = _lower(expr, names, env, 2)
    if all(fixed[n].lo == fixed[n].hi for n in names):
        return ExactBound(_f(lo), tuple(_f(fixed[n].lo) for n in names), "monotone-corner")
    return ExactBound(_f(lo), None, "monotone-concave")


def exact_pattern(expr: sp.Expr, names: Sequence[str], cell: ExactBox) -> tuple[int, ...]:
    """The case decisions of *expr*'s Max/Min/Abs nodes on *cell*, in exact arithmetic
    (0 / 1: the decision expression is >= 0 / <= 0 on the whole cell, 2: undecided)."""
    from .bounds import UNDECIDED, case_nodes, decision_expr

    env = env_of(names, cell)
    out = []
    for node in case_nodes(expr):
        d = bound(decision_expr(node), env)
        out.append(0 if d.lo >= 0 else 1 if d.hi <= 0 else UNDECIDED)
    return tuple(out)


def exact_case(expr: sp.Expr, names: Sequence[str], cell: ExactBox) -> sp.Expr:
    """*expr* simplified on *cell*: every node whose case is decided exactly replaced by its branch."""
    from .bounds import case_expr

    return case_expr(expr, exact_pattern(expr, names, cell))


MAX_SPLIT_NODES = 4
"""At most this many undecided Max/Min/Abs nodes are split by ``split_certifies`` (2^n case regions)."""


@functools.lru_cache(maxsize=16384)
def _factors(expr: sp.Expr) -> tuple[Fraction, tuple[tuple[sp.Expr, int], ...]] | None:
    """(rational content, ((irreducible factor, multiplicity), ...)) of a polynomial; None if not one."""
    syms = sorted(expr.free_symbols, key=lambda s: s.name)  # type: ignore[attr-defined]
    if expr.has(sp.Max, sp.Min, sp.Abs):
        return None
    if not syms:
        if not expr.is_Rational:
            return None
        return Fraction(int(expr.p), int(expr.q)), ()  # type: ignore[attr-defined]
    if not expr.is_polynomial(*syms):
        return None
    try:
        c, facs = sp.factor_list(sp.expand(expr), *syms)
    except (sp.PolynomialError, sp.CoercionFailed):
        return None
    if not c.is_Rational:
        return None
    return Fraction(int(c.p), int(c.q)), tuple((sp.expand(f.as_expr()), int(m)) for f, m in facs)


def _apply(expr: sp.Expr, mapping: Mapping[sp.Expr, sp.Expr]) -> sp.Expr:
    out = expr
    for _ in range(len(mapping) + 1):
        nxt = out.xreplace(dict(mapping))
        if nxt == out:
            break
        out = nxt
    return sp.expand(out)


def _strict_sign(expr: sp.Expr, env: Mapping[str, FI]) -> int:
    """+1 / -1 when *expr* is > 0 / < 0 on the whole cell (exact interval bound), else 0."""
    try:
        b = _bound2(expr, env)
    except ExactUnsupported:
        return 0
    return 1 if b.lo > 0 else -1 if b.hi < 0 else 0


def split_certifies(expr: sp.Expr, names: Sequence[str], cell: ExactBox) -> bool:
    """True when *expr* >= 0 on *cell* is proved by splitting the cell along its undecided case nodes.

    Why it is sound: for each choice of branches of the (at most ``MAX_SPLIT_NODES``) undecided Max/Min/Abs
    nodes, the closed region of the cell where every chosen branch is the active one (decision expression
    >= 0 or <= 0) is where *expr* equals that choice's polynomial piece; these regions cover the cell. Each
    piece is shown >= 0 on its region either by its exact lower bound over the whole cell, or by signs: the
    piece and the decision expressions are factored into irreducible polynomials over Q (sympy
    ``factor_list``); a factor's sign on the region is known when its exact interval bound on the cell is
    strictly positive or negative, or when it is the only factor of odd multiplicity with an unknown sign in
    a decision expression whose other factors have strict signs -- the region's condition ``s d >= 0`` then
    fixes its weak sign (both signs: the factor is 0 there). A piece whose factors all have known weak signs
    (even multiplicities are >= 0) with a non-negative product is >= 0 on the region. Exact rational
    arithmetic throughout (this is also what the certificate checker runs).
    """
    from .bounds import branch, case_nodes, decision_expr

    names = tuple(names)
    nodes = case_nodes(expr)
    if not nodes or len(nodes) > MAX_SPLIT_NODES:
        return False
    env = env_of(names, cell)
    for choice in itertools.product((0, 1), repeat=len(nodes)):
        mapping = {n: branch(n, d) for n, d in zip(nodes, choice, strict=True)}
        piece = _apply(expr, mapping)
        try:
            if lower_bound(piece, names, cell).lo >= 0:
                continue
        except ExactUnsupported:
            return False
        if not _signs_certify(piece, [(_apply(decision_expr(n), mapping), 1 if d == 0 else -1)
                                      for n, d in zip(nodes, choice, strict=True)], env):
            return False
    return True


def _signs_certify(piece: sp.Expr, conditions: Sequence[tuple[sp.Expr, int]], env: Mapping[str, FI]) -> bool:
    """The sign argument of ``split_certifies`` for one region: conditions are (d, s) with s d >= 0."""
    fp = _factors(piece)
    if fp is None:
        return False
    weak: dict[sp.Expr, set[int]] = {}
    for d, s in conditions:
        fd = _factors(d)
        if fd is None or fd[0] == 0:
            continue
        sign = s * (1 if fd[0] > 0 else -1)
        unknown = []
        for f, m in fd[1]:
            st = _strict_sign(f, env)
            if st == 0:
                if m % 2 == 0:
                    unknown = [None, None]  # an even factor that may vanish: no information
                    break
                unknown.append(f)
            elif m % 2 == 1:
                sign *= st
        if len(unknown) == 1 and unknown[0] is not None:
            f = unknown[0]
            weak[f] = weak.get(f, {1, -1, 0}) & {sign, 0}
    total = 1 if fp[0] > 0 else -1 if fp[0] < 0 else 0
    if total == 0:
        return True
    for f, m in fp[1]:
        if m % 2 == 0:
            continue
        st = _strict_sign(f, env)
        if st != 0:
            total *= st
            continue
        allowed = weak.get(f)
        if allowed is None or allowed == {1, -1, 0}:
            return False
        if allowed == {0}:
            return True  # the factor vanishes on the region, so does the piece
        total *= next(iter(allowed - {0}))
    return total > 0


MAX_PAIRINGS = 6
"""At most this many argument pairings are tried per pair of clips (``paired_pieces``)."""
MAX_CLIP_TERMS = 6
"""Sums with more Max/Min terms than this are not paired (the pieces multiply with every clip taken apart)."""


def _clip_terms(expr: sp.Expr) -> tuple[list[sp.Expr], list[sp.Expr], list[sp.Expr]]:
    """The terms of the sum *expr*: (Max/Min nodes with coefficient +1, those with coefficient -1, the rest)."""
    plus: list[sp.Expr] = []
    minus: list[sp.Expr] = []
    rest: list[sp.Expr] = []
    for t in sp.Add.make_args(expr):
        if isinstance(t, (sp.Max, sp.Min)):
            plus.append(t)
            continue
        if isinstance(t, sp.Mul) and len(t.args) == 2 and t.args[0] == -1 and isinstance(t.args[1], (sp.Max, sp.Min)):
            minus.append(t.args[1])
            continue
        rest.append(t)
    return plus, minus, rest


def _pairings(a: tuple[sp.Expr, ...], b: tuple[sp.Expr, ...]) -> list[list[tuple[sp.Expr, sp.Expr]]]:
    """Bijections between the arguments of two clips, identical arguments paired first."""
    a_left, b_left = list(a), list(b)
    fixed = []
    for x in list(a_left):
        if x in b_left:
            fixed.append((x, x))
            a_left.remove(x)
            b_left.remove(x)
    out = []
    for perm in itertools.permutations(b_left):
        out.append(fixed + list(zip(a_left, perm, strict=True)))
        if len(out) >= MAX_PAIRINGS:
            break
    return out


@functools.lru_cache(maxsize=16384)
def paired_pieces(expr: sp.Expr) -> tuple[tuple[str, tuple[sp.Expr, ...]], ...]:
    """Exact lower-bound forms of the sum *expr* through its Max/Min terms: each entry is (kind, pieces) with
    kind ``min`` (*expr* >= the minimum of the pieces everywhere) or ``max`` (*expr* = the maximum of the pieces).

    * A pair of clips of equal arity n, one with coefficient +1, one with -1 (``min``):
      Max(a_1..a_n) - Max(b_1..b_n) >= min_i (a_i - b_s(i)) and Min(a_1..a_n) - Min(b_1..b_n) >= min_i (a_i - b_s(i))
      for every bijection s (for Max: with k the argument where the Max of b is attained and j = s^-1(k),
      Max(a) >= a_j and Max(b) = b_k; for Min: with j the argument where the Min of a is attained, Min(a) = a_j and
      Min(b) <= b_s(j)). So R + Max(a) - Max(b) >= min_i (R + a_i - b_s(i)), each piece expanded, so the terms
      common to a_i and b_s(i) cancel exactly -- which natural interval arithmetic cannot do across two clips
      (e.g. D(u, w_lo) - D(u, w) of a floored distance max(c, f), whose minimum over a cell is often exactly 0).
    * With no such pair, one clip distributes exactly: R - Max(b) = min_i (R - b_i), R + Min(a) = min_i (R + a_i)
      (``min``); R + Max(a) = max_i (R + a_i), R - Min(b) = max_i (R - b_i) (``max``).
    """
    plus, minus, rest = _clip_terms(expr)
    out: list[tuple[str, tuple[sp.Expr, ...]]] = []
    if len(plus) + len(minus) > MAX_CLIP_TERMS:
        return ()
    for P in plus:
        for N in minus:
            if type(P) is not type(N) or len(P.args) != len(N.args):
                continue
            others = [t for t in plus if t is not P] + [-t for t in minus if t is not N] + rest
            base = sp.Add(*others)
            for pairing in _pairings(P.args, N.args):
                out.append(("min", tuple(sp.expand(base + x - y) for x, y in pairing)))
    if out:
        return tuple(out)
    terms = [(t, 1) for t in plus] + [(t, -1) for t in minus]
    if not terms:
        return ()
    t, s = terms[0]
    base = sp.Add(*([x for x in plus if x is not t] + [-x for x in minus if x is not t] + rest))
    kind = "max" if (isinstance(t, sp.Max)) == (s == 1) else "min"
    return ((kind, tuple(sp.expand(base + s * a) for a in t.args)),)


def _paired_lower(expr: sp.Expr, names: tuple[str, ...], cell: ExactBox) -> Fraction | None:
    """The best lower bound of *expr* over *cell* by ``paired_pieces`` (each piece bounded by ``lower_bound``,
    which takes the clips left in it in turn: every piece has fewer clip terms), or None when it has no clip."""
    best: Fraction | None = None
    for kind, pieces in paired_pieces(expr):
        lows = [lower_bound(piece, names, cell).lo for piece in pieces]
        cand = min(lows) if kind == "min" else max(lows)
        if best is None or cand > best:
            best = cand
    return best
