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
NO_GAP = {"iv_yield_gap": False}
"""Item 10 undone: item 10 alone also keeps an IV from yielding where items 6 and 9 act (at a gap below its yield
row), so their tests undo it too."""
PAPER_ROW = {"rules": {"multi.iv.leader-iv": {"distance": "D0", "a": "a_i"}}}
"""Item 11 undone: the paper's (and lmk-repaired's) multi-lane row to an IV leader, D0_s(., ., a^i_min)."""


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

    held, margins = at(without("gate", gates={"hv_light": [], **NO_GAP}))
    assert all(x >= 0 for x in held) and min(margins) < 0
    held, _ = at(SAFE)
    assert min(held) < 0


@pytest.mark.slow
def test_item6_the_light_gate_changes_prove() -> None:
    """Item 6, prove: without the gate an HV's light going on beside an IV leaves its yield row unsatisfiable
    (lanechange.yield-entry refuted); with it the entry is proved."""
    reading = "ds.dmin=with-dmin,lane.a=hv"
    ungated = without("gate", gates={"hv_light": [], **NO_GAP})
    assert {"refuted"} == verdicts(ungated, "lanechange.yield-entry", reading)
    assert {"proved"} == verdicts(SAFE, "lanechange.yield-entry", reading)


def _abreast() -> Scenario:
    """An HV beside an IV (same x, 10 m/s) asks for the IV's lane at slot 0 (tests/sim/test_multilane.py)."""
    return Scenario("abreast", (VehicleSpec("hv", F(20), F(10), 0, 1, 0), VehicleSpec("iv", F(20), F(10), 1)), 5)


@pytest.mark.slow  # ~6-13 CPU s: the multi-lane world compiles MPC (5) rows of two protocols
def test_item6_the_light_gate_changes_the_simulator() -> None:
    """Item 6, simulator: without the gate the HV's light goes on at once and the IV's MPC (5) with the yield row
    is infeasible; with it the light stays off (counted in meta['light_gated']) and the IV never yields."""
    ungated = run(_abreast(), without("gate", gates={"hv_light": [], **NO_GAP}), PAPER)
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


def _light_ahead_of_the_leader(gap: F = F(5001, 2500)) -> Scenario:
    """The multi-lane hunter's counterexample on lmk-safe without item 9 (ml-hv-light, seed 0): IV 1 follows IV 0
    at *gap* in lane 1 (the hunter's: D0_s(20, 20, a^i_min), the row before item 11), an HV beside IV 1 in lane 0
    asks for lane 1, both fronts brake."""
    vehicles = (VehicleSpec("iv", gap, F(20), 1), VehicleSpec("iv", F(0), F(20), 1),
                VehicleSpec("hv", F(0), F(20), 0, 1, 0))
    return Scenario("light-ahead", vehicles, 218, leader={0: (Segment(F(-6), 218),), 1: (Segment(F(-8), 218),)})


@pytest.mark.slow  # ~6-13 CPU s: the multi-lane world compiles MPC (5) rows of two protocols
def test_item9_yield_to_the_nearest_changes_the_simulator() -> None:
    """Item 9, simulator: with the paper's rule IV 1 switches to the yield row against IV 0 once the HV's light is
    on ahead of IV 0, and MPC (5) is infeasible; with yield_to=nearest it keeps following IV 0 and nothing fails."""
    paper_rule = run(_light_ahead_of_the_leader(),
                     without("yield-all", gates={"iv_yield": "all", **NO_GAP}, **PAPER_ROW), PAPER)
    assert "multi.iv.yield" in paper_rule.meta["rule_keys"][1]
    assert "mpc-infeasible" in {v.property for v in paper_rule.violations}
    # lmk-safe (item 11: IV 1 keeps D1_s to IV 0) from its own initial condition, D1_s(20, 20)
    d1 = SAFE.distances["D1"].expr.xreplace({SYM["v"]: 20, SYM["vL"]: 20}).xreplace(PAPER.subs("iv"))
    nearest = run(_light_ahead_of_the_leader(F(str(sp.Rational(d1)))), SAFE, PAPER)
    assert "multi.iv.yield" not in nearest.meta["rule_keys"][1]
    assert not nearest.violations


# -- item 10: an IV yields only at gap >= its yield row, a protocol field every engine reads --------------------

