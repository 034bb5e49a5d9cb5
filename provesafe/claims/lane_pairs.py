"""Lemma 1 and Theorem 4 as claims: every pair a lane change affects, during and after it (Section III).

Each function builds one ``Claim`` from the protocol's data -- its conditions (``lane_change.condition_margin``),
its rule rows (``Protocol.rule_distance``), MPC (15)'s rows (``lane_change.cj_protocol``, ``cl_margins``) and the
model's braking bounds (``model``) -- and composes it with the kinematics; nothing here re-types a distance.
Parameters stay symbolic. The pairs, for an IV c^i changing from lane beta to alpha and an HV c^h doing so:

* c^i and c^j (C+_I1, MPC (15)'s row to c^j): ``cj_start`` (condition (i) makes the row satisfiable) and, per
  slot, ``single_lane.step_invariance`` of the row ``lane.cj``;
* c^i and c^l (C*_I2 u C+_H, x_t(c^l) held fixed): ``cl_start`` (condition (ii), or (iii) for the vehicle behind
  a newcomer of C*_I2), ``cl_step`` (the c^l rows stay satisfiable);
* an IV yielding to a vehicle in processing (following protocol (ii), row ``multi.iv.yield``): ``braking_step``
  / ``step_invariance`` (the row is kept), ``yield_entry_light`` and ``yield_entry_start`` (the row when the
  vehicle enters C^Yield: an HV switching its light on, an IV starting its lane change), ``yield_entry_hv_start``
  (the HV rule's (ii) when an HV starts its lane change); under the gate ``Protocol.yield_gap`` (an IV yields only
  at gap >= its yield row) ``yielded_to_start`` / ``yielded_to_hv_start`` (a vehicle starting its lane change in
  front of an IV is yielded to);
* an HV in processing (row ``multi.hv.processing`` to c^j1 and c^j2): ``braking_step`` with the HV rule's (i)
  or its free/wait row as hypothesis;
* an HV behind c^i in the target lane: ``hv_behind_invariant`` (condition (iv) with the time left) and
  ``hv_behind_completion`` (the HV's row when c^i enters its lane);
* an HV following an IV (row ``multi.hv``): ``braking_step`` and ``collision_chain`` (both brake to rest);
* every row switched when the FSM moves (wait -> processing, processing -> free): ``row_switch``.

Lateral motion is bounded soundly: a vehicle in processing moves along the lane with u cos(theta) <= u (eq. (1)),
so where it *follows* the claims take its along-lane speed as u (the worst case), and where it is *followed*
(it may also slow down along the lane by turning) the claims of role ``prove`` let it move with any along-lane
speed in [0, v_max], while those of role ``refute`` keep it on a straight slot (theta = omega = 0), braking at
most with its class's a_min: a violation there is a trajectory the protocol allows.
"""

from __future__ import annotations

from collections.abc import Sequence

import sympy as sp

from ..interpretations import Interpretation
from ..protocol import Protocol
from ..vocabulary import SYM
from . import lane_change as LC
from .kinematic import braking_speeds
from .model import hv_leader_brake
from .rules import rule_braking
from .single_lane import Bound, Claim, horizon_margins, initial_distance, speed_box, u, w

v, vL, vF, gap, h, a_max, v_max, T = (SYM[n] for n in ("v", "vL", "vF", "gap", "h", "a_max", "v_max", "T"))
a_i, a_h = SYM["a_i"], SYM["a_h"]
YIELD_ROW = "multi.iv.yield"
HV_ROW = "multi.hv"
HV_PROCESSING_ROW = "multi.hv.processing"
T_CAP = 3600
"""The largest lane-change time budget T [s] the claims quantify over (the region must be bounded)."""


