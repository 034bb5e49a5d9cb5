"""A claim with symbolic parameters as pieces: worst-gap elimination, case splits, lattice normal form.

The same three steps as the per-set method (``prove/decide.py``), with the parameters kept as
signed symbols:

1. *Worst gap.* Every constraint that mentions ``gap`` reads ``gap - L >= 0`` (``> 0``) and every
   margin ``gap + rest``; the margin is smallest at the largest lower bound, so the claim at a
   state is "``L_j + rest`` >= 0 for some bound j" (strict when the margin must be > 0 and bound j is
   not strict).
2. *Case split.* Every max/min whose arguments are linear in the state (with coefficients in the
   parameters, e.g. the clip ``max(0, v + a_i h)``) is replaced by one argument on the piece where that
   argument is the largest; the piece adds the linear conditions. A condition implied by the piece
   is not added, and a piece whose conditions are contradictory is dropped (both shown by a
   certificate, ``certificate.find`` / ``certificate.empty``).
3. *Lattice normal form.* Every other max/min (e.g. ``max(D0_s, d_min - a h^2/2)`` of the floor
   reading) is moved outwards: a margin is a min over clauses of a max over disjuncts, so the
   claim holds on a piece iff every clause has a disjunct >= 0 at every point.

A ``Leaf`` is one piece: its conditions (polynomials in state and parameters) and its clauses.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import sympy as sp

from ...claims import Claim
from ...vocabulary import SYM
from ..lattice import cnf as lattice_cnf
from ..polytope import Unsupported
from . import certificate as cert
from .polys import Cond, xrep

GAP = SYM["gap"]


@dataclass(frozen=True)
class Disjunct:
    """One alternative of a clause: ``expr >= 0`` (``> 0`` when strict)."""

    expr: sp.Expr
    strict: bool
    origin: str = ""


@dataclass
class Leaf:
    """One piece of the case split: conditions, the choices made, and the clauses of every margin."""

    conds: list[Cond]
    choices: list[str]
    clauses: dict[str, list[list[Disjunct]]] = field(default_factory=dict)
    subst: dict[sp.Basic, sp.Expr] = field(default_factory=dict)
    piece: list[Cond] = field(default_factory=list)


@dataclass
class Prepared:
    """The claim after worst-gap elimination: state symbols, gap bounds, conditions, margin options."""

    state: tuple[sp.Symbol, ...]
    gap_bounds: list[tuple[sp.Expr, bool, str]]
    conds: list[Cond]
    options: dict[str, list[Disjunct]]


def _poly_deg(e: sp.Expr, syms: tuple[sp.Symbol, ...]) -> int | None:
    if e.has(sp.Max, sp.Min):
        return None
    try:
        p = sp.Poly(sp.expand(e), *syms)
    except sp.PolynomialError:
        return None
    if any(c.has(*syms) for c in p.coeffs()):
        return None
    if p.is_zero:
        return 0
    return int(p.total_degree()) if syms else 0


def is_linear_atom(e: sp.Basic, state: tuple[sp.Symbol, ...]) -> bool:
    """A max/min whose arguments are all linear in the state (coefficients in the parameters)."""
    if not isinstance(e, (sp.Max, sp.Min)):
        return False
    if not state:
        return not any(a.has(sp.Max, sp.Min) for a in e.args)
    for a in e.args:
        d = _poly_deg(a, state)  # type: ignore[arg-type]
        if d is None or d > 1:
            return False
    return True


def prepare(claim: Claim, strict: bool, subs: dict[sp.Symbol, sp.Expr] | None = None) -> Prepared:
    """Worst-gap elimination (step 1). *subs*: parameter values fixed by the cell (e.g. d_min = 0)."""
    subs = subs or {}
    state = tuple(s for s in claim.variables if s != GAP)
    has_gap = GAP in claim.variables
    bounds: list[tuple[sp.Expr, bool, str]] = []
    conds: list[Cond] = []
    for b in claim.constraints:
        e = xrep(b.expr, subs)
        if has_gap and e.has(GAP):
            rest = e - GAP
            if rest.has(GAP):
                rest = sp.expand(rest)
            if rest.has(GAP):
                raise Unsupported(f"constraint {b.label!r} is not of the form gap - L >= 0")
            bounds.append((-rest, b.strict, b.label))
            continue
        conds.append(Cond(e, b.strict, b.label))
    if has_gap and not bounds:
        raise Unsupported("gap has no lower bound")
    options: dict[str, list[Disjunct]] = {}
    for label, m in claim.margins.items():
        m = xrep(m, subs)
        if has_gap:
            rest = m - GAP
            if rest.has(GAP):
                rest = sp.expand(rest)
            if rest.has(GAP):
                raise Unsupported(f"margin {label} is not gap + (terms free of gap)")
            options[label] = [Disjunct(L + rest, strict and not bs, f"gap at the bound '{lab}'")
                              for L, bs, lab in bounds]
        else:
            options[label] = [Disjunct(m, strict, "margin")]
    return Prepared(state, bounds, conds, options)


def _innermost_atom(exprs: list[sp.Expr], state: tuple[sp.Symbol, ...]) -> sp.Basic | None:
    for e in exprs:
        for node in sp.preorder_traversal(e):
            if isinstance(node, (sp.Max, sp.Min)) and not any(a.has(sp.Max, sp.Min) for a in node.args) \
                    and is_linear_atom(node, state):
                return node
    return None


def _implied(c: Cond, conds: list[Cond]) -> bool:
    return cert.find(c.expr, conds, strict=c.strict, max_factors=2) is not None


def split(prep: Prepared, cell_conds: list[Cond], *, prune: bool = True, max_leaves: int = 256) -> list[Leaf]:
    """Steps 2-3: the leaves of the case split on the linear max/min atoms, with lattice clauses."""
    state = prep.state
    out: list[Leaf] = []

    def exprs_of(conds: list[Cond], options: dict[str, list[Disjunct]]) -> list[sp.Expr]:
        return [c.expr for c in conds] + [d.expr for ds in options.values() for d in ds]

    def rec(conds: list[Cond], piece: list[Cond], choices: list[str], options: dict[str, list[Disjunct]],
            subst: dict[sp.Basic, sp.Expr]) -> None:
        if len(out) >= max_leaves:
            raise Unsupported(f"more than {max_leaves} pieces")
        atom = _innermost_atom(exprs_of(conds, options), state)
        if atom is None:
            leaf = Leaf([*cell_conds, *conds, *piece], choices, subst=subst, piece=list(piece))
            for label, ds in options.items():
                leaf.clauses[label] = lattice(ds, state)
            out.append(leaf)
            return
        args = list(atom.args)
        is_max = isinstance(atom, sp.Max)
        known = [*cell_conds, *conds, *piece]
        for i, ai in enumerate(args):
            new: list[Cond] = []
            empty = False
            for k, ak in enumerate(args):
                if k == i:
                    continue
                diff = sp.expand(ai - ak) if is_max else sp.expand(ak - ai)
                c = Cond(diff, False, f"{sp.sstr(ai)} {'>=' if is_max else '<='} {sp.sstr(ak)}")
                if diff.is_number:
                    if diff < 0:
                        empty = True
                        break
                    continue
                if prune and _implied(c, known + new):
                    continue
                if prune and _implied(Cond(-diff, True, "negation"), known + new):
                    empty = True
                    break
                new.append(c)
            if empty:
                continue
            rep = {atom: ai}
            rec([Cond(xrep(c.expr, rep), c.strict, c.label) for c in conds], [*piece, *new],
                [*choices, *(c.label for c in new)],
                {lab: [Disjunct(xrep(d.expr, rep), d.strict, d.origin) for d in ds] for lab, ds in options.items()},
                {**subst, atom: ai})

    rec(list(prep.conds), [], [], dict(prep.options), {})
    return out


def _sign(e: sp.Expr) -> int:
    if e.is_positive:
        return 1
    if e.is_negative:
        return -1
    return 0


def cnf(e: sp.Expr, state: tuple[sp.Symbol, ...]) -> list[list[sp.Expr]]:
    """Lattice normal form (prove/lattice.py): every max/min is expanded; a factor free of the state is a
    constant whose sign comes from the parameters' assumptions."""
    def constant(f: sp.Basic) -> bool:
        return not f.has(sp.Max, sp.Min) and not f.has(*state)

    return lattice_cnf(e, is_atom=lambda m: False, is_constant=constant, sign=_sign)


def lattice(options: list[Disjunct], state: tuple[sp.Symbol, ...]) -> list[list[Disjunct]]:
    """max over options of (min over clauses of max) -> min over clauses of max over disjuncts."""
    per = [[[Disjunct(x, d.strict, d.origin) for x in cl] for cl in cnf(d.expr, state)] for d in options]
    return [[x for cl in combo for x in cl] for combo in itertools.product(*per)]


def point_in(leaf: Leaf, values: dict[sp.Symbol, sp.Expr]) -> bool:
    """Whether an exact point (state and parameters) satisfies the leaf's conditions."""
    for c in leaf.conds:
        x = xrep(c.expr, values)
        if not x.is_number:
            return False
        if (c.strict and not x > 0) or (not c.strict and not x >= 0):
            return False
    return True
