"""Claims of ``provesafe.claims`` turned into certification problems over boxes of states.

A ``Problem`` is one claim for one rule-table row, one leader class and one interpretation reading,
with concrete parameters: the cell variables and their box, the margins as expressions in the cell
variables (each must be >= 0), the admissibility constraints, and the map back to the claim's
variables for exact replay of a counterexample.

The gap is eliminated symbolically: each margin must be affine in ``gap`` with coefficient +1
(checked), every hypothesis on ``gap`` must be a lower bound ``c gap + rest >= 0`` with c > 0, so the
worst admissible gap is the largest of these lower bounds G and the margin over the cell is
``m(gap = G) = max_i m(gap = lb_i)``; each branch is expanded so that the distance terms of the
hypothesis and of the margin cancel exactly (no interval dependency problem between them).

Claims (paper): ``braking-feasible`` (Theorem 1's proof idea, MPC (5)), ``recursive-feasibility``
(the induction step of Theorems 1-2: any feasible first move u, any admissible leader speed w;
cell variables v, vL and p, q in [0, 1] placing u and w in their admissible ranges
u = u_lo + p (u_hi - u_lo) with u_lo = max(0, v + a h), u_hi = min(v_max, v + a_max h), and w
likewise with a_L, so every point of a cell is an admissible state), ``prediction-sound`` (MPC
(5)'s leader prediction is a lower bound of the real leader travel, per leader class).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Any

import sympy as sp
from sympy.printing.repr import ReprPrinter

from .. import claims as C
from ..buildcache import cached
from ..interpretations import Interpretation, readings
from ..params import Params
from ..protocol import Protocol
from ..vocabulary import SYM

CLAIMS = ("braking-feasible", "recursive-feasibility", "prediction-sound")
RULE_KEYS = ("single.iv.follower-iv", "single.iv.follower-hv", "single.hv", "multi.iv.leader-hv")
LEADERS = ("a_i", "a_h")
HV_RULES = ("single.hv", "multi.hv", "multi.hv.processing")

p_sym = sp.Symbol("p", real=True)
"""Where the first move u lies in its admissible range [max(0, v + a h), min(v_max, v + a_max h)]: 0..1."""
q_sym = sp.Symbol("q", real=True)
"""Where the leader speed w lies in [max(0, vL + a_L h), min(v_max, vL + a_max h)]: 0..1."""


def _q(x: Fraction) -> sp.Rational:
    return sp.Rational(x.numerator, x.denominator)


class NotReducible(Exception):
    """The claim does not have the shape the certifier needs (reason in the message)."""


@dataclass(frozen=True)
class Problem:
    """One certification problem (see the module docstring). Margins are [m]."""

    claim: str
    rule_key: str
    leader: str | None
    interpretation: Interpretation
    names: tuple[str, ...]
    box: tuple[tuple[Fraction, Fraction], ...]
    margins: Mapping[str, sp.Expr]
    constraints: tuple[sp.Expr, ...]
    state: Mapping[str, sp.Expr]
    replay: C.Claim
    statement: str
    notes: tuple[str, ...] = field(default=())

    @property
    def id(self) -> str:
        leader = f"/{self.leader}-leader" if self.leader else ""
        return f"{self.claim}/{self.rule_key}{leader}"

    def fingerprint(self) -> str:
        """Identical problems (same margins, constraints and box) share one computation (memoised)."""
        cached = self.__dict__.get("_fingerprint")
        if cached is not None:
            return str(cached)
        text = repr((self.names, [(str(a), str(b)) for a, b in self.box],
                     sorted((k, srepr(m)) for k, m in self.margins.items()),
                     [srepr(c) for c in self.constraints]))
        fp = hashlib.sha256(text.encode()).hexdigest()[:16]
        object.__setattr__(self, "_fingerprint", fp)
        return fp


_REPR: dict[sp.Basic, str] = {}


class _MemoReprPrinter(ReprPrinter):
    """sympy's ``ReprPrinter`` remembering the text of every subexpression (problems share most of theirs;
    the text of a node does not depend on where it is printed). Floats are printed afresh."""

    def _print(self, expr: Any, **kwargs: Any) -> str:
        if kwargs or not isinstance(expr, sp.Basic) or isinstance(expr, sp.Float):
            return str(super()._print(expr, **kwargs))
        got = _REPR.get(expr)
        if got is None:
            got = str(super()._print(expr))
            if len(_REPR) > 200000:
                _REPR.clear()
            _REPR[expr] = got
        return got


def srepr(expr: sp.Basic) -> str:
    """``sympy.srepr(expr)`` (identical text), faster for expressions that share subexpressions."""
    return str(_MemoReprPrinter().doprint(expr))


def vehicle_class(rule_key: str) -> str:
    """The class ('iv' or 'hv') of the vehicle the rule row is for."""
    return "hv" if rule_key in HV_RULES else "iv"


def gap_bounds(claim: C.Claim) -> tuple[list[sp.Expr], list[sp.Expr]]:
    """(lower bounds of gap from the hypotheses, the constraints without gap)."""
    g = SYM["gap"]
    lows: list[sp.Expr] = []
    rest: list[sp.Expr] = []
    for b in claim.constraints:
        e = sp.expand(b.expr)
        if not e.has(g):
            rest.append(e)
            continue
        coeff = sp.expand(sp.diff(e, g))
        if not (coeff.is_Rational and coeff > 0) or sp.expand(e - coeff * g).has(g):
            raise NotReducible(f"constraint {b.label!r} is not of the form c*gap + rest >= 0 with c > 0")
        lows.append(sp.expand(-(e - coeff * g) / coeff))
    return lows, rest


def at_worst_gap(claim: C.Claim) -> tuple[dict[str, sp.Expr], sp.Expr | None, list[sp.Expr]]:
    """Margins at the worst admissible gap, the worst gap G, and the gap-free constraints."""
    g = SYM["gap"]
    lows, rest = gap_bounds(claim)
    out: dict[str, sp.Expr] = {}
    for label, m in claim.margins.items():
        if not m.has(g):
            out[label] = m
            continue
        if sp.expand(sp.diff(m, g)) != 1:
            raise NotReducible(f"margin {label} is not affine in gap with coefficient +1")
        if not lows:
            raise NotReducible("the claim puts no lower bound on gap")
        branches = [sp.expand(m.xreplace({g: lb})) for lb in lows]
        out[label] = branches[0] if len(branches) == 1 else sp.Max(*branches)
    worst = None if not lows else (lows[0] if len(lows) == 1 else sp.Max(*lows))
    return out, worst, rest


def _symbolic_claim(protocol: Protocol, params: Params, claim_id: str, rule_key: str, interp: Interpretation,
                    leader: str | None) -> C.Claim:
    """The claim of *claim_id* as ``provesafe.claims`` builds it (parameters still symbols); remembered by
    content (``buildcache``: readings that differ only where the claim does not look share one build)."""
    if claim_id == "braking-feasible":
        return cached(C.braking_feasible, protocol, rule_key, interp, params.horizon)
    if claim_id == "recursive-feasibility":
        if leader is None:
            raise ValueError("recursive-feasibility needs a leader class")
        return cached(C.step_invariance, protocol, rule_key, interp, leader_brake=leader)
    if claim_id == "prediction-sound":
        if leader is None:
            raise ValueError("prediction-sound needs a leader class")
        return cached(C.prediction_soundness, protocol, rule_key, interp, params.horizon, leader_brake=leader)
    raise ValueError(f"unknown claim {claim_id!r}")


def _claim_content(claim: C.Claim) -> tuple[object, ...]:
    """Everything of a claim that ``build_problem`` reads, as a hashable value (sympy expressions hash
    and compare structurally): equal contents give identical problems."""
    return (claim.id, claim.statement, claim.variables, claim.constraints, tuple(claim.margins.items()),
            claim.gap_hypothesis, claim.source, claim.depends_on, tuple(claim.notes))


def build_problem(protocol: Protocol, params: Params, claim_id: str, rule_key: str, interp: Interpretation,
                  leader: str | None = None, box: Mapping[str, tuple[Fraction, Fraction]] | None = None) -> Problem:
    """The certification problem of *claim_id* for one rule row / leader class / reading."""
    symbolic = _symbolic_claim(protocol, params, claim_id, rule_key, interp, leader)
    return _problem_of(symbolic, protocol, params, claim_id, rule_key, interp, leader, box)


def _problem_of(symbolic: C.Claim, protocol: Protocol, params: Params, claim_id: str, rule_key: str,
                interp: Interpretation, leader: str | None,
                box: Mapping[str, tuple[Fraction, Fraction]] | None) -> Problem:
    cls = vehicle_class(rule_key)
    subs = params.subs(cls)
    vmax = params.vehicle(cls).v_max
    values = params.values(cls)
    v, vL = SYM["v"], SYM["vL"]
    if claim_id == "braking-feasible":
        claim = symbolic.substituted(subs)
        names: tuple[str, ...] = ("v", "vL")
        default_box = [(Fraction(0), vmax), (Fraction(0), vmax)]
        state_extra: dict[str, sp.Expr] = {"v": v, "vL": vL}
        to_cell: dict[sp.Symbol, sp.Expr] = {}
    elif claim_id == "recursive-feasibility":
        if leader is None:
            raise ValueError("recursive-feasibility needs a leader class")
        claim = symbolic.substituted(subs)
        a = _q(values[protocol.rule(rule_key).a])
        aL = _q(values[leader])
        h, amax, vm = _q(values["h"]), _q(values["a_max"]), _q(vmax)
        names = ("v", "vL", "p", "q")
        unit = (Fraction(0), Fraction(1))
        default_box = [(Fraction(0), vmax), (Fraction(0), vmax), unit, unit]
        u_lo, u_hi = sp.Max(0, v + a * h), sp.Min(vm, v + amax * h)
        w_lo, w_hi = sp.Max(0, vL + aL * h), sp.Min(vm, vL + amax * h)
        u_of = u_lo + p_sym * (u_hi - u_lo)
        w_of = w_lo + q_sym * (w_hi - w_lo)
        to_cell = {C.u: u_of, C.w: w_of}
        state_extra = {"v": v, "vL": vL, "u": u_of, "w": w_of}
    elif claim_id == "prediction-sound":
        if leader is None:
            raise ValueError("prediction-sound needs a leader class")
        claim = symbolic.substituted(subs)
        names = ("vL",)
        default_box = [(Fraction(0), vmax)]
        state_extra = {"vL": vL}
        to_cell = {}
    else:
        raise ValueError(f"unknown claim {claim_id!r}")
    base = claim  # the claim with concrete parameters, in its own variables (the exact replay's reference)
    if to_cell:
        claim = C.Claim(claim.id, claim.statement, claim.variables,
                        tuple(C.Bound(b.expr.xreplace(to_cell), b.label, b.strict) for b in claim.constraints),
                        {k: m.xreplace(to_cell) for k, m in claim.margins.items()},
                        None if claim.gap_hypothesis is None else claim.gap_hypothesis.xreplace(to_cell),
                        claim.source, claim.depends_on, list(claim.notes))
    margins, worst_gap, rest = at_worst_gap(claim)
    state = dict(state_extra)
    if worst_gap is not None:
        state["gap"] = worst_gap
    chosen = list(default_box)
    if box:
        for name, (lo, hi) in box.items():
            if name not in names:
                continue
            chosen[names.index(name)] = (Fraction(lo), Fraction(hi))
    return Problem(claim_id, rule_key, leader, interp, names, tuple(chosen), margins, tuple(rest), state,
                   base, claim.statement, tuple(claim.notes))


def claim_dependencies(protocol: Protocol, params: Params, claim_id: str, rule_key: str) -> tuple[str, ...]:
    """The ambiguities the claim depends on (``Claim.depends_on``)."""
    interp = Interpretation()
    if claim_id == "braking-feasible":
        c = C.braking_feasible(protocol, rule_key, interp, params.horizon)
    elif claim_id == "recursive-feasibility":
        c = C.step_invariance(protocol, rule_key, interp, leader_brake="a_i")
    else:
        c = C.prediction_soundness(protocol, rule_key, interp, params.horizon, leader_brake="a_i")
    return c.depends_on


def leaders_for(claim_id: str, protocol: Protocol | None = None, rule_key: str | None = None,
                interp: Interpretation | None = None) -> Sequence[str | None]:
    """The leader classes (their hardest braking) a claim is certified for: none for braking-feasible; else, with a
    row and reading given, those of ``claims.model.leader_brakes`` (the paper's model under ``model.leader=model``,
    the out-of-model ones under ``hardest``), or every class."""
    if claim_id == "braking-feasible":
        return (None,)
    if protocol is None or rule_key is None:
        return LEADERS
    return C.model.leader_brakes(protocol, rule_key, interp or Interpretation())


def model_dependencies(claim_id: str, rule_key: str) -> tuple[str, ...]:
    """The model-boundary readings a problem depends on: ``model.hv-mpc`` for a row kept by an HV (the HV rule, not
    an MPC, in the paper), ``model.leader`` for a claim about the leader's braking."""
    deps = ("model.hv-mpc",) if rule_key in C.model.HV_ROWS else ()
    return deps + (() if claim_id == "braking-feasible" else ("model.leader",))


