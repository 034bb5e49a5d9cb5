"""Model boundaries as readings: behaviour outside the paper's model is a named reading, reported under its name
and never the default (``claims.model``, ``model.leader``, ``model.hv-mpc``)."""

from __future__ import annotations

from dataclasses import replace

from provesafe.catalog import get_protocol
from provesafe.certify.margins import enumerate_problems
from provesafe.claims import model
from provesafe.interpretations import AMBIGUITIES, Interpretation
from provesafe.params import load_params
from provesafe.prove.engine import obligation_results
from provesafe.verdict import Verdict

LMK = get_protocol("lmk")
PAPER = load_params("paper")
PAPER3 = replace(PAPER, horizon=3)
HARDEST = Interpretation({"model.leader": "hardest"})


def test_out_of_model_readings_are_named_and_not_default() -> None:
    """Each model boundary has the paper's model as default and its out-of-model option marked as such."""
    for aid, option in (("model.leader", "hardest"), ("model.hv-mpc", "mpc")):
        amb = AMBIGUITIES[aid]
        assert amb.default not in amb.out_of_model
        assert (option,) == amb.out_of_model
    assert [] == Interpretation().out_of_model()
    assert ["model.leader=hardest"] == HARDEST.out_of_model()


def test_the_leader_of_an_hv_brakes_as_the_model_allows() -> None:
    """Single lane: an HV's leader is an HV or an IV keeping D1_s with a^h_min (Theorem 2 (ii)). Multi-lane: the
    literal following protocol lets an IV followed by an HV brake with a^i_min; with d1 it brakes with a^h_min."""
    assert "a_h" == model.hv_leader_brake(LMK, "single.hv", Interpretation())
    assert "a_i" == model.hv_leader_brake(LMK, "single.hv", HARDEST)
    assert "a_i" == model.hv_leader_brake(LMK, "multi.hv", Interpretation())
    assert "a_h" == model.hv_leader_brake(LMK, "multi.hv", Interpretation({"multi.iv-hv-behind": "d1"}))


def test_hv_rule_realisable_reports_the_hardest_leader_under_its_name() -> None:
    """hv.rule-realisable is proved in the model (d0.sign=floor) and refuted only under model.leader=hardest."""
    results = {r.interpretation["model.leader"]: r for r in obligation_results(
        "hv.rule-realisable", LMK, PAPER) if r.interpretation["d0.sign"] == "floor"}
    assert Verdict.PROVED == results["model"].verdict
    assert Verdict.REFUTED == results["hardest"].verdict


def test_certify_treats_an_hv_as_an_mpc_vehicle_only_under_its_reading() -> None:
    """certify builds MPC (5) problems of the HV row only under model.hv-mpc=mpc, and an a_i-braking leader of an
    HV (or an HV leader braking with a_i) only under model.leader=hardest: each problem under one reading."""
    def ids(**choices: str) -> list[str]:
        interp = Interpretation(choices)
        return sorted(p.id for p in enumerate_problems(LMK, PAPER3, interp, claims=["prediction-sound"],
                                                       rule_keys=["single.hv", "multi.iv.leader-hv"]))
    assert ["prediction-sound/multi.iv.leader-hv/a_h-leader"] == ids()
    assert ["prediction-sound/multi.iv.leader-hv/a_i-leader"] == ids(**{"model.leader": "hardest"})
    assert ["prediction-sound/multi.iv.leader-hv/a_h-leader", "prediction-sound/single.hv/a_h-leader"] == ids(
        **{"model.hv-mpc": "mpc"})
    assert ["prediction-sound/multi.iv.leader-hv/a_i-leader", "prediction-sound/single.hv/a_i-leader"] == ids(
        **{"model.hv-mpc": "mpc", "model.leader": "hardest"})
