"""Counterexample families: a violating state as expressions in the parameters.

Search: at parameter sets drawn inside a cell (``space.sample``) the per-set engine
(``prove.engine.decide_part``) decides the part exactly; every counterexample it replays is
*lifted*: the constraints tight at the point (the claim's linear constraints and the boundaries
of its clips) are solved for the state with the parameters as symbols; when they leave freedom,
the stationarity of the failing polynomial on that face is added (the per-set minimiser is a
critical point there). A lifted point that reproduces the per-set point exactly is a candidate.

Check: the family's gap is (G - rest)/2 with G the largest gap bound and rest the margin minus
gap; at that gap the margin is (G + rest)/2, so the family violates the claim wherever every
bound gives ``L_j + rest < 0`` and the state satisfies the claim's gap-free constraints. Each of
these is a condition on the parameters only; ``conditions.prove_on`` proves it for the whole
cell (certificates) or leaves it open. A family whose conditions are all proved is a
counterexample for every parameter set of the cell; it is also replayed exactly (``Fraction``,
by the part's own replay, which simulates rather than evaluates the claim) at several random
parameter sets of the cell and at several horizons.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import sympy as sp

from ...claims import Claim
from ...params import Params, fstr
from ...vocabulary import SYM
from . import conditions as CO
from .pieces import GAP, Unsupported, is_linear_atom, prepare
from .polys import Cond, xrep
from .space import Cell, values

Point = dict[str, sp.Expr]


@dataclass
class Family:
    """A violating state x(p) of one part and margin, with the conditions it needs on the parameters."""

    part: str
    margin: str
    state: Point
    proved: list[CO.Proved] = field(default_factory=list)
    open: list[Cond] = field(default_factory=list)
    replays: list[dict[str, Any]] = field(default_factory=list)
    source: str = ""

    @property
    def valid(self) -> bool:
        return not self.open

    def at(self, p: Params, cls: str = "iv") -> dict[str, Fraction]:
        vals = values(p, cls)
        out = {}
        for k, e in self.state.items():
            x = xrep(e, vals)
            if not x.is_Rational:
                x = sp.nsimplify(x)
            if not x.is_Rational:
                raise ValueError(f"{k} = {x} is not rational")
            out[k] = Fraction(int(x.p), int(x.q))
        return out

    def to_dict(self) -> dict[str, Any]:
        return {"part": self.part, "margin": self.margin,
                "state": {k: sp.sstr(v) for k, v in self.state.items()},
                "conditions_proved": [c.to_dict() for c in self.proved],
                "conditions_open": [c.text() for c in self.open],
                "replays": self.replays, "found_from": self.source}


def _linear_exprs(claim: Claim, state: tuple[sp.Symbol, ...]) -> list[sp.Expr]:
    """Expressions whose vanishing may make a point extreme: gap-free linear constraints, clip boundaries."""
    out: list[sp.Expr] = []
    for b in claim.constraints:
        if b.expr.has(GAP):
            continue
        e = b.expr
        if not e.has(sp.Max, sp.Min):
            try:
                if sp.Poly(e, *state).total_degree() <= 1:
                    out.append(e)
            except sp.PolynomialError:
                pass
    exprs = [b.expr for b in claim.constraints] + list(claim.margins.values())
    for e in exprs:
        for node in sp.preorder_traversal(e):
            if is_linear_atom(node, state):
                args = list(node.args)
                for i in range(len(args)):
                    for j in range(i + 1, len(args)):
                        out.append(sp.expand(args[i] - args[j]))
    seen: list[sp.Expr] = []
    for e in out:
        if e not in seen and not e.is_number and e.has(*state):
            seen.append(e)
    return seen


def _basis() -> list[sp.Expr]:
    """Speeds a corner of the state space is made of: rest, v_max, multiples of a h (slots of braking)."""
    a_i, a_h, h, v_max, a_max = (SYM[n] for n in ("a_i", "a_h", "h", "v_max", "a_max"))
    out: list[sp.Expr] = [sp.Integer(0), v_max, a_max * h, v_max + a_i * h, v_max + a_h * h]
    for k in range(1, 9):
        out += [-sp.Rational(k, 2) * a_i * h, -sp.Rational(k, 2) * a_h * h]
    out += [v_max / 2, v_max / 4]
    return out


class Evaluator:
    """The family conditions of one claim and margin at one parameter set, compiled to exact functions
    of the state (fast: many candidate states are screened before one is checked symbolically)."""

    def __init__(self, claim: Claim, strict: bool, margin: str, pv: dict[sp.Symbol, sp.Expr]) -> None:
        from ...compile import exact_function
        self.state = [s for s in claim.variables if s != GAP]
        names = [str(s) for s in self.state]
        self.cons = []
        self.bounds = []
        has_gap = GAP in claim.variables
        for b in claim.constraints:
            if has_gap and b.expr.has(GAP):
                continue
            self.cons.append((exact_function(xrep(b.expr, pv), names), b.strict))
        m = claim.margins[margin]
        if has_gap:
            prep = prepare(claim, strict)
            rest = m - GAP
            self.bounds = [exact_function(xrep(L + rest, pv), names) for L, _, _ in prep.gap_bounds]
        else:
            self.bounds = [exact_function(xrep(m, pv), names)]
        self.strict_margin = strict and not has_gap

    def violates(self, x: list[Fraction]) -> bool:
        try:
            for f, st in self.cons:
                val = f(*x)
                if (st and not val > 0) or (not st and not val >= 0):
                    return False
            for f in self.bounds:
                val = f(*x)
                if not (val <= 0 if self.strict_margin else val < 0):
                    return False
        except (TypeError, ValueError, ZeroDivisionError):
            return False
        return True


def snapped(claim: Claim, strict: bool, margin: str, point: dict[str, Fraction], p: Params, cls: str,
            *, per_coordinate: int = 5, limit: int = 5000) -> list[Point]:
    """Families from the per-set point with every state coordinate replaced by a corner value (``_basis``:
    the nearest ones first, rest and v_max always), or by its value scaled to the speed unit |a_i| h
    (dimensional analysis: a dimensionally consistent claim fails at the scaled state of the scaled
    parameters); only candidates violating the claim at *p* (screened exactly) are returned."""
    import itertools

    state = [s for s in claim.variables if s != GAP]
    pv = values(p, cls)
    ev = Evaluator(claim, strict, margin, pv)
    unit = (-SYM["a_i"] * SYM["h"])
    u0 = xrep(unit, pv)
    basis = [(b, xrep(b, pv)) for b in _basis()]
    choices: list[list[tuple[sp.Expr, Fraction]]] = []
    for s in state:
        x = sp.Rational(point[str(s)].numerator, point[str(s)].denominator)
        near = sorted(basis, key=lambda t: abs(float(t[1] - x)))
        opts = [b for b in near[:per_coordinate]]
        for must in basis[:2]:
            if must not in opts:
                opts.append(must)
        opts.append((sp.nsimplify(x / u0, rational=True) * unit, x))
        choices.append([(e, Fraction(int(val.p), int(val.q))) for e, val in opts if val.is_Rational])
    out: list[Point] = []
    for combo in itertools.islice(itertools.product(*choices), limit):
        if ev.violates([val for _, val in combo]):
            out.append({str(s): e for s, (e, _) in zip(state, combo, strict=True)})
            if len(out) >= 3:
                break
    return out


def violates_at(claim: Claim, strict: bool, margin: str, state: Point, pv: dict[sp.Symbol, sp.Expr]) -> bool:
    """Whether the family's conditions all hold at the parameter values *pv* (exact)."""
    ev = Evaluator(claim, strict, margin, pv)
    vals = []
    for s in ev.state:
        x = xrep(state[str(s)], pv)
        if not x.is_Rational:
            return False
        vals.append(Fraction(int(x.p), int(x.q)))
    return ev.violates(vals)


