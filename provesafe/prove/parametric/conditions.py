"""Conditions on the parameters alone: proved for a whole cell, piece by piece.

A condition may contain max/min of parameter expressions (a clip evaluated at a family's state,
e.g. ``max(0, v_max + a_i h)``); it is split into pieces as in ``pieces.split`` and each piece gets a
certificate (``certificate.find``) or an emptiness certificate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from . import certificate as cert
from .pieces import Disjunct, Prepared, Unsupported, split
from .polys import Cond, polynomial, xrep
from .space import Cell


@dataclass
class Proved:
    """A condition proved on a cell: one certificate per piece of its case split (or per factor of a
    factored polynomial: a product of factors of proved signs)."""

    cond: Cond
    pieces: list[tuple[list[str], cert.Certificate]] = field(default_factory=list)
    trivial: bool = False
    factors: list[tuple[str, int, cert.Certificate]] = field(default_factory=list)

    def holds(self) -> bool:
        return self.trivial or (all(c.holds() for _, c in self.pieces) and all(c.holds() for *_, c in self.factors))

    def to_dict(self) -> dict[str, Any]:
        return {"condition": self.cond.text(), "label": self.cond.label, "trivial": self.trivial,
                "pieces": [{"piece": ch, "certificate": c.to_dict()} for ch, c in self.pieces],
                "factors": [{"factor": f, "sign": sg, "certificate": c.to_dict()} for f, sg, c in self.factors]}


def _by_factors(e: sp.Expr, strict: bool, conds: list[Cond], c: Cond) -> Proved | None:
    """Sign of a polynomial from its factorisation: each factor of fixed sign on the cell (certificates)."""
    try:
        p, _ = polynomial(e)
    except cert.NotPolynomial:
        return None
    coeff, facs = sp.factor_list(p)
    if len(facs) <= 1 and all(m == 1 for _, m in facs):
        return None
    sign = 1 if coeff > 0 else -1
    out = Proved(c)
    for f, mult in facs:
        pos = cert.find(f, conds, strict=True, max_factors=6, note=f"factor {sp.sstr(f)} > 0")
        if pos is not None:
            out.factors.append((sp.sstr(f), 1, pos))
            continue
        neg = cert.find(-f, conds, strict=True, max_factors=6, note=f"factor {sp.sstr(f)} < 0")
        if neg is None:
            if mult % 2 == 0 and not strict:
                continue  # an even power is >= 0 whatever the sign
            return None
        out.factors.append((sp.sstr(f), -1, neg))
        if mult % 2:
            sign = -sign
    return out if sign > 0 else None


def _numeric(e: sp.Expr, strict: bool) -> bool | None:
    if not e.is_number:
        return None
    return bool(e > 0) if strict else bool(e >= 0)


def prove_on(c: Cond, cell: Cell, *, max_factors: int = 6) -> Proved | None:
    """A proof that *c* holds for every parameter set of *cell*, or None."""
    return prove_or_where(c, cell, max_factors=max_factors)[0]


_CACHE: dict[tuple[Any, ...], tuple[Proved | None, list[Cond]]] = {}


def prove_or_where(c: Cond, cell: Cell, *, max_factors: int = 6) -> tuple[Proved | None, list[Cond]]:
    """A proof that *c* holds on *cell*, or (None, the conditions of a piece where it is not proved: the
    piece's own conditions first, then the polynomial condition on that piece). Remembered."""
    key = (c.expr, c.strict, cell, max_factors)
    if key not in _CACHE:
        if len(_CACHE) > 20000:
            _CACHE.clear()
        _CACHE[key] = _prove_or_where(c, cell, max_factors=max_factors)
    pr, where = _CACHE[key]
    if pr is not None and pr.cond.label != c.label:
        pr = Proved(c, pr.pieces, pr.trivial, pr.factors)
    return pr, where


def _prove_or_where(c: Cond, cell: Cell, *, max_factors: int = 6) -> tuple[Proved | None, list[Cond]]:
    e = xrep(c.expr, cell.subs())
    e = sp.expand(e) if not e.has(sp.Max, sp.Min) else e
    num = _numeric(e, c.strict)
    if num is not None:
        return (Proved(c, [], True), []) if num else (None, [c])
    prep = Prepared((), [], [], {"c": [Disjunct(e, c.strict, c.label)]})
    try:
        leaves = split(prep, cell.all_conds())
    except (Unsupported, cert.NotPolynomial):
        return None, [c]
    out = Proved(c)
    for leaf in leaves:
        (clause,) = leaf.clauses["c"]
        found = None
        for d in clause:
            found = cert.find(d.expr, leaf.conds, strict=d.strict, max_factors=max_factors, note=c.label)
            if found is not None:
                break
        if found is None:
            fac = _by_factors(clause[0].expr, clause[0].strict, leaf.conds, c) if len(clause) == 1 else None
            if fac is not None:
                out.factors += fac.factors
                out.pieces.append((leaf.choices, cert.Certificate(sp.Integer(0), [], [], False,
                                                                  "sign from the factors (see factors)")))
                continue
            found = cert.empty(leaf.conds)
        if found is None:
            d = clause[0]
            return None, [*leaf.piece, Cond(sp.expand(d.expr), d.strict, c.label)]
        out.pieces.append((leaf.choices, found))
    return out, []


def disproved_on(c: Cond, cell: Cell) -> Proved | None:
    """A proof that *c* fails for every parameter set of *cell* (its negation holds)."""
    return prove_on(c.negated(), cell)