def stopping_travel_bounds(speed: sp.Expr, a: sp.Expr) -> tuple[sp.Expr, sp.Expr]:
    """Bounds of the distance travelled braking maximally from *speed* to rest, h sum_{k>=1} max(0, speed + k a h)
    [m]: with speed / (-a h) = K + f (K whole, 0 <= f < 1) the sum is speed^2/(-2a) - speed h/2 + (-a h^2/2)(f - f^2),
    and 0 <= f - f^2 <= 1/4, so it lies in [speed^2/(-2a) - speed h/2, speed^2/(-2a) - speed h/2 - a h^2/8]."""
    low = speed ** 2 / (-2 * a) - speed * h / 2
    return low, low - a * h ** 2 / 8


def _range(sym: sp.Symbol, prev: sp.Expr, a: sp.Expr, label: str) -> list[Bound]:
    """Eqs. (3)-(4) for a speed *sym* over the slot after speed *prev*, braking at most with *a* (linear bounds)."""
    return [Bound(sym, f"{label} >= 0"), Bound(sym - (prev + a * h), f"{label} >= {prev} + a h"),
            Bound(v_max - sym, f"{label} <= v_max"), Bound(prev + a_max * h - sym, f"{label} <= {prev} + a_max h")]


def _box(*syms: sp.Symbol) -> list[Bound]:
    """0 <= s <= v_max for each speed symbol."""
    return [b for s in syms for b in (Bound(s, f"{s} >= 0"), Bound(v_max - s, f"{s} <= v_max"))]


def _any_along_lane(sym: sp.Symbol, label: str) -> list[Bound]:
    """Any along-lane speed [0, v_max] (a turning vehicle may slow down along the lane faster than a_min)."""
    return [Bound(sym, f"{label} >= 0 (any along-lane motion)"), Bound(v_max - sym, f"{label} <= v_max")]


def _condition(protocol: Protocol, cid: str, interp: Interpretation, *, planner_behind: bool = False) -> Bound:
    """Condition *cid* as a constraint; *planner_behind*: the claim is about the vehicle behind (its speed, the
    condition's ``vF``, becomes the claim's own speed ``v``)."""
    check = LC.condition_check(protocol, cid, interp)
    m = check.margin.xreplace({vF: v}) if planner_behind else check.margin
    return Bound(m, f"condition {cid}", check.strict)


# -- c^j: MPC (15)'s row to the vehicle of C+_I1 ---------------------------------------------------------------

def cj_start(protocol: Protocol, interp: Interpretation, horizon: int) -> Claim:
    """Condition (i) at the start of a lane change makes MPC (15)'s c^j rows satisfiable: the maximal-braking plan
    (lane-change a_min) meets all N constraints of MPC (5) with condition (i)'s distance (row ``lane.cj``)."""
    lproto, rk = LC.cj_protocol(protocol, interp)
    cond = _condition(protocol, "iv.i", interp)
    return Claim("cj-start", f"condition (i) implies maximal braking meets MPC (15)'s {horizon} rows to c^j",
                 (v, vL, gap), (*speed_box(), cond), horizon_margins(lproto, rk, interp, horizon),
                 gap_hypothesis=gap - cond.expr, source="Lane change protocol (i); MPC (15); Lemma 1",
                 depends_on=("lane.a", "d0.sign"))


# -- c^l: MPC (15)'s rows to x_t(c^l), held fixed ----------------------------------------------------------------

def cl_start(protocol: Protocol, interp: Interpretation, horizon: int, cid: str = "iv.ii") -> Claim:
    """Condition *cid* ((ii) for c^i's own c^l; (iii) for the IV behind a vehicle that joins its C*_I2 by starting
    its own lane change, whose speed is the condition's vF) makes MPC (15)'s c^l rows satisfiable: the
    maximal-braking plan meets all N of them (``lane_change.cl_margins``)."""
    a = LC.lane_a(interp)
    cond = _condition(protocol, cid, interp, planner_behind=(cid == "iv.iii"))
    margins = LC.cl_margins(protocol, interp, horizon, braking_speeds(v, a, horizon))
    who = "the IV behind (its own speed v)" if cid == "iv.iii" else "the lane-changing IV"
    return Claim("cl-start", f"condition {cid} implies maximal braking of {who} meets MPC (15)'s {horizon} rows to c^l",
                 (v, gap), (Bound(v, "v >= 0"), Bound(v_max - v, "v <= v_max"), cond), margins,
                 gap_hypothesis=gap - cond.expr, source=f"Lane change protocol {cid}; MPC (15); Lemma 1",
                 depends_on=("lane.a", "ds.dmin"))


