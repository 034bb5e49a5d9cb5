"""The proof obligations of ``provesafe prove``: what each claim of the paper says, as Claims.

Every obligation is built from the protocol (``Protocol`` distances, rule table and leader
prediction) through ``provesafe.claims``; nothing here re-types a formula. An obligation has
*parts*, each a ``Claim`` to decide plus the exact replay of a counterexample of that part:

* role ``all``: must be proved for the obligation to be proved; a replayed violation refutes it;
* role ``prove``: an invariant step over a superset of the reachable states (proves, never refutes);
* role ``refute``: the same step restricted to states satisfying the theorem's hypothesis, so a
  violation is a concrete trajectory from an admissible initial state (refutes, never proves).
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction

import sympy as sp

from .. import claims as C
from ..claims import Bound, Claim
from ..compile import exact_function, to_fraction
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..vocabulary import SYM
from . import lanechange as LCH
from . import replay as R
from .memo import cached
from .steps import (  # noqa: F401  (re-exported: engine, special, symbolic import them from here)
    ASSUMPTIONS,
    PREDICTION,
    Assumption,
    Part,
    Replay,
    Spec,
    _a,
    _braking_part,
    _cls,
    _gap_invariant,
    _gap_step_claim,
    _horizon_replay,
    _hv_gap_step_claim,
    _speed_box_1,
    _static,
    _static_claim,
    _step_parts,
    _step_replay,
    _sub,
    a_h,
    a_i,
    a_max,
    d_min,
    gap,
    h,
    monotone_claim,
    static_obstacle_claim,
    u,
    v,
    v_max,
    vL,
    w,
)

# -- the obligations -------------------------------------------------------------------------------

def _d0_floor(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    floor = d_min - a_i * h ** 2 / 2
    margin = protocol.call("D0", interp, v=v, vL=vL, a=a_i) - floor
    cl = _sub(_static_claim((v, vL), margin, C.speed_box()), params)

    def fn(pt: dict[str, Fraction]) -> Fraction:
        d0 = R.distance(protocol, interp, params, "D0", v=pt["v"], vL=pt["vL"], a=params.a_i)
        return d0 - (params.d_min - params.a_i * params.h ** 2 / 2)
    return [Part("floor", cl, "all", _static(fn, "D0_s(v, vL, a_i) - (d_min - a_i h^2/2)"))]


def _thm1_braking(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    return [_braking_part(protocol, params, interp, "single.iv.follower-iv")]


def _thm1_invariance(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    return _step_parts(protocol, params, interp, "single.iv.follower-iv", "a_i")


def _thm2_follower(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    margin = protocol.call("D0", interp, v=v, vL=vL, a=a_h) - protocol.call("D0", interp, v=v, vL=vL, a=a_i)
    cl = _sub(_static_claim((v, vL), margin, C.speed_box()), params)

    def fn(pt: dict[str, Fraction]) -> Fraction:
        return (R.distance(protocol, interp, params, "D0", v=pt["v"], vL=pt["vL"], a=params.a_h)
                - R.distance(protocol, interp, params, "D0", v=pt["v"], vL=pt["vL"], a=params.a_i))
    return [Part("follower condition", cl, "all",
                 _static(fn, "D0_s(vF, v, a_h) - D0_s(vF, v, a_i) with vF as 'v' and the IV's speed as 'vL'"))]


def _thm2_iv_follows_hv(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    rk = "single.iv.follower-iv"
    return [*_step_parts(protocol, params, interp, rk, "a_h"), _braking_part(protocol, params, interp, rk)]


def _thm2_d1_invariance(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    rk = "single.iv.follower-hv"
    return [*_step_parts(protocol, params, interp, rk, "a_i"), _braking_part(protocol, params, interp, rk)]


def _thm2_d1_moving(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    rk = "single.iv.follower-hv"
    a = C.rule_braking(protocol, rk)
    cl = cached(C.step_invariance, protocol, rk, interp, leader_brake="a_i", any_first_move=False)
    cl = Claim(cl.id, cl.statement + "; follower and leader still moving after the slot", cl.variables,
               (*cl.constraints, Bound(v + a * h, "v + a h >= 0 (follower still moving)"),
                Bound(vL + a_i * h, "vL + a_i h >= 0 (leader still moving)")), cl.margins, cl.gap_hypothesis,
               cl.source, cl.depends_on)
    return [Part("braking step away from standstill", _sub(cl, params), "all",
                 _step_replay(protocol, interp, params, rk, "a_i", first_move="brake", target="distance"))]


def _hv_no_collision(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    parts = []
    for role, with_h in (("prove", False), ("refute", True)):
        cl = _sub(_hv_gap_step_claim(protocol, interp, with_h), params, "hv")
        parts.append(Part(f"step ({'rule kept at t and t+h' if with_h else 'invariant gap > 0'})", cl, role,
                          _step_replay(protocol, interp, params, "single.hv", "a_i", first_move="any", target="gap",
                                       strict=True, hypothesis=with_h, hv_rule=True), strict=True))
    return parts


def hv_braking_step_claim(protocol: Protocol, interp: Interpretation, leader: str) -> Claim:
    """An HV keeping its rule at t (gap >= D(v, vL)) that brakes with its class's a^h_min (whatever
    the rule's a slot says) keeps it at t+h: gap + (w - u) h >= D(u, w), u = max(0, v + a_h h)."""
    rk = "single.hv"
    aL = SYM[leader]
    first = sp.Max(0, v + a_h * h)
    hyp = cached(C.initial_distance, protocol, rk, interp)
    cons = (*C.speed_box(), Bound(w, "w >= 0"), Bound(w - (vL + aL * h), "w >= vL + a_L h"),
            Bound(v_max - w, "w <= v_max"), Bound(vL + a_max * h - w, "w <= vL + a_max h"),
            Bound(gap - hyp, "initial condition"))
    margin = gap + (w - first) * h - cached(C.initial_distance, protocol, rk, interp, speed=first, lead_speed=w)
    return Claim("hv-braking-step", f"HV rule kept after braking with a_h, leader braking >= {leader}",
                 (v, vL, gap, w), cons, {"t+h": margin}, gap_hypothesis=hyp, source="Rule for HVs in single lane")


