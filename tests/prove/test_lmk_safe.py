"""lmk-safe (issue #14, item 3): one known answer per repair in its header.

Each test takes lmk-safe, undoes one of its items (a variant that extends lmk-safe and puts the lmk-repaired item
back), and checks that the obligation the header names is refuted there, on the reading named, and proved on
lmk-safe: the item is what changes the verdict. The two protocol fields lmk-safe adds (the light gate, whom an IV
yields to) are checked in the claim (fast) and, marked slow, through the prove obligation and the simulator."""

from __future__ import annotations

from fractions import Fraction as F
from typing import Any

import pytest
import sympy as sp

from provesafe.catalog import get_protocol
from provesafe.claims import lane_pairs as LP
from provesafe.errors import InvalidVariant
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.protocol import Protocol
from provesafe.prove import run_prove
from provesafe.sim import Scenario, Segment, VehicleSpec, run
from provesafe.variant import variant_from_mapping
from provesafe.vocabulary import SYM

PAPER = load_params("paper")
SAFE = get_protocol("lmk-safe")
REPAIRED = get_protocol("lmk-repaired")


def without(name: str, **tables: Any) -> Protocol:
    """lmk-safe with the given tables overridden (one item undone)."""
    return variant_from_mapping({"name": f"lmk-safe-without-{name}", "extends": "lmk-safe", **tables},
                                src=f"<test {name}>")


def verdicts(protocol: Protocol, oid: str, reading: str) -> set[str]:
    res = run_prove(protocol, PAPER, Interpretation.parse(reading), obligations=[oid])
    return {r.verdict.value for r in res.results}


def test_item1_the_prediction_is_the_protocols_own() -> None:
    """Item 1: no lead.* reading applies to lmk-safe; the hold prediction (one slot of braking) is refuted by
    mpc.prediction-sound, the recursive clipped one is proved."""
    assert () == SAFE.prediction_dependencies()
    hold = without("recursive-prediction", prediction={"speed": "vL + a_i*h", "advance": "vL + a_i*h"})
    assert {"refuted"} == verdicts(hold, "mpc.prediction-sound", "default")
    assert {"proved"} == verdicts(SAFE, "mpc.prediction-sound", "default")


def test_item2_one_h2_constant() -> None:
    """Item 2: with lmk-repaired's D0_s and D1_s (the constant -a h^2/2 per a), Theorem 2 (i)'s follower-side
    condition misses the IV's own D0_s(., ., a^i_min) by 1/10000 m at v = 0, vL = 42."""
    back = without("one-constant", distances={"D0": str(REPAIRED.distances["D0"].expr),
                                              "D1": str(REPAIRED.distances["D1"].expr)})
    assert {"refuted"} == verdicts(back, "thm2.iv-follower-distance", "default")
    assert {"proved"} == verdicts(SAFE, "thm2.iv-follower-distance", "default")


def test_item3_ds_includes_dmin() -> None:
    """Item 3: d_s without d_min is below d_min at rest (thm3.ds-min-gap, ds.dmin=quoted)."""
    back = without("ds-dmin", distances={"ds": "v**2/(-2*a_h) + v*h - a_i*h**2/2"})
    assert {"refuted"} == verdicts(back, "thm3.ds-min-gap", "ds.dmin=quoted")
    assert {"proved"} == verdicts(SAFE, "thm3.ds-min-gap", "ds.dmin=quoted")


def test_item4_ds_with_the_weaker_braking() -> None:
    """Item 4: d_s(v, a) with the row's a: MPC (15)'s c^l row d_s(v, a^i_min) is below the row after the change
    (lanechange.completion, lane.a=iv)."""
    back = without("ds-a_h", distances={"ds": "v**2/(-2*a) + v*h - a_i*h**2/2 + d_min"})
    reading = "lane.a=iv,multi.iv-hv-behind=literal,ds.dmin=quoted,multi.hv-distance=d0"
    assert "refuted" in verdicts(back, "lanechange.completion", reading)
    assert {"proved"} == verdicts(SAFE, "lanechange.completion", reading)


