"""``lane.safety``: Theorems 1-2 for a lane of any length, the pairwise claims composed by induction over pairs.

For every N >= 2 and every sequence of classes (IVs and HVs, platoons of consecutive IVs, an HV behind a platoon),
from a state where every follower satisfies the initial condition of its row of the rule table with gap > 0, at
every later step every IV's MPC (5) is feasible, every HV can keep its rule, every follower still satisfies its
initial condition and every gap is > 0.

The argument (``claims.lane``: the rows and the pair types). A follower keeping row r behind a leader keeping row
r' sees a leader braking at most with a(r') (the front vehicle: the assumption ``front-brakes-per-row``). If every
pair type's premises hold --

* IV (row r): the initial condition keeps MPC (5) feasible (maximal braking meets all N constraints,
  ``thm1.braking-feasible``'s claim for row r), it holds again after maximal braking and after any first move
  meeting MPC (5)'s k = 0 constraint, the leader braking at most with a(r') (``thm1.invariance``'s step), and
  gap > 0 is kept (``thm1.no-collision``'s step);
* HV: braking with a^h_min keeps the rule after any leader speed with braking >= a(r') (``hv.rule-realisable``'s
  claim), and keeping it keeps gap > 0 (``hv.rule-no-collision``'s step)

-- then, by induction over the slots (and within a slot from the front backwards: each vehicle's move depends
only on its own leader), the lane invariant holds at every step, for any N: MPC (5) is never infeasible, so the
``infeasible`` fallback never applies.

A refuted premise is a one-slot counterexample (a state satisfying the pair's initial condition, admissible moves
of both, replayed exactly by ``prove.replay``); its pair type occurs with the leader at the front of the lane kept
for it, whose front vehicle may make exactly the leader's move (it brakes at most with a(r')), so the lane breaks
its invariant there: ``refuted``, with the lane in the counterexample. Premises not decided: ``unknown``.
"""

from __future__ import annotations

from typing import Any

from ..claims import lane as CL
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..verdict import Verdict
from . import obligations as O
from .parts import decide_part, dims_ok


def deps(protocol: Protocol) -> tuple[str, ...]:
    return ("d0.sign", "d0.initial", *protocol.prediction_dependencies(), "platoon.hv-behind")


def premises(protocol: Protocol, params: Params, interp: Interpretation, pt: CL.PairType) -> list[O.Part]:
    """The one-slot premises of pair type *pt* (claims of the pairwise obligations, for its rows and leader)."""
    lead_a = CL.leader_brake(protocol, pt)
    if pt.rule in ("single.hv",):
        parts = O._hv_realisable_for(lead_a)(protocol, params, interp)
        parts += [p for p in O._hv_no_collision(protocol, params, interp) if p.role == "prove"]
        return parts
    parts = [O._braking_part(protocol, params, interp, pt.rule)]
    parts += O._step_parts(protocol, params, interp, pt.rule, lead_a, moves=("brake", "any"))
    parts += [p for p in O._gap_invariant(pt.rule, lead_a, "positive")(protocol, params, interp) if p.role == "prove"]
    return parts


def _lane_text(lane: CL.Lane) -> list[str]:
    return [f"{c}{'' if p is None else f' (platoon {p})'}" for c, p in lane]


def run(protocol: Protocol, params: Params, interp: Interpretation) -> tuple[Any, ...]:
    """(verdict, reason, evidence, counterexample, dims_ok) of ``lane.safety`` under *interp*."""
    types = CL.pair_types(protocol, interp)
    evidence: dict[str, Any] = {"lanes_enumerated": f"every lane of 2..{CL.MAX_LANE} vehicles, every platoon "
                                                    "structure (claims.lane)", "pair_types": []}
    claims = []
    failing: list[tuple[CL.PairType, dict[str, Any]]] = []
    open_: list[tuple[CL.PairType, dict[str, Any]]] = []
    for pt, lane in sorted(types.items(), key=lambda kv: (kv[0].rule, kv[0].leader_rule)):
        recs = [decide_part(p, params) for p in premises(protocol, params, interp, pt)]
        claims += [r["claim"] for r in recs]
        evidence["pair_types"].append({
            "follower_rule": pt.rule, "leader_rule": pt.leader_rule,
            "leader_brakes_at_most": CL.leader_brake(protocol, pt), "example_lane_front_first": _lane_text(lane),
            "premises": [{"part": r["part"], "status": r["status"], "reason": r["reason"]} for r in recs]})
        for r in recs:
            if r["status"] == "refuted":
                failing.append((pt, r))
            elif r["status"] != "proved":
                open_.append((pt, r))
    ok, _ = dims_ok(claims)
    if not failing and not open_:
        return (Verdict.PROVED, f"all {len(types)} pair types of lanes of any length (rows from the rule table, "
                "Protocol.rule_key) satisfy their premises: by induction over the slots and over the pairs from the "
                "front, every follower keeps its initial condition, MPC (5) stays feasible and every gap stays > 0",
                evidence, None, ok)
    if failing:
        pt, rec = failing[0]
        lane = types[pt]
        cx = {**rec["counterexample"], "lane_front_first": _lane_text(lane),
              "rule_keys_front_first": CL.rule_keys(protocol, interp, lane),
              "pair": {"follower": 1, "leader": 0, "follower_rule": pt.rule, "leader_rule": pt.leader_rule},
              "premise": rec["part"],
              "note": "the pair's state and one slot of its moves (replayed exactly) placed at the front of the lane; "
                      "the front vehicle brakes at most as its row allows; the vehicles behind are unconstrained"}
        return (Verdict.REFUTED, f"pair type {pt.rule} behind {pt.leader_rule} (leader braking at most with "
                f"{CL.leader_brake(protocol, pt)}) in the lane {'-'.join(c for c, _ in lane)} (front first): "
                f"{rec['part']} is violated, counterexample replayed exactly", evidence, cx, ok)
    reason = "; ".join(f"{pt.rule} behind {pt.leader_rule}: {r['part']}: {r['status']}" for pt, r in open_[:4])
    return (Verdict.UNKNOWN, f"the induction needs every pair type's premises; not proved: {reason}", evidence, None,
            ok)