def _hv_realisable_for(leader: str) -> Callable[[Protocol, Params, Interpretation], list[Part]]:
    def build(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
        cl = _sub(hv_braking_step_claim(protocol, interp, leader), params, "hv")
        return [Part(f"HV braking with a_h, leader braking >= {leader}", cl, "all",
                     _step_replay(protocol, interp, params, "single.hv", leader, first_move="brake",
                                  target="distance", own_brake=params.a_h))]
    return build


def _hv_realisable_in_model(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    """``hv.rule-realisable`` with the leader's braking from ``claims.model`` (reading ``model.leader``)."""
    return _hv_realisable_for(C.model.hv_leader_brake(protocol, "single.hv", interp))(protocol, params, interp)


def _prediction_sound(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    rk = "single.iv.follower-iv"
    cl = _sub(cached(C.prediction_soundness, protocol, rk, interp, params.horizon, leader_brake="a_i"), params)

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        real = R.braking_speeds(pt["vL"], params.a_i, params, "iv", params.horizon)
        x_real = x_pred = Fraction(0)
        worst = None
        for k in range(params.horizon):
            x_real = R.step_1d(x_real, real[k], params.h)
            x_pred = R.step_1d(x_pred, R.predicted_leader(protocol, interp, params, rk, pt["vL"], k)[1], params.h)
            m = x_real - x_pred
            if worst is None or m < worst[0]:
                worst = (m, k)
        assert worst is not None
        return R.ReplayResult(worst[0] < 0, worst[0],
                              f"real (braking a_i) minus predicted leader position, k={worst[1]}")
    return [Part("prediction below every reachable leader position", cl, "all", run)]


def _platoon_floor(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    margin = protocol.call("D0", interp, v=v, vL=v, a=a_i) - (a_i * h ** 2 / 2 + d_min)
    cl = _sub(_static_claim((v,), margin, _speed_box_1(v)), params)

    def fn(pt: dict[str, Fraction]) -> Fraction:
        return (R.distance(protocol, interp, params, "D0", v=pt["v"], vL=pt["v"], a=params.a_i)
                - (params.a_i * params.h ** 2 / 2 + params.d_min))
    return [Part("steady platoon", cl, "all", _static(fn, "D0_s(v, v, a_i) - (a_i h^2/2 + d_min)"))]


def _thm3_ds(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    margin = protocol.call("ds", interp, v=v, a=a_h) - protocol.call("D0", interp, v=v, vL=vL, a=a_h)
    cl = _sub(_static_claim((v, vL), margin, C.speed_box()), params)

    def fn(pt: dict[str, Fraction]) -> Fraction:
        return (R.distance(protocol, interp, params, "ds", v=pt["v"], a=params.a_h)
                - R.distance(protocol, interp, params, "D0", v=pt["v"], vL=pt["vL"], a=params.a_h))
    return [Part("domination", cl, "all", _static(fn, "d_s(v, a_h) - D0_s(v, vL, a_h)"))]


def _thm3_follow(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    rk = "multi.iv.leader-hv"
    return [*_step_parts(protocol, params, interp, rk, "a_h"), _braking_part(protocol, params, interp, rk)]


def _lanechange(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    lproto, rk = C.lane_change.cj_protocol(protocol, interp)
    parts = [_braking_part(lproto, params, interp, rk)]
    cl = _sub(static_obstacle_claim(lproto, rk, interp, params.horizon), params)
    a_name = lproto.rule(rk).a
    cond_ii = exact_function(protocol.condition_rhs("iv.ii", interp).xreplace(params.subs("iv")), ["v"])

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        a = _a(params, a_name)
        plan = R.braking_speeds(pt["v"], a, params, "iv", params.horizon)
        x = Fraction(0)
        worst = None
        for k, sp_k in enumerate(plan):
            x = R.step_1d(x, sp_k, params.h)
            m = pt["gap"] - x - R.distance(protocol, interp, params, "ds", v=sp_k, a=a)
            if worst is None or m < worst[0]:
                worst = (m, k)
        assert worst is not None
        hyp = pt["gap"] - to_fraction(cond_ii(pt["v"]))
        return R.ReplayResult(worst[0] < 0 and hyp >= 0, worst[0], f"c^l constraint at k={worst[1]}", hyp >= 0)
    parts.append(Part("c^l constraint of MPC (15) under condition (ii)", cl, "all", run))
    return parts


SPECS: dict[str, Spec] = {s.id: s for s in (
    Spec("d0.floor", "for all v, vL in [0, v_max]: D0_s(v, vL, a^i_min) >= d_min - a^i_min h^2/2",
         "remark after eq. (6)", ("d0.sign",), _d0_floor),
    Spec("thm1.braking-feasible",
         "for all v, vL in [0, v_max] and gap >= D0_s(v, vL, a^i_min): the maximal-braking plan "
         "u_k = max(0, v + (k+1) a^i_min h) satisfies all N constraints of MPC (5) with the leader prediction",
         "Theorem 1 and the remark before it (MPC (5))", ("d0.sign", *PREDICTION), _thm1_braking),
    Spec("thm1.invariance",
         "for all v, vL, gap >= D0_s(v, vL, a^i_min), a first move u that is maximal braking or meets MPC (5)'s "
         "k=0 constraint, and every leader speed w in [max(0, vL + a^i_min h), min(v_max, vL + a_max h)]: "
         "gap + (w - u) h >= D0_s(u, w, a^i_min) (the initial condition holds again at t+h)",
         "Theorem 1 (induction step of its omitted proof)", ("d0.sign", *PREDICTION), _thm1_invariance),
    Spec("thm1.recursive-feasibility",
         "if MPC (5) is feasible at t (rule D0_s(., ., a^i_min)), then for every feasible first move u and every "
         "admissible leader speed w it is feasible at t+h",
         "Theorem 1 (MPC (5))", ("d0.sign", *PREDICTION), None, custom=None),
    Spec("thm1.no-collision",
         "under Theorem 1's hypothesis (gap > 0 and gap >= D0_s) and MPC (5) feasible at every step, the gap stays "
         "> 0: invariant gap > 0 under every first move meeting MPC (5)'s k=0 constraint and every admissible leader",
         "Theorem 1", ("d0.sign", *PREDICTION), _gap_invariant("single.iv.follower-iv", "a_i", "positive"),
         assumptions=("mpc5-feasible",)),
    Spec("thm1.min-gap",
         "under Theorem 1's hypothesis and MPC (5) feasible at every step, the gap stays >= d_min (the 'safe' "
         "reading min-gap): the hypothesis implies gap >= d_min, and gap >= d_min is invariant",
         "Theorem 1", ("d0.sign", *PREDICTION), _gap_invariant("single.iv.follower-iv", "a_i", "min-gap"),
         assumptions=("mpc5-feasible",)),
    Spec("thm2.d1-invariance",
         "an IV followed by an HV (rule D1_s, braking a^h_min), leader of any class (braking >= a^i_min): "
         "gap >= D1_s(v, vL) implies gap' >= D1_s(u, w) for maximal braking and for any first move meeting MPC "
         "(5)'s k=0 constraint, and maximal braking satisfies all N constraints",
         "Theorem 2 (ii), eq. (8)", ("d0.sign", *PREDICTION), _thm2_d1_invariance),
    Spec("thm2.d1-invariance-moving",
         "as thm2.d1-invariance with maximal braking, restricted to states where neither vehicle reaches "
         "standstill within the slot (v + a^h_min h >= 0, vL + a^i_min h >= 0)",
         "Theorem 2 (ii), eq. (8)", ("d0.sign",), _thm2_d1_moving),
    Spec("thm2.d1-no-collision",
         "the IV of Theorem 2 (ii) never collides with its leader: invariant gap > 0 under MPC (5) with D1_s",
         "Theorem 2 (ii)", ("d0.sign", *PREDICTION), _gap_invariant("single.iv.follower-hv", "a_i", "positive"),
         assumptions=("mpc5-d1-feasible",)),
    Spec("thm2.d1-min-gap",
         "the IV of Theorem 2 (ii) keeps gap >= d_min: the hypothesis gap >= D1_s implies it and it is invariant",
         "Theorem 2 (ii)", ("d0.sign", *PREDICTION), _gap_invariant("single.iv.follower-hv", "a_i", "min-gap"),
         assumptions=("mpc5-d1-feasible",)),
    Spec("thm2.iv-follower-distance",
         "for all vF, v in [0, v_max]: D0_s(vF, v, a^h_min) >= D0_s(vF, v, a^i_min), i.e. Theorem 2 (i)'s "
         "follower-side condition implies the IV follower's own MPC (5) initial condition",
         "Theorem 2 (i)", ("d0.sign",), _thm2_follower),
    Spec("thm2.iv-follows-hv",
         "an IV (rule D0_s(., ., a^i_min)) following an HV (braking >= a^h_min): the initial condition is "
         "invariant under maximal braking and any first move meeting the k=0 constraint, and maximal braking is "
         "feasible", "Theorem 2, 'lesser acceleration passed on'", ("d0.sign", *PREDICTION), _thm2_iv_follows_hv),
    Spec("hv.rule-no-collision",
         "an HV that keeps gap > D0_s(v, vL, a^h_min) at every step, behind a leader of any class, never "
         "collides: gap > 0 and the rule at t+h imply gap' > 0", "Rule for HVs in single lane traffic",
         ("d0.sign",), _hv_no_collision, assumptions=("hv-rule-kept",)),
    Spec("hv.rule-realisable",
         "an HV with gap >= D0_s(v, vL, a^h_min) that brakes with a^h_min keeps gap' >= D0_s(u, w, a^h_min) "
         "for every admissible speed w of its leader, braking as hard as the model lets the leader of an HV "
         "(model.leader=model: an HV, or an IV followed by an HV, which brakes with a^h_min by Theorem 2 (ii); "
         "model.leader=hardest, outside the paper's model: a^i_min)",
         "Rule for HVs in single lane traffic; Theorem 2", ("d0.sign", "model.leader"), _hv_realisable_in_model),
    Spec("hv.rule-realisable-hv-leader",
         "as hv.rule-realisable, for an HV behind an HV (leader braking >= a^h_min)",
         "Rule for HVs in single lane traffic; 'By Theorem 1, we have safety if HVs follow the designed rule when "
         "their lead vehicle is also an HV'", ("d0.sign",), _hv_realisable_for("a_h")),
    Spec("mpc.prediction-sound",
         "for all vL in [0, v_max]: after k+1 slots the leader position predicted by MPC (5) is at most the "
         "position of a leader braking as hard as any vehicle can (a^i_min), k = 0..N-1",
         "MPC (5) leader prediction", PREDICTION, _prediction_sound),
    Spec("platoon.spacing-floor",
         "for a steady platoon (v = vL in [0, v_max]) the MPC (5) distance D0_s(v, v, a^i_min) is at least the "
         "printed bound a_min h^2/2 + d_min", "Section II.C, after Table I", ("d0.sign",), _platoon_floor),
    Spec("thm3.ds-dominates-d0", "for all v, vL in [0, v_max]: d_s(v, a^h_min) >= D0_s(v, vL, a^h_min)",
         "proof of Theorem 3", ("d0.sign", "ds.dmin"), _thm3_ds),
    Spec("thm3.iv-follows-hv-ds",
         "an IV following an HV (braking >= a^h_min) at d_s(v, a^h_min) (rule multi.iv.leader-hv): the initial "
         "condition is invariant under maximal braking and any first move meeting the k=0 constraint, and "
         "maximal braking is feasible", "Theorem 3; following protocol (i)",
         ("ds.dmin", *PREDICTION), _thm3_follow),
    Spec("lemma2.condition",
         "Lemma 2: for every speed v in [0, v_max] satisfying its condition (d_s > 3 W_l/sqrt 2 and eq. (16)), "
         "the bound v/a_min is a positive time, and eq. (16) is dimensionally consistent",
         "Lemma 2, eq. (16)", ("lemma2.sign", "lemma2.cos", "lane.a", "ds.dmin"), None),
    Spec("lanechange.conditions",
         "conditions (i)-(ii) of the lane change protocol imply a non-empty velocity region of MPC (15): the "
         "maximal-braking plan meets MPC (5)'s constraints w.r.t. c^j and MPC (15)'s constraints w.r.t. c^l "
         "(the angular region, built as in ref. [3], is not decided)",
         "Lane change protocol (i)-(ii); Lemma 1", ("lane.a", "d0.sign", "ds.dmin"), _lanechange),
    Spec("fig4.initial-condition",
         "Section IV, Fig. 4: all vehicles at 5 m/s, 5 m apart, satisfy the initial conditions of Theorem 2 for "
         "every pair of vehicle classes", "Section IV", ("platoon.hv-behind",), None),
    Spec("fig4.platoon-spacing",
         "Section IV, Fig. 4: platoons at 5 m/s with intra-platoon spacing 2.5 m satisfy the distance the rule "
         "table asks of every member (tail followed by an HV: D1_s)", "Section IV", ("platoon.hv-behind",), None),
    Spec("fig5.initial-condition",
         "Section IV, Fig. 5: vehicles at 10 m/s and 17 m apart satisfy the multi-lane following protocol and the "
         "HV rule (the hypotheses of Theorem 4) for every pair of vehicle classes in a lane", "Section IV",
         ("multi.hv-distance", "ds.dmin"), None),
)}

# -- lane changes: Lemma 1 and Theorem 4 (provesafe/prove/lanechange.py, claims.lane_pairs) ------------------
LANE_DEFAULTS = "the leader prediction of MPC (5) at its default readings (thm1.* decide the others)"
SPECS.update({s.id: s for s in (
    Spec("lanechange.cj",
         "a lane-changing IV and its c^j (the vehicle of C+_I1 MPC (15) follows): condition (i) implies that maximal "
         "braking (lane-change a_min) meets all N rows of MPC (15) to c^j (D0_s with the lane-change a_min), and the "
         "row is kept one slot by maximal braking and by any first move meeting its k=0 constraint, c^j braking with "
         f"at least a^i_min, c^i moving along the lane with at most its speed (u cos theta <= u); {LANE_DEFAULTS}",
         "Lane change protocol (i); MPC (15); Lemma 1", ("lane.a", "d0.sign"), LCH.cj_parts),
    Spec("lanechange.cl",
         "a lane-changing IV and its c^l (x_t(c^l) held fixed, as printed): condition (ii) implies that maximal "
         "braking meets all N rows of MPC (15) to c^l; a first move feasible for them leaves maximal braking "
         "feasible a slot later whatever c^l does along the lane (w >= 0); and condition (iii) of a vehicle that "
         "starts its lane change ahead of an IV in processing implies that IV's maximal braking meets its rows to "
         "it as a new c^l (the paper's argument for C*_I2; under cstar=literal the newcomer is no c^l at all)",
         "Lane change protocol (ii)-(iii); MPC (15); Lemma 1", ("lane.a", "ds.dmin"), LCH.cl_parts),
    Spec("lanechange.yield",
         "an IV yielding to a vehicle in processing (following protocol (ii), row multi.iv.yield) keeps its row one "
         "slot: by maximal braking whatever that vehicle does along the lane, and by any first move meeting the "
         "row's k=0 constraint when it brakes straight with at most its class's a_min (a^i_min for an IV under "
         "MPC (15) with lane.a=iv, a^h_min for an HV); a turning vehicle is covered for maximal braking only; "
         f"{LANE_DEFAULTS}",
         "Following protocol (ii); C^Yield (14); Theorem 4", ("lane.a", "ds.dmin", "lead.accel"), LCH.yield_parts),
    Spec("lanechange.yield-entry",
         "a vehicle entering an IV's C^Yield leaves the IV's yield row satisfiable (maximal braking meets its N "
         "constraints): an HV that switches its light on (free -> wait, no condition in the paper) beside or ahead "
         "of the IV in the lane it wants, and an IV that starts its lane change ahead of it (condition (iii) at t, "
         f"in C^Yield at t+h after one slot of both moving as they may); {LANE_DEFAULTS}",
         "Section III (C^Yield, turn lights); lane change protocol (iii); following protocol (ii); Fig. 3",
         ("lane.a", "ds.dmin"), LCH.yield_entry_parts),
    Spec("lanechange.hv-change",
         "an HV changing lanes (state processing, row multi.hv.processing to c^j1 and c^j2): the HV rule's (i) lets "
         "maximal braking (a^h_min) keep the row to c^j1 over the first slot, the row is kept slot by slot, the "
         "free/wait row to c^j2 at the transition lets braking keep the processing row to it (leaders: any "
         "along-lane motion to prove, straight braking with a^i_min to refute), and the HV rule's (ii) leaves an IV "
         f"behind it in the target lane a satisfiable yield row; {LANE_DEFAULTS}",
         "Rule for HVs in multi-lane traffic (i)-(ii); following protocol (ii); Theorems 3-4",
         ("ds.dmin", "multi.hv-distance", "d0.sign"), LCH.hv_change_parts),
    Spec("lanechange.hv-behind",
         "an HV behind a lane-changing IV in its target lane (condition (iv), c^k in C-_H): condition (iv) read "
         "with the time T left holds again a slot later (T - h), the HV moving as its class allows and the IV "
         "along the lane (any motion to prove, straight to refute); and if the lane change lasts at most T, the HV "
         "is at its multi.hv row to the IV when the IV enters its lane (the IV's along-lane travel taken as 0: "
         "proves only)",
         "Lane change protocol (iv); Theorem 4", ("lane.a", "ds.dmin", "multi.hv-distance", "d0.sign"),
         LCH.hv_behind_parts),
    Spec("lanechange.hv-follows-iv",
         "an HV keeping its multi-lane row (multi.hv) behind an IV that brakes straight as its multi-lane row allows "
         "(multi.iv-hv-behind=literal: the row follows the leader only, so a^i_min; d1: Theorem 2 (ii), a^h_min): "
         "maximal braking with a^h_min keeps the HV's row one slot, and from the row both braking to rest never "
         "collide (gap > 0, safe=positive-gap; refutes only: an exact multi-slot replay)",
         "Theorem 4; rule for HVs in multi-lane traffic; following protocol (i)",
         ("multi.iv-hv-behind", "multi.hv-distance", "d0.sign", "ds.dmin"), LCH.hv_follows_iv_parts),
    Spec("lanechange.completion",
         "when the FSM moves a vehicle out of processing (Fig. 3), every pair whose row switches meets the new row: "
         "for all speeds in [0, v_max], the distance the pair kept (MPC (15)'s rows, the yield row, the HV's "
         "processing row, the range d_s(v, a_min) the paper promises an HV behind a lane-changing IV) is at least "
         "the following row it keeps from then on",
         "Fig. 3; following protocol (i)-(ii); MPC (15); lane change protocol (iv); Theorem 4",
         ("lane.a", "ds.dmin", "d0.sign", "multi.hv-distance", "multi.iv-hv-behind"), LCH.completion_parts),
)})



# The statements of the paper that the obligations above do not cover (provesafe/prove/statements.py), appended.
from .statements import STATEMENT_SPECS  # noqa: E402  (statements builds on the helpers above)

SPECS.update({s.id: s for s in STATEMENT_SPECS})


# -- issue #13: safety with the `infeasible` fallback, lanes of any length, the minimal repair's reading --------
# (decided by prove/fallback.py, prove/lane.py; the claims in claims.fallback, claims.lane)
ASSUMPTIONS["front-brakes-per-row"] = Assumption(
    "front-brakes-per-row", "the front vehicle of a lane brakes at most as its rule-table row allows (a^h_min when "
    "it is an IV followed by an HV: 'it can only brake with a^h_min', Section II), like every other vehicle",
    ("lane.safety",))

_FALLBACK_DEPS = ("d0.sign", "d0.initial", *PREDICTION, "infeasible")
_FALLBACK_HOW = ("applying any first move meeting MPC (5)'s constraints when MPC (5) is feasible and the "
                 "`infeasible` reading's move (brake with a^i_min, brake with the rule's a, hold the speed) when it is "
                 "not (no assumption that MPC (5) stays feasible)")
SPECS.update({s.id: s for s in (
    Spec("thm1.fallback-no-collision",
         "Theorem 1's IV (rule single.iv.follower-iv) behind a leader braking at most with a^i_min, from the "
         f"hypothesis gap > 0, gap >= D0_s(v, vL, a^i_min), {_FALLBACK_HOW}: the gap stays > 0 at every step",
         "Theorem 1; MPC (5); the `infeasible` reading", _FALLBACK_DEPS, None),
    Spec("thm1.fallback-min-gap",
         "as thm1.fallback-no-collision, with the 'safe' reading min-gap: the gap stays >= d_min at every step",
         "Theorem 1; MPC (5); the `infeasible` reading", _FALLBACK_DEPS, None),
    Spec("thm2.fallback-no-collision",
         "Theorem 2 (ii)'s IV (followed by an HV: rule single.iv.follower-hv, D1_s, braking a^h_min in MPC (5)) "
         f"behind a leader of any class (braking at most with a^i_min), from gap > 0, gap >= D1_s(v, vL), "
         f"{_FALLBACK_HOW}: the gap stays > 0 at every step", "Theorem 2 (ii); the `infeasible` reading",
         _FALLBACK_DEPS, None),
    Spec("thm2.fallback-min-gap",
         "as thm2.fallback-no-collision, with the 'safe' reading min-gap: the gap stays >= d_min at every step",
         "Theorem 2 (ii); the `infeasible` reading", _FALLBACK_DEPS, None),
    Spec("lane.safety",
         "for every N >= 2 and every sequence of classes (IVs and HVs, platoons of consecutive IVs, an HV behind a "
         "platoon), from a state where every follower satisfies the initial condition of its row of the rule table "
         "(Protocol.rule_key) with gap > 0: at every step every IV's MPC (5) is feasible, every HV can keep its rule, "
         "every follower keeps its initial condition and every gap stays > 0 (induction over adjacent pairs: each "
         "pair type's one-slot premises, the leader braking at most with its own row's a)",
         "Theorems 1-2; Section II (platoons, 'an IV followed by an HV can only brake with a^h_min')",
         ("d0.sign", "d0.initial", *PREDICTION, "platoon.hv-behind"), None, assumptions=("front-brakes-per-row",)),
)})

# The minimal repair of Theorem 1 (reading d0.initial=floored: MPC (5) as printed, the initial condition
# gap >= max(D0_s, d_min - a h^2/2)) is decided for every Theorem 1 / 2 obligation whose claims it changes.
for _oid in ("thm1.braking-feasible", "thm1.invariance", "thm1.recursive-feasibility", "thm1.no-collision",
             "thm1.min-gap", "thm2.d1-invariance", "thm2.d1-invariance-moving", "thm2.d1-no-collision",
             "thm2.d1-min-gap", "thm2.iv-follows-hv"):
    if "d0.initial" not in SPECS[_oid].deps:
        SPECS[_oid].deps = (*SPECS[_oid].deps, "d0.initial")

