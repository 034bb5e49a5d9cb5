"""Exact case splits for curved clips whose switching curve is a straight line.

``decide`` splits a claim's region only at *linear* clips (``max``/``min`` of arguments linear in
the state). A clip ``Max(A, B)`` of two quadratics is left to the lattice normal form, where a
clause is proved on a piece only when one branch is >= 0 on the whole piece: a margin that needs
branch A on one side of the switching curve and branch B on the other stays ``unknown``. The
floors of eq. (6) have that shape: ``Max(D0_s(u, w, a), d_min - a h^2/2)`` switches where
``D0_s - floor = (u - w) ((u + w)/(-2a) + h)`` changes sign, i.e. on the line u = w.

``linearise(claim)`` rewrites every such clip exactly: when ``A - B = L * P`` with L a linear
factor whose sign changes on the claim's admissible polytope and P >= 0 there (the exact minimum
of P over the polytope, ``polytope.minimise``), then on the polytope

    Max(A, B) = B + P * Max(0, L)        Min(A, B) = A - P * Max(0, L)

(and with -L, -P when P <= 0). ``Max(0, L)`` is a linear clip, which ``decide`` splits at L = 0, and
on each side the piece is again a polynomial of degree <= 2. The rewrite is an identity on the
admissible set, so a decision of the rewritten claim is a decision of the claim; ``decide`` uses it
only for claims it left ``unknown``.
"""

from __future__ import annotations

from fractions import Fraction

import sympy as sp

from ..claims import Bound, Claim
from ..vocabulary import SYM
from .polytope import Linear, QPoly, Region, Unsupported, minimise

GAP = SYM["gap"]


def _qpoly(e: sp.Expr, syms: tuple[sp.Symbol, ...]) -> QPoly | None:
    try:
        p = sp.Poly(sp.expand(e), *syms)
    except sp.PolynomialError:
        return None
    terms: dict[tuple[int, ...], Fraction] = {}
    for mono, c in p.terms():
        if not c.is_Rational:
            return None
        terms[tuple(int(m) for m in mono)] = Fraction(int(c.p), int(c.q))
    return QPoly(len(syms), terms or {(0,) * len(syms): Fraction(0)})


def _is_poly(e: sp.Expr, syms: tuple[sp.Symbol, ...]) -> bool:
    if e.has(sp.Max, sp.Min, GAP):
        return False
    return bool(e.free_symbols <= set(syms)) and _qpoly(e, syms) is not None


def _region(claim: Claim, syms: tuple[sp.Symbol, ...]) -> Region | None:
    """The polytope of the claim's constraints that are linear in the state (gap-free ones)."""
    cons = []
    for b in claim.constraints:
        if b.expr.has(GAP) or not _is_poly(b.expr, syms):
            continue
        q = _qpoly(b.expr, syms)
        if q is None or not q.is_linear():
            continue
        cons.append(q.as_linear(b.label))
    region = Region(len(syms), tuple(cons))
    try:
        region.check_bounded()
    except Unsupported:
        return None
    return None if region.is_empty() else region


class _Rewriter:
    def __init__(self, syms: tuple[sp.Symbol, ...], region: Region) -> None:
        self.syms = syms
        self.region = region
        self.memo: dict[sp.Basic, sp.Expr] = {}
        self.splits: list[str] = []

    def _sign_varies(self, lin: Linear) -> bool:
        neg = Linear(tuple(-c for c in lin.coef), -lin.const)
        lo, lo_neg = self.region.lp_min(lin), self.region.lp_min(neg)
        return lo is not None and lo_neg is not None and lo < 0 and lo_neg < 0

    def _split(self, a: sp.Expr, b: sp.Expr, is_max: bool) -> sp.Expr | None:
        diff = sp.expand(a - b)
        if diff == 0 or _qpoly(diff, self.syms) is None:
            return None
        q = _qpoly(diff, self.syms)
        if q is None or q.is_linear():
            return None  # already a linear clip (or constant): decide splits it itself
        try:
            content, factors = sp.factor_list(diff, *self.syms)
        except (sp.PolynomialError, sp.CoercionFailed):
            return None
        if not content.is_Rational:
            return None
        varying = []
        for f, m in factors:
            fq = _qpoly(f.as_expr(), self.syms)
            if fq is None:
                return None
            if fq.is_linear() and m % 2 == 1 and self._sign_varies(fq.as_linear()):
                varying.append((f.as_expr(), m))
        if len(varying) != 1 or varying[0][1] != 1:
            return None
        lin = varying[0][0]
        rest = sp.expand(sp.cancel(diff / lin))
        rq = _qpoly(rest, self.syms)
        if rq is None or rq.degree > 2:
            return None
        low = minimise(rq, self.region)
        high = minimise(QPoly(rq.n, {m: -c for m, c in rq.terms.items()}), self.region)
        if low is not None and low.value >= 0:
            pos, line = rest, lin
        elif high is not None and high.value >= 0:
            pos, line = -rest, -lin
        else:
            return None
        clip = sp.Max(0, sp.expand(line))
        self.splits.append(f"{'Max' if is_max else 'Min'}({sp.sstr(a)}, {sp.sstr(b)}) switches on "
                           f"{sp.sstr(sp.expand(line))} = 0 (cofactor {sp.sstr(sp.expand(pos))} >= 0)")
        return b + pos * clip if is_max else a - pos * clip

    def rewrite(self, e: sp.Expr) -> sp.Expr:
        if not isinstance(e, sp.Basic) or not e.has(sp.Max, sp.Min):
            return e
        got = self.memo.get(e)
        if got is not None:
            return got
        args = [self.rewrite(x) for x in e.args]
        out: sp.Expr | None = None
        if isinstance(e, (sp.Max, sp.Min)) and len(args) == 2 and all(_is_poly(x, self.syms) for x in args):
            out = self._split(args[0], args[1], isinstance(e, sp.Max))
        if out is None:
            out = e.func(*args) if any(x is not y for x, y in zip(args, e.args, strict=True)) else e
        self.memo[e] = out
        return out


def linearise(claim: Claim) -> tuple[Claim, list[str]] | None:
    """The claim with its line-switching curved clips rewritten (see the module docstring), and a
    description of each rewrite; None when there is nothing to rewrite."""
    syms = tuple(s for s in claim.variables if s != GAP)
    if not syms:
        return None
    region = _region(claim, syms)
    if region is None:
        return None
    rw = _Rewriter(syms, region)
    cons = tuple(Bound(rw.rewrite(b.expr), b.label, b.strict) for b in claim.constraints)
    margins = {k: rw.rewrite(m) for k, m in claim.margins.items()}
    if not rw.splits:
        return None
    hyp = None if claim.gap_hypothesis is None else rw.rewrite(claim.gap_hypothesis)
    return (Claim(claim.id, claim.statement, claim.variables, cons, margins, hyp, claim.source, claim.depends_on,
                  list(claim.notes)), sorted(set(rw.splits)))