def test_yield_gap_is_protocol_data() -> None:
    """[gates] iv_yield_gap reaches Protocol.yield_gap, is inherited, is in the hash only when set (the paper's and
    the older protocols keep theirs), and takes only true / false."""
    assert SAFE.yield_gap
    assert not REPAIRED.yield_gap and not get_protocol("lmk").yield_gap
    assert "yield_gap" not in REPAIRED.canonical() and "yield_gap" in SAFE.canonical()
    ungapped = without("yield-gap", **{"gates": NO_GAP})
    assert not ungapped.yield_gap and "yield_gap" not in ungapped.canonical()
    gapped = without("yield-gap", gates={})
    assert gapped.yield_gap and gapped.hash() != ungapped.hash()
    with pytest.raises(InvalidVariant) as err:
        without("yield-gap-bad", gates={"iv_yield_gap": "yes"})
    assert "iv_yield_gap" in str(err.value.field)


def test_yields_at_reads_the_gate() -> None:
    """lane_change.yields_at: the paper yields at any gap; with the gate only at a non-negative yield-row margin."""
    from provesafe.claims import lane_change as LC
    assert LC.yields_at(REPAIRED, F(-1)) and LC.yields_at(SAFE, F(0)) and not LC.yields_at(SAFE, F(-1, 10000))


def test_item10_the_entry_claims_take_the_gate() -> None:
    """Item 10, the claims (exact points): with the gate alone (item 6 undone) the HV's light going on 1 m ahead of
    an IV at rest no longer puts it into a yield row it cannot keep (the gate excludes the point); and the new
    obligation that a vehicle starting its lane change is yielded to fails with condition (iii) as printed (item 8
    undone: at rest at gap d_s(0), the IV behind accelerating over the slot is below its yield row at t+h)."""
    interp = Interpretation.parse("ds.dmin=with-dmin,lane.a=hv")
    light = {SYM["v"]: 0, SYM["vL"]: 0, SYM["gap"]: 1}
    claim = LP.yield_entry_light(without("gate", gates={"hv_light": []}), interp, PAPER.horizon)
    held = [sp.Rational(b.expr.xreplace(light)) for b in claim.substituted(PAPER.subs("iv")).constraints]
    assert min(held) < 0
    back = without("cond-iii", conditions={"iv.iii": {"args": {"v": "vF"}, "extra": "0"}})
    ds0 = sp.Rational(back.condition_rhs("iv.iii", interp).xreplace({SYM["vF"]: 0}).xreplace(PAPER.subs("iv")))
    start = {SYM["v"]: 0, SYM["vL"]: 0, SYM["gap"]: ds0, LP.u: PAPER.iv.a_max * PAPER.h, LP.w: 0}
    for proto, negative in ((back, True), (SAFE, False)):
        c = LP.yielded_to_start(proto, interp).substituted(PAPER.subs("iv"))
        held = [sp.Rational(b.expr.xreplace(start)) for b in c.constraints]
        (m,) = [sp.Rational(e.xreplace(start)) for e in c.margins.values()]
        if negative:
            assert all(x >= 0 for x in held) and m < 0
        else:
            assert min(held) < 0  # lmk-safe's condition (iii) (one slot of acceleration) excludes the point


def _overtaken_with_the_light_on() -> Scenario:
    """The multi-lane hunter's counterexample on lmk-safe without item 10 (ml-fig5, seed 0; the report's
    counterexamples-multi-lane/lmk-safe/mpc-infeasible/84c3badeee47.json, IV 0's request after the run dropped):
    HV 2 in lane 0, behind IV 1 of lane 1, switches its light on at slot 42 (nobody behind it in lane 1: item 6's
    gate holds), accelerates past IV 1 and is in IV 1's C^Yield below d_s."""
    vehicles = (VehicleSpec("iv", F(154387, 5000), F(0), 1), VehicleSpec("iv", F(1221, 50), F(0), 1),
                VehicleSpec("hv", F(109887, 5000), F(0), 0, 1, 42), VehicleSpec("hv", F(0), F(0), 0),
                VehicleSpec("iv", F(136137, 5000), F(0), -1, 0, 93), VehicleSpec("hv", F(25226999, 1000000), F(0), -1))
    return Scenario("overtaken-with-the-light-on", vehicles, 112, leader={-1: (Segment(F(-8), 112),)},
                    hv_actions={2: (Segment(F(4), 112),), 5: (Segment(F(4), 112),)}, iv_choice="min-feasible")


