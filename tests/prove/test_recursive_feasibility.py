"""thm1.recursive-feasibility decided by lemmas (issue #13, item 5): proved on the floor, refuted elsewhere."""

from __future__ import annotations

from pathlib import Path

import pytest

from provesafe.catalog import get_protocol
from provesafe.claims import recursive as CR
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove import run_prove

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"
PAPER = load_params("paper")
LMK = get_protocol("lmk")
RK = "single.iv.follower-iv"


def _one(proto, reading: str):
    (o,) = run_prove(proto, PAPER, Interpretation.parse(reading), obligations=["thm1.recursive-feasibility"]).results
    return o


def test_shift_identities_hold_for_every_plan_and_all_parameters() -> None:
    """Constraint j at t+h minus constraint j+1 at t is exactly the sum the lemmas bound (symbolic 0)."""
    for reading in ({"d0.sign": "floor"}, {"lead.index": "shifted"}):
        assert [0, 0, 0] == CR.feasibility_shift_identities(LMK, RK, Interpretation(reading), 3)


@pytest.mark.slow
def test_recursive_feasibility_is_proved_on_the_floor_reading() -> None:
    """d0.sign=floor (clip, recursive prediction): every lemma proved, so the obligation is proved."""
    o = _one(LMK, "d0.sign=floor")
    assert "proved" == o.verdict.value
    assert all(lm["status"] == "proved" for lm in o.evidence["lemmas"])


@pytest.mark.slow
def test_recursive_feasibility_is_refuted_on_the_raw_reading() -> None:
    """The paper as printed: a concrete chain (feasible at t, infeasible at t+h) replayed exactly."""
    o = _one(LMK, "default")
    assert "refuted" == o.verdict.value
    assert o.counterexample["replayed"] is True


@pytest.mark.slow
def test_a_prediction_without_braking_is_refuted_where_the_paper_is_proved() -> None:
    """A leader predicted to keep its speed is re-predicted slower a slot later: no plan survives."""
    o = _one(get_protocol(str(FIXTURES / "broken-prediction-no-braking.toml")), "d0.sign=floor")
    assert "refuted" == o.verdict.value
    assert o.counterexample["margin"].startswith("-")
