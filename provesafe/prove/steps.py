"""The building blocks of the prove obligations: the ``Part`` and ``Spec`` records, claims with the parameters
substituted, the exact replays that check a part's counterexample, and the part builders that several families
of obligations share (Theorems 1-2 in ``obligations.py``, the paper's other statements in ``statements.py``, the
lane changes in ``lanechange.py``). It imports none of those modules, so each builds on it without a cycle.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction

import sympy as sp

from .. import claims as C
from ..claims import Bound, Claim
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..vocabulary import SYM
from . import replay as R
from .memo import cached

v, vL, gap, h, d_min, v_max, a_max = (SYM[n] for n in ("v", "vL", "gap", "h", "d_min", "v_max", "a_max"))
a_i, a_h = SYM["a_i"], SYM["a_h"]
u, w = C.u, C.w

Replay = Callable[[dict[str, Fraction]], R.ReplayResult]
PREDICTION = ("lead.index", "lead.clip", "lead.accel")


@dataclass
class Part:
    """One claim of an obligation (parameters substituted), its role and its replay."""

    name: str
    claim: Claim
    role: str
    replay: Replay
    strict: bool = False

    @property
    def cls(self) -> str:
        """The vehicle class whose a_max / v_max the claim's parameters take."""
        return "hv" if "class=hv" in self.claim.notes else "iv"


@dataclass
class Spec:
    """An obligation: id, the precise claim, the paper's passage, the ambiguities it may depend on."""

    id: str
    claim: str
    source: str
    deps: tuple[str, ...]
    build: Callable[[Protocol, Params, Interpretation], list[Part]] | None = None
    custom: Callable[..., object] | None = None
    notes: list[str] = field(default_factory=list)
    assumptions: tuple[str, ...] = ()
    """Ids in ``ASSUMPTIONS``: what a ``proved`` verdict of this obligation takes for granted (a proved
    obligation that assumes something the report refutes is not unconditional safety)."""


@dataclass(frozen=True)
class Assumption:
    """A hypothesis an obligation takes for granted, and the obligations (or report rows) that decide it."""

    id: str
    text: str
    checked_by: tuple[str, ...]


ASSUMPTIONS: dict[str, Assumption] = {a.id: a for a in (
    Assumption("mpc5-feasible", "MPC (5) (rule D0_s(., ., a^i_min)) has a feasible solution at every step",
               ("thm1.braking-feasible", "thm1.recursive-feasibility", "braking-feasible/single.iv.follower-iv",
                "hunt.mpc-infeasible")),
    Assumption("mpc5-d1-feasible", "MPC (5) with D1_s (an IV followed by an HV) has a feasible solution at every "
               "step", ("thm2.d1-invariance", "braking-feasible/single.iv.follower-hv", "hunt.mpc-infeasible")),
    Assumption("mpc5-ds-feasible", "MPC (5) with d_s(., a^h_min) (an IV following an HV, multi-lane) has a "
               "feasible solution at every step", ("thm3.iv-follows-hv-ds", "braking-feasible/multi.iv.leader-hv",
                                                   "hunt.multi-lane.mpc-infeasible")),
    Assumption("hv-rule-kept", "every HV keeps gap > D0_s(v, vL, a^h_min) at every step (the rule is realisable)",
               ("hv.rule-realisable", "hv.rule-realisable-hv-leader", "hunt.hv-rule", "hunt.multi-lane.hv-rule")),
)}


def _cls(rule_key: str) -> str:
    return C.rule_class(rule_key)


def _sub(claim: Claim, params: Params, cls: str = "iv") -> Claim:
    """The claim as built from the protocol (parameters are substituted by the engine, class *cls*);
    where it quantifies over ``gap``, the leader is ahead (gap > 0, the theorems' x^i < x^j)."""
    cons = claim.constraints
    if gap in claim.variables and not any(b.label.startswith("gap > 0") for b in cons):
        cons = (*cons, Bound(gap, "gap > 0 (leader ahead)", True))
    return Claim(claim.id, claim.statement, claim.variables, cons, claim.margins, claim.gap_hypothesis,
                 claim.source, claim.depends_on, [*claim.notes, f"class={cls}"])


def _a(params: Params, name: str) -> Fraction:
    return params.a_i if name == "a_i" else params.a_h


# -- replays -------------------------------------------------------------------------------------