def cl_step(protocol: Protocol, interp: Interpretation, horizon: int) -> Claim:
    """MPC (15)'s c^l rows stay satisfiable: a first move u for which "u, then maximal braking" meets all N c^l rows
    at t (so u is feasible for them), after which c^l moves on with any along-lane speed w >= 0 and c^i with at most
    u along the lane, leaves maximal braking from u feasible for all N rows at t+h (gap' = gap + (w - u) h)."""
    a = LC.lane_a(interp)
    cons = [Bound(v, "v >= 0"), Bound(v_max - v, "v <= v_max"), *_range(u, v, a, "u"), *_any_along_lane(w, "w")]
    cons += [Bound(m, f"first move feasible for c^l, {k}") for k, m in
             LC.cl_first_move_margins(protocol, interp, horizon).items()]
    after = LC.cl_margins(protocol, interp, horizon, braking_speeds(u, a, horizon))
    margins = {f"t+h {k}": m.xreplace({gap: gap + (w - u) * h}) for k, m in after.items()}
    return Claim("cl-step", "the c^l rows of MPC (15) stay satisfiable from slot to slot", (v, gap, u, w),
                 tuple(cons), margins, source="MPC (15); Lemma 1", depends_on=("lane.a", "ds.dmin"))


# -- one slot of a row, the follower braking maximally ---------------------------------------------------------

def braking_step(protocol: Protocol, rule_key: str, interp: Interpretation, *, hypothesis: Bound,
                 leader: str | None, own_brake: sp.Expr | None = None) -> Claim:
    """A vehicle keeping row *rule_key* that brakes maximally (with *own_brake*, default the row's a) over one slot
    keeps the row at t+h: gap + (w - u) h >= D(u, w), u = max(0, v + a h), from the state *hypothesis* allows.
    leader: the leader's braking on a straight slot (``a_i`` / ``a_h``), or None: any along-lane speed w in
    [0, v_max] (a leader that turns, or stops)."""
    a = own_brake if own_brake is not None else rule_braking(protocol, rule_key)
    first = braking_speeds(v, a, 1)[0]
    lead = _any_along_lane(w, "w") if leader is None else _range(w, vL, SYM[leader], "w")
    margin = gap + (w - first) * h - initial_distance(protocol, rule_key, interp, speed=first, lead_speed=w)
    return Claim("braking-step", f"maximal braking keeps {rule_key} one slot "
                 f"({'any along-lane leader motion' if leader is None else f'leader braking >= {leader}'})",
                 (v, vL, gap, w), (*speed_box(), *lead, hypothesis), {"t+h": margin},
                 gap_hypothesis=gap - hypothesis.expr, source="Theorems 3-4 (induction step)")


def row_hypothesis(protocol: Protocol, rule_key: str, interp: Interpretation, label: str = "row kept at t") -> Bound:
    """gap >= D(v, vL) of row *rule_key* as a constraint."""
    return Bound(gap - initial_distance(protocol, rule_key, interp), label)


def yield_leader_brake(interp: Interpretation) -> str:
    """The hardest straight braking of a vehicle an IV yields to: an IV in processing (MPC (15), the lane-change
    a_min) or an HV with its light on (a^h_min)."""
    return "a_i" if LC.lane_a_name(interp) == "a_i" else "a_h"


# -- entering C^Yield ------------------------------------------------------------------------------------------

def yield_gap_gate(protocol: Protocol, interp: Interpretation, *, speed: sp.Expr = v, lead_speed: sp.Expr = vL,
                   gap0: sp.Expr = gap) -> tuple[Bound, ...]:
    """The gate ``Protocol.yield_gap`` (``lane_change.yield_gap_gated``) as constraints: an IV yields to a vehicle
    of C^Yield only at gap0 >= its yield row D(speed, lead_speed); none in the paper (it yields at any gap)."""
    if not LC.yield_gap_gated(protocol):
        return ()
    return (Bound(gap0 - initial_distance(protocol, YIELD_ROW, interp, speed=speed, lead_speed=lead_speed),
                  "the IV yields only at gap >= its yield row (Protocol.yield_gap)"),)