def lift(claim: Claim, strict: bool, point: dict[str, Fraction], p: Params, cls: str) -> list[Point]:
    """Candidate families through the per-set counterexample *point* at parameters *p*."""
    state = tuple(s for s in claim.variables if s != GAP)
    names = {str(s): s for s in state}
    pv = values(p, cls)
    xv = {names[k]: sp.Rational(v.numerator, v.denominator) for k, v in point.items() if k in names}
    full = {**pv, **xv}
    tight = [e for e in _linear_exprs(claim, state) if xrep(e, full) == 0]
    cands: list[Point] = []
    base = _solve(tight, state)
    if base is None:
        return []
    sol, free = base
    if not free:
        cands.append({str(s): sol[s] for s in state})
    else:
        # stationarity of the candidate margins (at the worst gap) on the face
        try:
            prep = prepare(claim, strict)
        except Unsupported:
            return []
        polys = []
        for ds in prep.options.values():
            for d in ds:
                e = _resolve_at(d.expr, full)
                if e is not None:
                    polys.append(e)
        if polys:
            polys.append(sp.Add(*polys))
        for f in polys:
            g = xrep(f, sol)
            eqs = [sp.diff(g, t) for t in free]
            try:
                s2 = sp.solve(eqs, free, dict=True)
            except NotImplementedError:
                continue
            for s in s2:
                if set(s) != set(free):
                    continue
                cand = {str(x): sp.factor(sp.together(xrep(sol[x], s))) for x in state}
                cands.append(cand)
    out = []
    for c in cands:
        ok = all(c[str(x)].xreplace(pv) == xv[x] for x in state if x in xv)
        if ok and c not in out:
            out.append(c)
    return out


