"""Claims: every margin built from the protocol's data, composed in one place (this package).

A *claim* says "for all variables in this admissible set, these margins are >= 0"; a *margin* is an
expression [m] (parameters symbolic until ``Params.subs``). The engines evaluate claims -- ``prove``
exactly, ``certify`` over boxes, the simulator and the hunter on states -- and never compose them:

* ``single_lane``: MPC (5)'s horizon constraints, the braking plan, the leader prediction, the rule
  distances, Theorem 1/2's induction step, the prediction's soundness (Section II);
* ``kinematic``: the speed range of eqs. (3)-(4), maximal braking, the move of an IV whose MPC is infeasible;
* ``rules``: which vehicle keeps a rule row, and its braking;
* ``hv_rule``: the margin an HV keeps (the rule for HVs);
* ``lane_change``: conditions (i)-(iv), the HV rule's (i)-(ii) (which vehicle each is checked against, which
  gate a class's wait -> processing), MPC (15)'s rows for c^j and c^l, Lemma 2;
* ``lane_pairs``: Lemma 1 and Theorem 4 -- every pair a lane change affects, during and after it;
* ``model``: the boundaries of the paper's model (how hard a leader may brake, who plans with an MPC);
* ``fallback``: invariants of a pair whose IV may fall back when MPC (5) is infeasible (issue #13);
* ``recursive``: the lemmas of MPC (5)'s recursive feasibility, one horizon constraint at a time;
* ``lane``: a lane of any length as its adjacent pairs (which rule row each pair keeps, how hard its leader brakes);
* ``safety``: what "safe" means (collision and min-gap thresholds per the ``safe`` reading).
"""

from __future__ import annotations

from . import fallback, hv_rule, kinematic, lane, lane_change, lane_pairs, model, recursive, rules, safety
from .hv_rule import assumed_leader_speed, hv_rule_margin
from .kinematic import FALLBACK_ACTIONS, SpeedRange, braking_speeds, fallback_speed, speed_range
from .rules import class_braking, rule_braking, rule_class
from .safety import GapPredicate
from .single_lane import (
    Bound,
    Claim,
    braking_feasible,
    braking_plan,
    constraint_distance,
    horizon_margins,
    initial_distance,
    leader_prediction,
    prediction_soundness,
    speed_box,
    step_invariance,
    u,
    w,
)

__all__ = [
    "FALLBACK_ACTIONS",
    "Bound",
    "Claim",
    "GapPredicate",
    "SpeedRange",
    "assumed_leader_speed",
    "braking_feasible",
    "braking_plan",
    "braking_speeds",
    "class_braking",
    "constraint_distance",
    "fallback",
    "fallback_speed",
    "horizon_margins",
    "hv_rule",
    "hv_rule_margin",
    "initial_distance",
    "kinematic",
    "lane",
    "lane_change",
    "lane_pairs",
    "leader_prediction",
    "model",
    "prediction_soundness",
    "recursive",
    "rule_braking",
    "rule_class",
    "rules",
    "safety",
    "speed_box",
    "speed_range",
    "step_invariance",
    "u",
    "w",
]