def yield_entry_light(protocol: Protocol, interp: Interpretation, horizon: int,
                      gate: Sequence[Bound] = ()) -> Claim:
    """An HV that switches its light on (free -> wait) beside or ahead of an IV in the lane it wants (x_h >= x_i)
    enters that IV's C^Yield (IVs read an on light as processing): the IV's yield row must then be satisfiable --
    maximal braking meets its N constraints of MPC (5). The paper gates free -> wait by nothing; *gate* are the
    constraints a caller adds; the protocol's own gate (``Protocol.light_gate``: HV conditions that must hold before
    the light may go on, read with the IV as the vehicle behind in the target lane) is always added. v: the IV's
    speed, vL: the HV's, gap = x_h - x_i."""
    own_gate = tuple(_condition(protocol, cid, interp, planner_behind=True) for cid in LC.light_gate(protocol))
    cons = (*speed_box(), Bound(gap, "gap >= 0 (the HV beside or ahead of the IV)"), *own_gate,
            *yield_gap_gate(protocol, interp), *gate)
    return Claim("yield-entry-light", f"an HV's light going on leaves the IV's yield row satisfiable ({horizon} rows)",
                 (v, vL, gap), cons, horizon_margins(protocol, YIELD_ROW, interp, horizon),
                 source="Section III (C^Yield, turn lights); following protocol (ii); Fig. 3 free -> wait")


def yield_entry_start(protocol: Protocol, interp: Interpretation, horizon: int) -> Claim:
    """An IV c^i that starts its lane change at t (condition (iii) holds for the IV c^k behind it in the target
    lane) enters c^k's C^Yield at t+h (s(t-h) = processing): c^k's yield row must then be satisfiable. Over [t, t+h)
    c^k moves with any speed u its class allows (c^i is not its leader yet) and c^i with w on a straight first slot
    (lane-change a_min); v, vL: c^k's and c^i's speeds, gap = x(c^i) - x(c^k) at t."""
    cons = (*speed_box(), _condition(protocol, "iv.iii", interp, planner_behind=True),
            *_range(u, v, a_i, "u"), *_range(w, vL, LC.lane_a(interp), "w"),
            *yield_gap_gate(protocol, interp, speed=u, lead_speed=w, gap0=gap + (w - u) * h))
    margins = horizon_margins(protocol, YIELD_ROW, interp, horizon, start=u, lead_speed=w, gap0=gap + (w - u) * h)
    return Claim("yield-entry-start", "condition (iii) leaves the follower's yield row satisfiable when the lane "
                 "change starts", (v, vL, gap, u, w), cons, margins,
                 source="Lane change protocol (iii); C^Yield (14); following protocol (ii)")


def yield_entry_hv_start(protocol: Protocol, interp: Interpretation, horizon: int) -> Claim:
    """An HV that starts its lane change (wait -> processing) when the HV rule's (ii) holds for the vehicle c^i
    behind it in its target lane: if c^i is an IV it yields to the HV, and its yield row must be satisfiable then.
    v: c^i's speed (the condition's vF), vL: the HV's, gap = x_h - x(c^i)."""
    cond = _condition(protocol, "hv.ii", interp, planner_behind=True)
    return Claim("yield-entry-hv", "the HV rule's (ii) leaves the yielding IV's row satisfiable",
                 (v, vL, gap), (*speed_box(), cond), horizon_margins(protocol, YIELD_ROW, interp, horizon),
                 gap_hypothesis=gap - cond.expr, source="Rule for HVs in multi-lane traffic (ii); following "
                 "protocol (ii)")