@pytest.mark.slow  # ~12 CPU s: two exact multi-lane runs of 112 slots
def test_item10_the_yield_gap_changes_the_simulator() -> None:
    """Item 10, simulator (exact): without the gate IV 1 yields to HV 2 below d_s and MPC (5) with the yield row is
    infeasible at step 111 (margin -1.913 m, as the report); with it IV 1 keeps following IV 0 and nothing fails."""
    ungapped = run(_overtaken_with_the_light_on(), without("yield-gap", gates=NO_GAP), PAPER, exact=True)
    assert "multi.iv.yield" in ungapped.meta["rule_keys"][1]
    first = min(ungapped.violations, key=lambda v: v.step)
    assert ("mpc-infeasible", 111, 1, F(-1913, 1000)) == (first.property, first.step, first.vehicle, first.margin)
    gapped = run(_overtaken_with_the_light_on(), SAFE, PAPER, exact=True)
    assert "multi.iv.yield" not in gapped.meta["rule_keys"][1]
    assert not gapped.violations


@pytest.mark.slow
def test_item10_the_yield_gap_keeps_prove() -> None:
    """Item 10, prove: the new parts (the vehicle starting its lane change is yielded to) are proved on lmk-safe."""
    reading = "ds.dmin=with-dmin,lane.a=hv"
    assert {"proved"} == verdicts(SAFE, "lanechange.yield-entry", reading)
    assert {"proved"} == verdicts(SAFE, "lanechange.hv-change", "ds.dmin=with-dmin")


# -- item 11: multi-lane IVs keep D1_s (a^h_min) to IV leaders whoever follows; the row follows the leader only ----

def test_iv_hv_behind_is_protocol_data() -> None:
    """[multilane] iv_hv_behind reaches Protocol.iv_hv_behind, is inherited, is in the hash only when set, takes
    only 'd1' / 'literal', and picks the row of an IV followed by an HV in multi-lane traffic (rule_key) whatever
    the reading multi.iv-hv-behind says; lmk-safe's multi-lane IV rows all brake with a^h_min."""
    assert SAFE.iv_hv_behind == "literal"
    assert REPAIRED.iv_hv_behind is None and get_protocol("lmk").iv_hv_behind is None
    assert "iv_hv_behind" not in REPAIRED.canonical() and SAFE.canonical()["iv_hv_behind"] == "literal"
    d1 = without("d1-behind", multilane={"iv_hv_behind": "d1"})
    assert d1.hash() != SAFE.hash()
    for reading in ("multi.iv-hv-behind=literal", "multi.iv-hv-behind=d1"):
        interp = Interpretation.parse(reading)
        assert "multi.iv.leader-iv" == SAFE.rule_key("multi", "iv", "iv", "hv", interp)
        assert "single.iv.follower-hv" == d1.rule_key("multi", "iv", "iv", "hv", interp)
    assert "single.iv.follower-hv" == REPAIRED.rule_key("multi", "iv", "iv", "hv",
                                                        Interpretation.parse("multi.iv-hv-behind=d1"))
    assert {SAFE.rule(k).a for k in SAFE.rules if k.startswith("multi.iv.")} == {"a_h"}
    for bad in ("D1", 1, ["d1"]):
        with pytest.raises(InvalidVariant) as err:
            without("d1-behind-bad", multilane={"iv_hv_behind": bad})
        assert "multilane.iv_hv_behind" == err.value.field
    with pytest.raises(InvalidVariant) as err:
        without("d1-behind-key", multilane={"iv_hv_behnd": "d1"})
    assert "iv_hv_behnd" in str(err.value.field)


def _hv_behind_a_braking_front_iv() -> Scenario:
    """Counterexample (a) of item 11 (ml-hv-light, seed 0): HV 1 follows front IV 0 of lane 1 at 35.53 m, both at
    20 m/s, an HV beside IV 0 asks for lane 1; the front of lane 1 brakes with -8 m/s^2."""
    x0 = F(266503, 7500)
    vehicles = (VehicleSpec("iv", x0, F(20), 1), VehicleSpec("hv", F(0), F(20), 1),
                VehicleSpec("hv", x0, F(20), 0, 1, 0))
    return Scenario("hv-behind-a-braking-front-iv", vehicles, 2,
                    leader={0: (Segment(F(-6), 2),), 1: (Segment(F(-8), 2),)}, iv_choice="brake")


