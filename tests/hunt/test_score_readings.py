"""The hunter's scores and drawn gaps take the collision threshold from ``claims.safety`` (the ``safe``
reading), and its compiled rule evaluators are keyed by the parameters' content, not their identity."""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction
from types import SimpleNamespace

import pytest

from provesafe import Interpretation, get_protocol, load_params
from provesafe.claims import safety
from provesafe.errors import InvalidParams
from provesafe.hunt import score
from provesafe.hunt.space import ScenarioSpace

PAPER = load_params("paper")  # d_min = 2 m, vehicle_length = 9/2 m
LMK = get_protocol("lmk")
READINGS = ("positive-gap", "min-gap", "length")


@pytest.mark.parametrize("reading", READINGS)
def test_score_thresholds_are_the_safety_predicates(reading: str) -> None:
    interp = Interpretation({"safe": reading})
    collision, gap = score._thresholds(PAPER, interp)
    assert collision == float(safety.collision(interp, PAPER).threshold)
    assert gap == float(safety.min_gap(PAPER).threshold) == 2.0
    assert collision == {"positive-gap": 0.0, "min-gap": 2.0, "length": 4.5}[reading]


@pytest.mark.parametrize("reading", READINGS)
def test_batch_collision_score_follows_the_reading(reading: str) -> None:
    """A smallest gap of 3 m scores 3 - threshold: 3 m (positive-gap), 1 m (min-gap), -1.5 m (length)."""
    outcome = SimpleNamespace(min_gap=[3.0, None], class_margin={}, min_margin={}, first={})
    scores = score.batch_scores(outcome, PAPER, Interpretation({"safe": reading}))
    assert math.isclose(scores["collision"], {"positive-gap": 3.0, "min-gap": 1.0, "length": -1.5}[reading])
    assert math.isclose(scores["min-gap"], 1.0)


@pytest.mark.parametrize("reading", READINGS)
def test_drawn_gaps_use_the_safety_threshold(reading: str) -> None:
    space = ScenarioSpace(LMK, (PAPER,), Interpretation({"safe": reading}))
    assert space.collision_threshold(PAPER) == safety.collision(Interpretation({"safe": reading}), PAPER).threshold


def test_length_reading_without_a_length_is_an_error_not_a_zero_threshold() -> None:
    no_length = dataclasses.replace(PAPER, vehicle_length=None)
    with pytest.raises(InvalidParams, match="vehicle_length"):
        score._thresholds(no_length, Interpretation({"safe": "length"}))


def test_rule_evaluators_are_keyed_by_content() -> None:
    """An equal copy of the parameters (another object) reuses the compiled evaluator and the value."""
    space = ScenarioSpace(LMK, (PAPER,), Interpretation())
    key = space.rule_key(["iv", "iv"], 1, [None, None])
    v, vl = Fraction(20), Fraction(15)
    d = space.hypothesis_gap(PAPER, key, "iv", v, vl, Fraction(0))
    entries = len(space._values)
    copy = dataclasses.replace(PAPER)
    assert copy is not PAPER and copy == PAPER
    assert space.hypothesis_gap(copy, key, "iv", v, vl, Fraction(0)) == d
    assert len(space._values) == entries