def _solve(eqs: list[sp.Expr], state: tuple[sp.Symbol, ...]) -> tuple[dict[sp.Symbol, sp.Expr], list[sp.Symbol]] | None:
    """A solution of the tight equations (state as expressions in the parameters and free state symbols)."""
    if not eqs:
        return {s: s for s in state}, list(state)
    sols = sp.linsolve(eqs, list(state))
    if not sols:
        return None
    (sol,) = list(sols)
    mapping = dict(zip(state, sol, strict=True))
    free = sorted({s for e in sol for s in e.free_symbols if s in state}, key=lambda s: s.name)  # type: ignore
    return {k: sp.factor(sp.together(v)) if not v.has(sp.Max, sp.Min) else v for k, v in mapping.items()}, free


def _resolve_at(e: sp.Expr, full: dict[sp.Symbol, sp.Expr]) -> sp.Expr | None:
    """*e* with every max/min replaced by the argument that is largest (smallest) at the point."""
    def rep(node: sp.Basic) -> sp.Basic:
        if isinstance(node, (sp.Max, sp.Min)):
            vals = [xrep(a, full) for a in node.args]
            if not all(v.is_number for v in vals):
                return node
            pick = max(range(len(vals)), key=lambda i: vals[i]) if isinstance(node, sp.Max) else \
                min(range(len(vals)), key=lambda i: vals[i])
            return node.args[pick]
        return node
    out = e
    for _ in range(6):
        new = out.replace(lambda x: isinstance(x, (sp.Max, sp.Min)), rep)
        if new == out:
            break
        out = new
    return None if out.has(sp.Max, sp.Min) else out


def _tidy(e: sp.Expr) -> sp.Expr:
    """A cheap normal form (no sympy.simplify: it is slow on max/min): expand a polynomial part."""
    return sp.expand(e) if not e.has(sp.Max, sp.Min) else e


def family_conditions(claim: Claim, strict: bool, margin: str, state: Point) -> tuple[list[Cond], Point]:
    """The parameter conditions under which *state* (with the family's gap) violates *margin*."""
    xs = {s: state[str(s)] for s in claim.variables if s != GAP}
    conds: list[Cond] = []
    for b in claim.constraints:
        if GAP in claim.variables and b.expr.has(GAP):
            continue
        conds.append(Cond(_tidy(xrep(b.expr, xs)), b.strict, f"state: {b.label}"))
    point = dict(state)
    if GAP in claim.variables:
        prep = prepare(claim, strict)
        m = claim.margins[margin]
        rest = sp.expand(m - GAP) if (m - GAP).has(GAP) else m - GAP
        bounds = [xrep(L, xs) for L, _, _ in prep.gap_bounds]
        for (_L, _, lab), Lx in zip(prep.gap_bounds, bounds, strict=True):
            conds.append(Cond(_tidy(-(Lx + xrep(rest, xs))), True, f"violated at the bound '{lab}'"))
        G = sp.Max(*bounds) if len(bounds) > 1 else bounds[0]
        point["gap"] = (G - xrep(rest, xs)) / 2
    else:
        val = xrep(claim.margins[margin], xs)
        conds.append(Cond(_tidy(-val), not strict, f"margin {margin} violated"))
    return conds, point


def check(claim: Claim, strict: bool, part: str, margin: str, state: Point, cell: Cell) -> Family:
    """The family's conditions, each proved on *cell* or left open."""
    conds, point = family_conditions(claim, strict, margin, state)
    fam = Family(part, margin, point)
    for c in conds:
        pr, where = CO.prove_or_where(c, cell)
        if pr is None:
            fam.open += [w for w in where if w not in fam.open]
        else:
            fam.proved.append(pr)
    return fam


def replay(fam: Family, build: Any, samples: list[Params], cls: str) -> None:
    """Replay the family exactly with the part's own replay at each parameter set (fills fam.replays)."""
    for p in samples:
        parts = [x for x in build(p) if x.name == fam.part]
        if not parts:
            continue
        pt = fam.at(p, cls)
        rr = parts[0].replay(pt)
        fam.replays.append({"params": {k: fstr(v) for k, v in p.values(cls).items() if k != "W"},
                            "horizon": p.horizon, "point": {k: fstr(v) for k, v in pt.items()},
                            "violated": bool(rr.violated), "margin": fstr(rr.margin), "detail": rr.detail})


__all__ = ["SYM", "Family", "check", "family_conditions", "lift", "replay"]