def test_item11_the_front_iv_brakes_with_its_rows_a() -> None:
    """Item 11 (a), simulator (exact): with the paper's row the front IV brakes with a^i_min and the HV behind it
    ends below its row after one slot (the report's margin, -2/10000 m); with item 11 the IV's row brakes with at
    most a^h_min, and nothing fails."""
    paper_row = run(_hv_behind_a_braking_front_iv(), without("leader-iv", **PAPER_ROW), PAPER, exact=True)
    first = min(paper_row.violations, key=lambda v: v.step)
    assert ("invariant", 1, 1) == (first.property, first.step, first.vehicle)
    assert -F(3, 10000) < first.margin < -F(1, 10000)
    safe = run(_hv_behind_a_braking_front_iv(), SAFE, PAPER, exact=True)
    assert not safe.violations
    assert (paper_row.v[1][0], safe.v[1][0]) == (20 + PAPER.h * PAPER.iv.a_min, 20 + PAPER.h * PAPER.hv.a_min)


def _hv_changes_in_behind_an_iv(gap: F = F(119497, 1600)) -> Scenario:
    """Counterexample (b) of item 11 (ml-hv-light, seed 0, on the variant with Theorem 2 (ii)'s row only while an HV
    follows): IV 1 follows IV 0 (at rest) in lane 1 at *gap* (the hunter's: D0_s(34.02, 0, a^i_min)); HV 2 in lane 0
    changes into lane 1 behind IV 1 and completes at slot 352."""
    vehicles = (VehicleSpec("iv", gap, F(0), 1), VehicleSpec("iv", F(0), F(1701, 50), 1),
                VehicleSpec("hv", F(0), F(20), 0, 1, 0))
    return Scenario("hv-changes-in-behind-an-iv", vehicles, 353,
                    leader={0: (Segment(F(-6), 50), Segment(F(4), 10), Segment(F(-6), 10)),
                            1: (Segment(F(-8), 2),)},
                    hv_actions={2: (Segment(F(-6), 50), Segment(F(-3), 303))}, iv_choice="brake")


@pytest.mark.slow  # ~2 x 5 CPU s: two float multi-lane runs of 353 slots with a turning HV
def test_item11_no_row_switch_when_an_hv_changes_in_behind() -> None:
    """Item 11 (b), simulator: with D0_s(., ., a^i_min) to IV 0 and D1_s only while an HV follows, IV 1's row
    switches when HV 2 completes its lane change behind it, and MPC (5) is infeasible at that slot; with item 11
    IV 1 keeps D1_s all along and nothing fails."""
    d1_only = run(_hv_changes_in_behind_an_iv(),
                  without("leader-iv-d1", **PAPER_ROW, multilane={"iv_hv_behind": "d1"}), PAPER)
    assert {("mpc-infeasible", 352, 1), ("invariant", 352, 1)} <= {(v.property, v.step, v.vehicle)
                                                                   for v in d1_only.violations}
    # lmk-safe's initial condition for the same state: IV 1 at D1_s(34.02, 0) behind IV 0
    d1 = SAFE.distances["D1"].expr.xreplace({SYM["v"]: sp.Rational(1701, 50), SYM["vL"]: 0}).xreplace(PAPER.subs("iv"))
    safe = run(_hv_changes_in_behind_an_iv(F(str(sp.Rational(d1)))), SAFE, PAPER)
    assert safe.meta["lane_changes"] and safe.meta["lane_changes"][0]["end_step"] is not None
    assert set(safe.meta["rule_keys"][1]) == {"multi.iv.leader-iv"}
    assert not safe.violations


# -- item 12: the HV rule counts vehicles changing into its target lane, a protocol field ---------------------------

