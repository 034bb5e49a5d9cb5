"""claims.single_lane.prediction_breakpoints: the leader speeds where the protocol's own prediction changes piece.

Known answer for the paper (prediction vL_k = max(vL + a^i_min k h, 0), eq. (5)): the breakpoints are the
speeds k |a^i_min| h = 2k/25 m/s at which the predicted leader stops in slot k. A variant that predicts with
another deceleration must move them: the engines' exact searches follow the variant.
"""

from __future__ import annotations

from fractions import Fraction

from provesafe.catalog import get_protocol
from provesafe.claims.single_lane import prediction_breakpoints
from provesafe.interpretations import Interpretation
from provesafe.params import load_params

RULE = "single.iv.follower-iv"


def _breakpoints(protocol, interp=None, rule=RULE) -> set[Fraction]:  # type: ignore[no-untyped-def]
    params = load_params("paper")
    got = prediction_breakpoints(protocol, rule, interp or Interpretation(), params.horizon, params.subs("iv"))
    return {Fraction(int(r.p), int(r.q)) for r in got}


def test_the_paper_prediction_changes_piece_where_the_leader_stops_in_slot_k() -> None:
    bps = _breakpoints(get_protocol("lmk"))
    stops = {Fraction(8 * k, 100) for k in range(1, 11)}  # |a^i_min| k h, k = 1..N
    assert stops <= bps
    assert all(0 < b <= Fraction(8 * 12, 100) for b in bps)


def test_a_variant_prediction_moves_the_breakpoints() -> None:
    """An IV followed by an HV (D1_s) predicts its leader with the rule's a^h_min in the paper and with the
    hardest a^i_min in lmk-repaired ([prediction] accel = "hardest"): the breakpoints follow the variant."""
    rule = "single.iv.follower-hv"
    paper = _breakpoints(get_protocol("lmk"), rule=rule)
    repaired = _breakpoints(get_protocol("lmk-repaired"), rule=rule)
    assert {Fraction(6 * k, 100) for k in range(1, 11)} <= paper
    assert {Fraction(8 * k, 100) for k in range(1, 11)} <= repaired
    assert Fraction(6, 100) not in repaired