def yielded_to_start(protocol: Protocol, interp: Interpretation) -> Claim:
    """Under the gate ``Protocol.yield_gap``: an IV c^i that starts its lane change at t (condition (iii) for the IV
    c^k behind it in the target lane) is yielded to at t+h, when it enters c^k's C^Yield: the gap then is at least
    c^k's yield row, else c^k keeps following its own leader while c^i merges in front of it. The slot [t, t+h)
    as in ``yield_entry_start`` (v, vL: c^k's and c^i's speeds at t, u, w: at t+h, gap = x(c^i) - x(c^k) at t)."""
    cons = (*speed_box(), _condition(protocol, "iv.iii", interp, planner_behind=True),
            *_range(u, v, a_i, "u"), *_range(w, vL, LC.lane_a(interp), "w"))
    g1 = gap + (w - u) * h
    return Claim("yielded-to-start", "condition (iii) puts the lane-changing IV at the follower's yield row when it "
                 "enters C^Yield", (v, vL, gap, u, w), cons,
                 {"t+h": g1 - initial_distance(protocol, YIELD_ROW, interp, speed=u, lead_speed=w)},
                 source="Lane change protocol (iii); C^Yield (14); following protocol (ii)")


def yielded_to_hv_start(protocol: Protocol, interp: Interpretation) -> Claim:
    """Under the gate ``Protocol.yield_gap``: an HV that starts its lane change (the HV rule's (ii) for the vehicle
    c^i behind it in the target lane) is yielded to by c^i if c^i is an IV: the gap is at least c^i's yield row
    (with its light on the HV is in C^Yield already; v: c^i's speed, vL: the HV's, gap = x_h - x(c^i))."""
    cond = _condition(protocol, "hv.ii", interp, planner_behind=True)
    return Claim("yielded-to-hv", "the HV rule's (ii) puts the HV at the IV's yield row when it starts",
                 (v, vL, gap), (*speed_box(), cond), {"t": gap - initial_distance(protocol, YIELD_ROW, interp)},
                 gap_hypothesis=gap - cond.expr, source="Rule for HVs in multi-lane traffic (ii); following "
                 "protocol (ii)")


def yield_beyond_leader(protocol: Protocol, interp: Interpretation, leader: str) -> Claim:
    """A vehicle enters an IV's C^Yield beyond the IV's own leader (of class *leader*) in its lane (an HV switching
    its light on, an IV starting its lane change, ahead of that leader): the row the IV keeps to its leader becomes
    the one ``lane_change.yielding`` then gives (the paper: the yield row d_s, whichever vehicle is nearest), and the
    distance it kept must be at least that row (``row_switch``; v: the IV's speed, vL: its leader's)."""
    kept = protocol.rule_distance(protocol.rule_key("multi", "iv", leader, None, interp), interp)
    key = protocol.rule_key("multi", "iv", leader, None, interp,
                            yielding=LC.yielding(protocol, any_yield=True, nearest_in_yield=False))
    return row_switch(kept, protocol.rule_distance(key, interp),
                      f"C^Yield non-empty beyond the IV's {leader} leader -> {key}")


# -- an HV behind the lane-changing IV: condition (iv) -----------------------------------------------------------

def hv_behind_invariant(protocol: Protocol, interp: Interpretation, *, straight: bool) -> Claim:
    """Condition (iv) read with the time T left in the lane change: x(c^i) - x(c^k) >= rhs(iv)(T) stays true one
    slot later with T - h, for T >= h, the HV c^k moving with any speed u its class allows (it does not follow
    c^i yet) and c^i moving along the lane with w (``straight``: braking at most with the lane-change a_min;
    otherwise any w in [0, v_max]). v, vF: c^i's and c^k's speeds."""
    rhs = protocol.condition_rhs("iv.iv", interp)
    own = _range(w, v, LC.lane_a(interp), "w") if straight else _any_along_lane(w, "w")
    cons = (*_box(v, vF), Bound(T - h, "T >= h (time left in the lane change)"), Bound(T_CAP - T, f"T <= {T_CAP} s"),
            *_range(u, vF, a_h, "u"), *own, _condition(protocol, "iv.iv", interp))
    after = rhs.xreplace({T: T - h, v: w, vF: u})
    return Claim("hv-behind-invariant", "condition (iv) with the time left holds again after a slot",
                 (v, vF, gap, T, u, w), cons, {"t+h": gap + (w - u) * h - after},
                 source="Lane change protocol (iv)")