def _static(fn: Callable[[dict[str, Fraction]], Fraction], what: str) -> Replay:
    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        m = fn(pt)
        return R.ReplayResult(m < 0, m, what)
    return run


def _horizon_replay(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str) -> Replay:
    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        res = R.horizon(protocol, interp, params, rule_key, pt["v"], pt["vL"], pt["gap"])
        hyp = pt["gap"] - R.rule_distance(protocol, interp, params, rule_key, pt["v"], pt["vL"])
        res.admissible = hyp >= 0
        res.violated = res.violated and res.admissible
        res.detail += f"; initial condition gap - D(v, vL) = {hyp}"
        return res
    return run


def _step_replay(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str, leader: str,
                 *, first_move: str, target: str, floor: Fraction = Fraction(0), strict: bool = False,
                 hypothesis: bool = True, hv_rule: bool = False, own_brake: Fraction | None = None) -> Replay:
    """first_move: 'any' (must meet MPC (5)'s k=0 constraint) or 'brake'; target: 'distance'
    (gap' >= D(u, w)) or 'gap' (gap' >= floor, > when strict)."""
    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        vv, vl, g = pt["v"], pt["vL"], pt["gap"]
        a = own_brake if own_brake is not None else _a(params, protocol.rule(rule_key).a)
        uu = R.braking_speeds(vv, a, params, _cls(rule_key), 1)[0] if first_move == "brake" else pt["u"]
        r = R.one_step(protocol, interp, params, rule_key, leader, vv, vl, g, uu, pt["w"], own_brake)
        ok = r["u_admissible"] and r["w_admissible"]
        if first_move == "any" and not hv_rule:
            ok = ok and r["k0"] >= 0
        if hypothesis:
            ok = ok and r["hypothesis"] >= 0
        if target == "distance":
            m = r["target"]
            if hv_rule:
                ok = ok and True
            bad = m < 0
        else:
            m = r["gap1"] - floor
            bad = m <= 0 if strict else m < 0
            if hv_rule:
                ok = ok and r["target"] > 0 and g > 0
            elif floor == 0:
                ok = ok and g > 0
            else:
                ok = ok and g >= floor
        return R.ReplayResult(bad and ok, m, f"one slot: u={uu}, w={pt['w']}, gap'={r['gap1']}", ok,
                              R.step_report({**r, "u": uu, "w": pt["w"]}))
    return run


# -- claim builders ----------------------------------------------------------------------------------

def _gap_step_claim(protocol: Protocol, rule_key: str, interp: Interpretation, leader: str, floor: sp.Expr,
                    strict: bool, with_hypothesis: bool) -> Claim:
    """gap >= floor (> 0 when strict) and a first move meeting MPC (5)'s k=0 constraint give
    gap' = gap + (w - u) h >= floor (> when strict) after any admissible leader speed w."""
    si = cached(C.step_invariance, protocol, rule_key, interp, leader_brake=leader, any_first_move=True)
    cons = [b for b in si.constraints if b.label != "initial condition"]
    cons.append(Bound(gap - floor, "invariant", strict))
    if with_hypothesis:
        cons += [b for b in si.constraints if b.label == "initial condition"]
    return Claim("gap-step", "", si.variables, tuple(cons), {"t+h": gap + (w - u) * h - floor},
                 source=si.source)


def _hv_gap_step_claim(protocol: Protocol, interp: Interpretation, with_hypothesis: bool) -> Claim:
    """An HV with gap > 0 that keeps its rule at t+h (gap' > D0(u, w, a_h)) has gap' > 0."""
    rk = "single.hv"
    a = C.rule_braking(protocol, rk)
    cons = [*C.speed_box(),
            Bound(w, "w >= 0"), Bound(w - (vL + a_i * h), "w >= vL + a_i h"),
            Bound(v_max - w, "w <= v_max"), Bound(vL + a_max * h - w, "w <= vL + a_max h"),
            Bound(u, "u >= 0"), Bound(u - (v + a * h), "u >= v + a h"),
            Bound(v_max - u, "u <= v_max"), Bound(v + a_max * h - u, "u <= v + a_max h"),
            Bound(gap, "gap > 0", True),
            Bound(gap + (w - u) * h - cached(C.initial_distance, protocol, rk, interp, speed=u, lead_speed=w),
                  "rule kept at t+h", True)]
    if with_hypothesis:
        cons.append(Bound(gap - cached(C.initial_distance, protocol, rk, interp), "rule kept at t"))
    return Claim("hv-gap-step", "", (v, vL, gap, u, w), tuple(cons), {"t+h": gap + (w - u) * h})