def test_item5_multi_lane_hv_keeps_ds() -> None:
    """Item 5: an HV whose free/wait row is D0_s(., ., a^h_min) cannot keep the processing row d_s once its light
    is on (lanechange.hv-change, multi.hv-distance=d0)."""
    back = without("multi-hv-ds", rules={"multi.hv": {"distance": "D0", "a": "a_h"}})
    reading = "multi.hv-distance=d0,ds.dmin=with-dmin"
    assert {"refuted"} <= verdicts(back, "lanechange.hv-change", reading)
    assert {"proved"} == verdicts(SAFE, "lanechange.hv-change", reading)


def test_item7_condition_i_uses_d1() -> None:
    """Item 7: with condition (i) and MPC (15)'s c^j row on D0_s(., ., lane a_min), the row kept to c^j is below
    D1_s, the row of the IV once an HV follows it (lanechange.completion, lane.a=iv, multi.iv-hv-behind=d1)."""
    back = without("cj-d1", conditions={"iv.i": {"distance": "D0"}})
    reading = "lane.a=iv,multi.iv-hv-behind=d1,ds.dmin=quoted"
    assert "refuted" in verdicts(back, "lanechange.completion", reading)
    assert {"proved"} == verdicts(SAFE, "lanechange.completion", reading)


# -- item 6: the light gate, a protocol field every engine reads ----------------------------------------------

def test_the_light_gate_is_protocol_data() -> None:
    """[gates] hv_light reaches Protocol.light_gate, is inherited, can be removed, changes the hash, and accepts
    only HV conditions."""
    assert ("hv.ii",) == SAFE.light_gate
    assert () == REPAIRED.light_gate == get_protocol("lmk").light_gate
    ungated = without("gate", gates={"hv_light": []})
    assert () == ungated.light_gate and ungated.hash() != SAFE.hash()
    with pytest.raises(InvalidVariant) as err:
        without("gate-bad", gates={"hv_light": ["iv.i"]})
    assert "gates.hv_light" in str(err.value.args) or "gates.hv_light" in err.value.message + str(err.value.field)


def test_item6_the_light_gate_excludes_the_counterexample() -> None:
    """Item 6, the claim (exact, at lmk-repaired's counterexample: both at rest, the HV 1 m ahead): without the gate
    the point is admissible and a yield-row margin is negative; with it the gate's constraint (the HV rule's (ii)
    for the IV behind) excludes the point."""
    interp = Interpretation.parse("ds.dmin=with-dmin,lane.a=hv")
    point = {SYM["v"]: 0, SYM["vL"]: 0, SYM["gap"]: 1}

    def at(protocol: Protocol) -> tuple[list[Any], list[Any]]:
        claim = LP.yield_entry_light(protocol, interp, PAPER.horizon).substituted(PAPER.subs("iv"))
        held = [sp.Rational(b.expr.xreplace(point)) for b in claim.constraints]
        return held, [sp.Rational(m.xreplace(point)) for m in claim.margins.values()]

    held, margins = at(without("gate", gates={"hv_light": []}))
    assert all(x >= 0 for x in held) and min(margins) < 0
    held, _ = at(SAFE)
    assert min(held) < 0


@pytest.mark.slow
def test_item6_the_light_gate_changes_prove() -> None:
    """Item 6, prove: without the gate an HV's light going on beside an IV leaves its yield row unsatisfiable
    (lanechange.yield-entry refuted); with it the entry is proved."""
    reading = "ds.dmin=with-dmin,lane.a=hv"
    ungated = without("gate", gates={"hv_light": []})
    assert {"refuted"} == verdicts(ungated, "lanechange.yield-entry", reading)
    assert {"proved"} == verdicts(SAFE, "lanechange.yield-entry", reading)


def _abreast() -> Scenario:
    """An HV beside an IV (same x, 10 m/s) asks for the IV's lane at slot 0 (tests/sim/test_multilane.py)."""
    return Scenario("abreast", (VehicleSpec("hv", F(20), F(10), 0, 1, 0), VehicleSpec("iv", F(20), F(10), 1)), 5)


