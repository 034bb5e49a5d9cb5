"""Multi-lane hunting: scenario kinds, the exact-prefix confirmation, files that replay."""

from __future__ import annotations

import json
from fractions import Fraction as F
from pathlib import Path

from provesafe import Interpretation, get_protocol, load_params
from provesafe.hunt.counterexample import check_exact, iter_files, load_counterexample, replay
from provesafe.hunt.hunter import _confirm, hunt
from provesafe.hunt.strategies import MULTI_LANE_KINDS, Case, ScenarioSpace, ScriptedChooser
from provesafe.sim import Scenario, VehicleSpec

PAPER = load_params("paper")
LMK = get_protocol("lmk")


def test_hv_light_beside_an_iv_is_found_and_confirmed_exactly(tmp_path: Path) -> None:
    """On the paper's protocol an HV turning its light on next to an IV makes MPC (5) infeasible, exactly."""
    res = hunt(LMK, PAPER, properties=["mpc-infeasible"], max_examples=6, seed=0, out_dir=tmp_path,
               scenario_kinds=["ml-hv-light"], max_steps=120, shrink_limit=5)
    ph = res.properties["mpc-infeasible"]
    assert "new" == ph.status
    files = iter_files(tmp_path)
    assert 1 == len(files)
    assert files[0].with_suffix(".png").exists()
    cx = load_counterexample(files[0])
    assert len({v.lane for v in cx.scenario.vehicles}) == 2
    rr = replay(cx)
    assert rr.reproduces
    assert (cx.step, cx.vehicle, cx.margin) == (rr.step, rr.vehicle, rr.margin)
    assert "multi.iv.yield" in json.loads(files[0].read_text())["violation"]["detail"]


def test_multilane_kinds_draw_valid_worlds() -> None:
    """Each multi-lane kind draws a world of several lanes with a lane-change request to an adjacent lane."""
    space = ScenarioSpace(LMK, (PAPER,), Interpretation(), MULTI_LANE_KINDS, max_steps=100)
    for kind in MULTI_LANE_KINDS:
        case = space.draw(ScriptedChooser({"kind": kind}))
        lanes = {v.lane for v in case.scenario.vehicles}
        assert len(lanes) >= 2
        movers = [v for v in case.scenario.vehicles if v.target_lane is not None]
        assert movers and all(abs(v.target_lane - v.lane) == 1 for v in movers)  # type: ignore[operator]


def test_no_violation_when_the_exact_replay_shows_none() -> None:
    """A lone IV changing lanes and braking to rest violates nothing in the exact replay (whole run covered)."""
    sc = Scenario("ml", (VehicleSpec("iv", F(0), F(10), 0, 1, 0),), 30, iv_choice="brake")
    rr = check_exact(LMK, PAPER, Interpretation(), sc, "collision")
    assert not rr.reproduces
    assert rr.trace is not None and 30 == rr.trace.meta["exact_until"]
    assert "the exact replay shows no 'collision' violation" == rr.message


def test_float_only_failure_is_not_written(tmp_path: Path) -> None:
    """A failing float case that the exact replay does not confirm is reported float-only, no file."""
    from provesafe.hunt.outcome import PropertyHunt

    sc = Scenario("ml", (VehicleSpec("iv", F(0), F(10), 0, 1, 0),), 30, iv_choice="brake")
    ph = PropertyHunt("collision")
    _confirm(ph, [Case("ml-iv-change", PAPER, sc)], LMK, Interpretation(), 0, tmp_path, False, [])
    assert "float-only" == ph.status
    assert [] == iter_files(tmp_path)


def test_cli_hunts_and_replays_multilane_files(tmp_path: Path) -> None:
    """`provesafe hunt --kind ml-hv-light` exits 1 with a new file; `provesafe replay` on it exits 1."""
    from provesafe.cli import main

    args = ["hunt", "--kind", "ml-hv-light", "--property", "invariant", "--max-examples", "4", "--out",
            str(tmp_path)]
    assert 1 == main(args)
    assert 1 == len(iter_files(tmp_path))
    assert 1 == main(["replay", str(tmp_path)])