def _static_claim(variables: tuple[sp.Symbol, ...], margin: sp.Expr, box: list[Bound], label: str = "margin") -> Claim:
    return Claim("static", "", variables, tuple(box), {label: margin})


def _speed_box_1(sym: sp.Symbol) -> list[Bound]:
    return [Bound(sym, f"{sym} >= 0"), Bound(v_max - sym, f"{sym} <= v_max")]


def static_obstacle_claim(protocol: Protocol, rule_key: str, interp: Interpretation, horizon: int) -> Claim:
    """MPC (15)'s constraints w.r.t. c^l (``claims.lane_change.cl_margins``) for the maximal-braking plan,
    given condition (ii) as the protocol defines it (``claims.lane_change.condition_margin``) [m]."""
    plan = C.braking_plan(protocol, rule_key, horizon)
    margins = C.lane_change.cl_margins(protocol, interp, horizon, plan)
    cond = C.lane_change.condition_margin(protocol, "iv.ii", interp)
    cons = (*_speed_box_1(v), Bound(cond, "condition (ii)"))
    return Claim("static-obstacle", "", (v, gap), cons, margins, gap_hypothesis=gap - cond)


def monotone_claim(protocol: Protocol, rule_key: str, interp: Interpretation) -> Claim:
    """Every polynomial piece of the rule's distance is non-decreasing in the own speed v."""
    from .decide import _cnf
    dist = cached(C.initial_distance, protocol, rule_key, interp)
    pieces = [x for cl in _cnf(dist, (v, vL)) for x in cl]
    margins = {f"dD/dv piece {i}": sp.diff(p, v) for i, p in enumerate(pieces)}
    return Claim("monotone", "", (v, vL), tuple(C.speed_box()), margins)


def _braking_part(protocol: Protocol, params: Params, interp: Interpretation, rule_key: str) -> Part:
    cl = _sub(cached(C.braking_feasible, protocol, rule_key, interp, params.horizon), params, _cls(rule_key))
    return Part(f"braking-feasible[{rule_key}]", cl, "all", _horizon_replay(protocol, interp, params, rule_key))


def _step_parts(protocol: Protocol, params: Params, interp: Interpretation, rule_key: str, leader: str,
                moves: tuple[str, ...] = ("brake", "any")) -> list[Part]:
    out = []
    for mv in moves:
        si = cached(C.step_invariance, protocol, rule_key, interp, leader_brake=leader, any_first_move=(mv == "any"))
        cl = _sub(si, params, _cls(rule_key))
        out.append(Part(f"step[{rule_key}, first move {mv}, leader {leader}]", cl, "all",
                        _step_replay(protocol, interp, params, rule_key, leader, first_move=mv, target="distance")))
    return out


def _gap_invariant(rule_key: str, leader: str, kind: str) -> Callable[[Protocol, Params, Interpretation], list[Part]]:
    def build(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
        strict = kind == "positive"
        floor = sp.Integer(0) if strict else d_min
        ffloor = Fraction(0) if strict else params.d_min
        cls = _cls(rule_key)
        parts = []
        if not strict:
            hyp = cached(C.initial_distance, protocol, rule_key, interp)
            base = Claim("base", "", (v, vL, gap), (*C.speed_box(), Bound(gap - hyp, "initial condition"),
                                                    Bound(gap, "gap > 0", True)), {"t": gap - d_min})
            def fn(pt: dict[str, Fraction]) -> Fraction:
                hypv = pt["gap"] - R.rule_distance(protocol, interp, params, rule_key, pt["v"], pt["vL"])
                return pt["gap"] - params.d_min if hypv >= 0 and pt["gap"] > 0 else Fraction(0)
            parts.append(Part("base: initial condition implies gap >= d_min", _sub(base, params, cls), "all",
                              _static(fn, "gap - d_min at the initial time")))
        for role, with_h in (("prove", False), ("refute", True)):
            cl = _sub(_gap_step_claim(protocol, rule_key, interp, leader, floor, strict, with_h), params, cls)
            parts.append(Part(f"step ({'from the theorem hypothesis' if with_h else 'invariant'})", cl, role,
                              _step_replay(protocol, interp, params, rule_key, leader, first_move="any",
                                           target="gap", floor=ffloor, strict=strict, hypothesis=with_h),
                              strict=strict))
        return parts
    return build