def test_hv_target_set_is_protocol_data() -> None:
    """[multilane] hv_target_set reaches Protocol.hv_target_set, is in the hash only when it is not the paper's,
    takes only 'lane' / 'lane-or-merging', and decides hv_target_member (the claims' one place) and so the
    simulator's c^j1 / c^i."""
    from provesafe.claims import lane_change as LC
    from provesafe.sim.lanechange import hv_in_target, hv_neighbours
    assert SAFE.hv_target_set == "lane-or-merging" and REPAIRED.hv_target_set == "lane"
    assert "hv_target_set" not in REPAIRED.canonical() and "hv_target_set" in SAFE.canonical()
    paper_sets = without("merging", multilane={"hv_target_set": "lane"})
    assert "hv_target_set" not in paper_sets.canonical() and paper_sets.hash() != SAFE.hash()
    # a vehicle in lane -1 changing into lane 0 (processing) counts in lane 0 for lmk-safe only
    assert LC.hv_target_member(SAFE, 0, -1, 0, "processing") and LC.hv_target_member(SAFE, 0, -1, 0, "wait")
    assert not LC.hv_target_member(SAFE, 0, -1, 0, "free") and not LC.hv_target_member(SAFE, 0, -1, 1, "wait")
    assert not LC.hv_target_member(paper_sets, 0, -1, 0, "processing") and LC.hv_target_member(paper_sets, 0, 0, 0,
                                                                                                "free")
    # HV 0 in lane 1 -> 0 at x = 10; vehicle 1 in lane -1 -> 0 at x = 5 (processing); vehicle 2 in lane 0 at x = 20
    x, beta, alpha, states = [10, 5, 20], [1, -1, 0], [0, 0, 0], ["wait", "processing", "free"]
    for proto, behind in ((SAFE, 1), (paper_sets, None)):
        nb = hv_neighbours(x, beta, 0, 0, hv_in_target(proto, beta, alpha, states, 0))
        assert (nb.j1, nb.behind) == (2, behind)
    for bad in ("merging", True):
        with pytest.raises(InvalidVariant) as err:
            without("merging-bad", multilane={"hv_target_set": bad})
        assert "multilane.hv_target_set" == err.value.field


def _two_hvs_merge_into_one_lane() -> Scenario:
    """The multi-lane hunter's counterexample on lmk-safe without item 12 (ml-fig5, seed 0, 60 examples per property,
    reading default): HV 4 changes from lane -1 into lane 0 (processing from slot 62), HV 0 from lane 1 into lane 0
    (from slot 112); under the paper's HV rule neither counts the other in the target lane."""
    v = F(411, 50)
    vehicles = (VehicleSpec("hv", F(272443, 10000), v, 1, 0, 0), VehicleSpec("iv", F(0), v, 1),
                VehicleSpec("hv", F(239143, 10000), v, 0, 1, 110), VehicleSpec("iv", F(4027, 250), v, 0),
                VehicleSpec("hv", F(199143, 10000), v, -1, 0, 1), VehicleSpec("hv", F(1037, 100), v, -1))
    return Scenario("two-hvs-merge-into-one-lane", vehicles, 272,
                    leader={-1: (Segment(F(-6), 137),), 0: (Segment(F(4), 200), Segment(F(-6), 72)),
                            1: (Segment(F(-1), 10), Segment(F(-6), 123), Segment(F(-23, 4), 139))},
                    hv_actions={2: (Segment(F(4), 272),), 4: (Segment(F(4), 272),),
                                5: (Segment(F(-6), 231), Segment(F(0), 1), Segment(F(7, 2), 3))},
                    iv_choice="brake")


@pytest.mark.slow  # ~2 x 10 CPU s: two float multi-lane runs of 272 slots with turning vehicles
def test_item12_two_hvs_merging_into_one_lane() -> None:
    """Item 12, simulator: with the paper's HV rule the two HVs meet in lane 0 (d_min lost by HV 4 at slot 221,
    footprints overlapping at 262); with item 12 HV 0 counts HV 4 as the vehicle behind it in its target lane and
    HV 4 keeps d_s to HV 0 as its c^j1, and no vehicle collides or loses d_min."""
    reading = Interpretation.parse("lemma2.sign=magnitude,lemma2.cos=arc")
    paper_sets = run(_two_hvs_merge_into_one_lane(), without("merging", multilane={"hv_target_set": "lane"}), PAPER,
                     reading)
    bad = {(v.property, v.step, v.vehicle) for v in paper_sets.violations}
    assert {("min-gap", 221, 4), ("collision", 262, 0)} <= bad
    safe = run(_two_hvs_merge_into_one_lane(), SAFE, PAPER, reading)
    assert not {v.property for v in safe.violations} & {"collision", "min-gap"}