def hv_behind_completion(protocol: Protocol, interp: Interpretation) -> Claim:
    """When c^i completes its lane change with time T >= 0 left, condition (iv) (``hv_behind_invariant``) leaves the
    HV c^k behind it in the new lane at its multi-lane row to c^i: gap >= D(vF, v) of row ``multi.hv`` (the HV
    follows c^i from then on). v: c^i's along-lane speed, vF: the HV's."""
    cons = (*_box(v, vF), Bound(T, "T >= 0 (time left)"),
            Bound(T_CAP - T, f"T <= {T_CAP} s"), _condition(protocol, "iv.iv", interp))
    margin = gap - initial_distance(protocol, HV_ROW, interp, speed=vF, lead_speed=v)
    return Claim("hv-behind-completion", "condition (iv) leaves the HV behind at its row when the lane change "
                 "completes", (v, vF, gap, T), cons, {"at completion": margin},
                 source="Lane change protocol (iv); Theorem 4; Rule for HVs in multi-lane traffic")


# -- an HV following an IV: the leader's braking in the model ------------------------------------------------

def hv_follows_iv_step(protocol: Protocol, interp: Interpretation) -> Claim:
    """An HV keeping ``multi.hv`` behind an IV that brakes (straight) as its multi-lane row lets it
    (``model.hv_leader_brake``): maximal braking with a^h_min keeps the row one slot."""
    return braking_step(protocol, HV_ROW, interp, hypothesis=row_hypothesis(protocol, HV_ROW, interp),
                        leader=hv_leader_brake(protocol, HV_ROW, interp), own_brake=a_h)


def collision_chain(protocol: Protocol, interp: Interpretation, threshold: sp.Expr) -> Claim:
    """An HV keeping ``multi.hv`` behind an IV; the IV brakes to rest with its row's hardest braking a_L
    (``model.hv_leader_brake``), the HV with a^h_min (the most it can do): the final gap gap + S_L(vL) - S_h(v) is
    at most gap + upper(S_L) - lower(S_h) (``stopping_travel_bounds``), so a point where that margin is below the
    collision *threshold* is a collision no behaviour of the HV avoids. Refutes only (a lower final gap bound is not
    a proof: the gap may dip before the end)."""
    aL = SYM[hv_leader_brake(protocol, HV_ROW, interp)]
    lead_hi = stopping_travel_bounds(vL, aL)[1]
    own_lo = stopping_travel_bounds(v, a_h)[0]
    cons = (*speed_box(), row_hypothesis(protocol, HV_ROW, interp))
    return Claim("collision-chain", "both brake to rest from the HV's row: the final gap stays above the collision "
                 "threshold", (v, vL, gap), cons, {"final gap bound": gap + lead_hi - own_lo - threshold},
                 source="Theorem 4; Rule for HVs in multi-lane traffic; following protocol (i)")


# -- rows switched by the FSM ------------------------------------------------------------------------------------

def row_switch(kept: sp.Expr, target: sp.Expr, what: str) -> Claim:
    """The distance a pair kept up to a transition, *kept*, is at least the row it must keep from then on,
    *target* (both in v, the follower's speed, and vL, the leader's): kept - target >= 0 on [0, v_max]^2."""
    return Claim("row-switch", what, (v, vL), tuple(speed_box()), {"kept - new row": kept - target},
                 source="Fig. 3 (FSM transitions); following protocol; MPC (15)")


def switch_targets(protocol: Protocol, interp: Interpretation, leader: str) -> list[str]:
    """The following rows an IV may switch to behind a leader of class *leader* (any follower), in order."""
    out: list[str] = []
    for follower in (None, "iv", "hv"):
        k = protocol.rule_key("multi", "iv", leader, follower, interp)
        if k not in out:
            out.append(k)
    return out
