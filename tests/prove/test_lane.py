"""Lanes of any length (issue #13, item 3): pair types from the rule table, the induction, long exact runs."""

from __future__ import annotations

import random
from fractions import Fraction
from pathlib import Path

import pytest

from provesafe.catalog import get_protocol
from provesafe.claims import lane as CL
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.prove import replay as R
from provesafe.prove import run_prove

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures" / "variants"
PAPER = load_params("paper")
F = Fraction


def test_pair_types_come_from_the_rule_table() -> None:
    """Default reading: six pair types; every HV's leader brakes at most with a^h_min (rows with a = a_h)."""
    lmk = get_protocol("lmk")
    types = CL.pair_types(lmk, Interpretation())
    got = sorted((t.rule, t.leader_rule) for t in types)
    assert [("single.hv", "single.hv"), ("single.hv", "single.iv.follower-hv"),
            ("single.iv.follower-hv", "single.hv"), ("single.iv.follower-hv", "single.iv.follower-iv"),
            ("single.iv.follower-iv", "single.hv"), ("single.iv.follower-iv", "single.iv.follower-iv")] == got
    assert all(CL.leader_brake(lmk, t) == "a_h" for t in types if t.rule == "single.hv")
    # all-a_h: the members of a platoon followed by an HV get their own row, and its head follows an a_i leader
    allah = {(t.rule, t.leader_rule) for t in CL.pair_types(lmk, Interpretation({"platoon.hv-behind": "all-a_h"}))}
    assert ("single.platoon.hv-behind", "single.iv.follower-iv") in allah


def test_every_example_lane_has_its_pair_at_the_front() -> None:
    """The lane kept for a pair type starts with that pair (leader first), as the rule table reads it."""
    lmk = get_protocol("lmk")
    interp = Interpretation({"platoon.hv-behind": "all-a_h"})
    for pt, lane in CL.pair_types(lmk, interp).items():
        keys = CL.rule_keys(lmk, interp, lane)
        assert (pt.leader_rule, pt.rule) == (keys[0], keys[1])


def test_longer_lanes_add_no_pair_type() -> None:
    """The enumeration bound is enough: lanes of up to 7 vehicles give the same pair types as up to 6."""
    lmk = get_protocol("lmk")
    for reading in ({}, {"platoon.hv-behind": "all-a_h"}):
        interp = Interpretation(reading)
        assert set(CL.pair_types(lmk, interp, 7)) == set(CL.pair_types(lmk, interp))


def test_hv_behind_flags_mark_the_non_tail_members_of_a_platoon_followed_by_an_hv() -> None:
    lane = (("iv", None), ("iv", 0), ("iv", 0), ("iv", 0), ("hv", None), ("iv", 1), ("iv", 1))
    assert [False, True, True, False, False, False, False] == CL.hv_behind_flags(lane)


@pytest.mark.slow
def test_the_paper_lane_is_refuted_with_a_replayed_pair_counterexample() -> None:
    """lmk, default reading: an HV behind an HV cannot keep its rule (hv.rule-realisable-hv-leader's
    counterexample), placed at the front of the lane hv-hv."""
    (o,) = run_prove(get_protocol("lmk"), PAPER, Interpretation(), obligations=["lane.safety"]).results
    assert "refuted" == o.verdict.value
    cx = o.counterexample
    assert cx["replayed"] is True and cx["margin"].startswith("-")
    assert ["hv", "hv"] == cx["lane_front_first"]
    from provesafe.prove.obligations import ASSUMPTIONS, SPECS

    assert ("front-brakes-per-row",) == SPECS["lane.safety"].assumptions
    assert "front-brakes-per-row" in ASSUMPTIONS


@pytest.mark.slow
def test_a_broken_rule_row_breaks_the_lane_behind_it() -> None:
    """An IV followed by an HV braking with a^i_min (on the repaired variant): the HV behind it cannot keep its
    rule; the lane is refuted."""
    proto = get_protocol(str(FIXTURES / "broken-lane-hv-behind-brakes-ai.toml"))
    (o,) = run_prove(proto, PAPER, Interpretation(), obligations=["lane.safety"]).results
    assert "refuted" == o.verdict.value
    assert "single.hv behind single.iv.follower-hv" in o.reason


@pytest.mark.slow
def test_the_repaired_lane_is_proved() -> None:
    """lmk-repaired, default reading: every pair type's premises hold, so lanes of any length are safe."""
    (o,) = run_prove(get_protocol("lmk-repaired"), PAPER, Interpretation(), obligations=["lane.safety"]).results
    assert "proved" == o.verdict.value
    assert 6 == len(o.evidence["pair_types"])


def _mixed_lane(n: int, seed: int) -> CL.Lane:
    """A lane of n vehicles (front first): HVs, free IVs and platoons, with an HV behind a platoon."""
    rng = random.Random(seed)
    out: list[tuple[str, int | None]] = []
    pid = 0
    while len(out) < n:
        kind = rng.choice(["hv", "iv", "platoon"])
        if kind == "platoon" and len(out) + 4 <= n:
            out += [("iv", pid)] * 3 + [("hv", None)]
            pid += 1
        else:
            out.append(("iv" if kind == "iv" else "hv", None))
    return tuple(out[:n])


def _run_lane(protocol_name: str, n: int, steps: int, seed: int, speed_m_s: int = 15):
    from provesafe.sim import Scenario, Segment, VehicleSpec, run

    proto = get_protocol(protocol_name)
    interp = Interpretation()
    lane = _mixed_lane(n, seed)
    keys = CL.rule_keys(proto, interp, lane)
    speed = F(speed_m_s)
    x = [F(1000)]
    for i in range(1, n):  # each follower at its rule distance plus a small slack (its initial condition)
        d = R.rule_distance(proto, interp, PAPER, keys[i], speed, speed)
        x.append(x[-1] - d - F(1, 100))
    specs = tuple(VehicleSpec(c, x[i], speed, platoon=None if p is None else f"P{p}")
                  for i, (c, p) in enumerate(lane))
    front_brake = PAPER.a_h if proto.rule(keys[0]).a == "a_h" else PAPER.a_i
    sc = Scenario("long-lane", specs, steps=steps, leader={0: (Segment(front_brake, steps),)}, iv_choice="brake")
    return lane, keys, run(sc, proto, PAPER, interp, exact=True)


BAD = ("collision", "invariant", "mpc-infeasible", "hv-rule")


@pytest.mark.slow
def test_a_mixed_lane_keeps_every_invariant_in_the_exact_simulator() -> None:
    """8 vehicles (HVs, IVs, a platoon with an HV behind), front braking as hard as its row allows: the
    simulator, exact, reads the same rows and sees no violation (lmk-repaired, where lane.safety is proved)."""
    lane, keys, trace = _run_lane("lmk-repaired", 8, 3, seed=3)
    assert keys[1:] == list(trace.meta["rule_keys"])[1:]
    assert any(c == "hv" for c, _ in lane) and any(p is not None for _, p in lane)
    assert [] == [v for v in trace.violations if v.property in BAD]


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 5])
def test_long_mixed_lanes_keep_every_invariant_until_the_front_stops(seed: int) -> None:
    """12 vehicles, 30 slots (the front brakes from 1 m/s to rest in 17-25 slots of h = 0.01 s): no violation in
    the exact simulator (lmk-repaired)."""
    _, keys, trace = _run_lane("lmk-repaired", 12, 30, seed=seed, speed_m_s=1)
    assert 0 == trace.v[-1][0]
    assert keys[1:] == list(trace.meta["rule_keys"])[1:]
    assert [] == [v for v in trace.violations if v.property in BAD]
