"""Counterexample files: schema round trip, validation of user input, exact re-check before writing."""

from __future__ import annotations

import json
from fractions import Fraction
from pathlib import Path

import pytest

from provesafe import Interpretation, get_protocol, load_params
from provesafe.errors import InvalidCounterexample
from provesafe.hunt.counterexample import (
    Counterexample,
    counterexample_from_dict,
    load_counterexample,
    replay,
    write_counterexample,
)
from provesafe.sim.api import Scenario, Segment, VehicleSpec

PAPER = load_params("paper")
LMK = get_protocol("lmk")


def stopped_follower() -> Scenario:
    """A stopped IV behind an IV at 0.06 m/s braking with a^i_min, at the D0_s boundary (hand analysis)."""
    d0 = Fraction(79983, 40000)  # D0_s(0, 3/50, -8) with the paper's parameters
    return Scenario("stopped-follower", (VehicleSpec("iv", d0, Fraction(3, 50)), VehicleSpec("iv", Fraction(0),
                                                                                           Fraction(0))),
                    3, {0: (Segment(Fraction(-8), 1),)}, {}, "brake")


def cx_for(scenario: Scenario, prop: str = "invariant") -> Counterexample:
    return Counterexample("lmk", LMK.hash(), Interpretation(), PAPER, prop, scenario, 0, 0, None, float("nan"))


def test_round_trip() -> None:
    """A counterexample survives to_dict / from_dict unchanged, hash included."""
    cx = cx_for(stopped_follower())
    again = counterexample_from_dict(json.loads(json.dumps(cx.to_dict())))
    assert cx.short_hash() == again.short_hash()
    assert cx.scenario == again.scenario
    assert cx.params.to_dict() == again.params.to_dict()


def test_exact_replay_of_stopped_follower() -> None:
    """The stopped follower loses invariant margin in the first slot (exact rationals)."""
    rr = replay(cx_for(stopped_follower()), protocol=LMK)
    assert rr.reproduces
    assert 1 == rr.step
    assert isinstance(rr.margin, Fraction) and rr.margin < 0


def test_write_checks_exactly_and_does_not_duplicate(tmp_path: Path) -> None:
    """A file is written only after the exact replay, and re-finding it rewrites the same file."""
    cx = cx_for(stopped_follower())
    first = write_counterexample(cx, tmp_path, protocol=LMK, plot=False)
    second = write_counterexample(cx, tmp_path, protocol=LMK, plot=False)
    assert first.created and not second.created
    assert first.path == second.path
    assert [first.path] == sorted(tmp_path.rglob("*.json"))
    loaded = load_counterexample(first.path)
    assert 1 == loaded.step and loaded.margin is not None and loaded.margin < 0


def test_no_violation_is_not_written(tmp_path: Path) -> None:
    """A scenario whose exact replay does not violate the property is refused."""
    sc = Scenario("calm", (VehicleSpec("iv", Fraction(50), Fraction(0)), VehicleSpec("iv", Fraction(0), Fraction(0))),
                  3, {}, {}, "brake")
    with pytest.raises(ValueError, match="not written"):
        write_counterexample(cx_for(sc, "collision"), tmp_path, protocol=LMK, plot=False)
    assert [] == list(tmp_path.rglob("*.json"))


def _good() -> dict:
    return cx_for(stopped_follower()).to_dict()


@pytest.mark.parametrize(("edit", "field"), [
    (lambda d: d.pop("scenario"), "scenario"),
    (lambda d: d.__setitem__("schema", "other/9"), "schema"),
    (lambda d: d.__setitem__("property", "crash"), "property"),
    (lambda d: d["scenario"]["vehicles"][1].__setitem__("v", 0.5), "scenario.vehicles[1].v"),
    (lambda d: d["scenario"]["vehicles"][0].__setitem__("cls", "truck"), "scenario.vehicles[0].cls"),
    (lambda d: d["scenario"]["leader"]["0"][0].__setitem__("slots", 0), "scenario.leader.0[0].slots"),
    (lambda d: d["scenario"].__setitem__("iv_choice", "random"), "scenario.iv_choice"),
    (lambda d: d["params"]["iv"].__setitem__("a_min", "3"), "params.iv.a_min"),
    (lambda d: d["interpretation"]["choices"].__setitem__("lead.clip", "maybe"), "interpretation.lead.clip"),
    (lambda d: d["violation"].__setitem__("step", -1), "violation.step"),
    (lambda d: d["violation"].__setitem__("margin_bounds", ["-1"]), "violation.margin_bounds"),
    (lambda d: d["violation"].__setitem__("margin_bounds", [-0.5, "0"]), "violation.margin_bounds[0]"),
    (lambda d: d["violation"].__setitem__("margin_bounds", ["0", "-1"]), "violation.margin_bounds"),
    (lambda d: d["violation"].__setitem__("arithmetic", "interval"), "violation.arithmetic"),
    (lambda d: d.__setitem__("hash", "000000000000"), "hash"),
    (lambda d: d.__setitem__("extra", 1), "extra"),
])
def test_malformed_fields_are_named(edit, field: str) -> None:
    """A malformed file raises InvalidCounterexample naming the field."""
    d = _good()
    d.pop("hash") if field not in ("hash",) else None
    edit(d)
    with pytest.raises(InvalidCounterexample) as info:
        counterexample_from_dict(d, source="x.json")
    assert field == info.value.field


def test_invalid_json_is_reported(tmp_path: Path) -> None:
    """A file that is not JSON is an InvalidCounterexample, not a traceback."""
    p = tmp_path / "bad.json"
    p.write_text("{not json", encoding="utf-8")
    with pytest.raises(InvalidCounterexample, match="not valid JSON"):
        load_counterexample(p)