def enumerate_problems(protocol: Protocol, params: Params, interpretation: Interpretation | None = None, *,
                       claims: Sequence[str] | None = None, rule_keys: Sequence[str] | None = None,
                       box: Mapping[str, tuple[Fraction, Fraction]] | None = None) -> list[Problem]:
    """Every problem for the claims, rule rows, leader classes and readings asked for.

    interpretation: the one reading to use (its choices, defaults elsewhere); ``None``: every
    reading of every ambiguity the claim depends on.
    """
    out = []
    built: dict[tuple[object, ...], Problem] = {}
    for claim_id in claims or CLAIMS:
        if claim_id not in CLAIMS:
            raise ValueError(f"unknown claim {claim_id!r}")
        for key in rule_keys or RULE_KEYS:
            if key not in protocol.rules:
                continue
            deps = (*claim_dependencies(protocol, params, claim_id, key), *model_dependencies(claim_id, key))
            chosen = readings(deps) if interpretation is None else [interpretation.restricted(deps)]
            for reading in chosen:
                if not C.model.mpc_in_model(key, reading):
                    continue  # an HV drives by the HV rule: MPC (5) claims are out of the paper's model
                for leader in leaders_for(claim_id, protocol, key, reading):
                    symbolic = _symbolic_claim(protocol, params, claim_id, key, reading, leader)
                    content = (claim_id, key, leader, _claim_content(symbolic))
                    first = built.get(content)
                    if first is None:  # the costly part (substitution, worst gap, expansion) once per content
                        first = built[content] = _problem_of(symbolic, protocol, params, claim_id, key, reading,
                                                             leader, box)
                        out.append(first)
                    else:
                        out.append(_for_reading(first, reading))
    return out


def _for_reading(problem: Problem, reading: Interpretation) -> Problem:
    """*problem* (built for another reading whose claim is identical) for *reading*; the fingerprint,
    which covers the margins, constraints and box only, is shared."""
    copy = replace(problem, interpretation=reading)
    object.__setattr__(copy, "_fingerprint", problem.fingerprint())
    return copy