@pytest.mark.slow  # ~6-13 CPU s: the multi-lane world compiles MPC (5) rows of two protocols
def test_item6_the_light_gate_changes_the_simulator() -> None:
    """Item 6, simulator: without the gate the HV's light goes on at once and the IV's MPC (5) with the yield row
    is infeasible; with it the light stays off (counted in meta['light_gated']) and the IV never yields."""
    ungated = run(_abreast(), without("gate", gates={"hv_light": []}), PAPER)
    assert "multi.iv.yield" in ungated.meta["rule_keys"][1]
    assert "mpc-infeasible" in {v.property for v in ungated.violations}
    gated = run(_abreast(), SAFE, PAPER)
    assert 5 == gated.meta["light_gated"]["0"]
    assert "multi.iv.yield" not in gated.meta["rule_keys"][1]
    assert not gated.violations


def test_item8_condition_iii_leaves_a_slot_of_acceleration() -> None:
    """Item 8: with condition (iii) as printed (d_s(vF)), the IV behind, at rest at gap d_s(0), accelerates over
    the slot in which c^i starts and is in C^Yield at gap d_min: the yield row fails (lanechange.yield-entry)."""
    back = without("cond-iii", conditions={"iv.iii": {"args": {"v": "vF"}, "extra": "0"}})
    reading = "ds.dmin=with-dmin,lane.a=hv"
    assert {"refuted"} == verdicts(back, "lanechange.yield-entry", reading)


# -- item 9: an IV yields only to the nearest, a protocol field every engine reads ------------------------------

def test_iv_yield_is_protocol_data() -> None:
    """[gates] iv_yield reaches Protocol.yield_to, is inherited, changes the hash, and takes only its values."""
    assert "nearest" == SAFE.yield_to
    assert "all" == REPAIRED.yield_to == get_protocol("lmk").yield_to
    paper_rule = without("yield-all", gates={"iv_yield": "all"})
    assert "all" == paper_rule.yield_to and paper_rule.hash() != SAFE.hash()
    with pytest.raises(InvalidVariant):
        without("yield-bad", gates={"iv_yield": "sometimes"})


def test_item9_yield_to_the_nearest_changes_prove() -> None:
    """Item 9, the claim: with the paper's rule a vehicle entering C^Yield beyond the IV's leader switches the IV's
    row to that leader from D0_s to d_s, larger (exact negative margin at v = vL = 20 m/s); with yield_to=nearest
    the row does not switch."""
    interp = Interpretation()
    point = {SYM["v"]: 20, SYM["vL"]: 20}

    def margin(protocol: Protocol) -> Any:
        claim = LP.yield_beyond_leader(protocol, interp, "iv").substituted(PAPER.subs("iv"))
        return sp.Rational(claim.margins["kept - new row"].xreplace(point))

    assert margin(without("yield-all", gates={"iv_yield": "all"})) < 0
    assert 0 == margin(SAFE)


def _light_ahead_of_the_leader() -> Scenario:
    """The multi-lane hunter's counterexample on lmk-safe without item 9 (ml-hv-light, seed 0): IV 1 follows IV 0
    at D0_s in lane 1, an HV beside IV 1 in lane 0 asks for lane 1, both fronts brake."""
    vehicles = (VehicleSpec("iv", F(5001, 2500), F(20), 1), VehicleSpec("iv", F(0), F(20), 1),
                VehicleSpec("hv", F(0), F(20), 0, 1, 0))
    return Scenario("light-ahead", vehicles, 218, leader={0: (Segment(F(-6), 218),), 1: (Segment(F(-8), 218),)})


@pytest.mark.slow  # ~6-13 CPU s: the multi-lane world compiles MPC (5) rows of two protocols
def test_item9_yield_to_the_nearest_changes_the_simulator() -> None:
    """Item 9, simulator: with the paper's rule IV 1 switches to the yield row against IV 0 once the HV's light is
    on ahead of IV 0, and MPC (5) is infeasible; with yield_to=nearest it keeps following IV 0 and nothing fails."""
    paper_rule = run(_light_ahead_of_the_leader(), without("yield-all", gates={"iv_yield": "all"}), PAPER)
    assert "multi.iv.yield" in paper_rule.meta["rule_keys"][1]
    assert "mpc-infeasible" in {v.property for v in paper_rule.violations}
    nearest = run(_light_ahead_of_the_leader(), SAFE, PAPER)
    assert "multi.iv.yield" not in nearest.meta["rule_keys"][1]
    assert not nearest.violations
