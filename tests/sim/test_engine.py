"""The single-lane engine: exact vs float, monitors, callbacks, trace files, Fig. 4 (short), the CLI."""

from __future__ import annotations

import json
from dataclasses import replace
from fractions import Fraction as F

import numpy as np
import pytest

from provesafe.catalog import get_protocol
from provesafe.cli import main
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.sim import Segment, run
from provesafe.sim.exact import replay_exact
from provesafe.sim.scenarios import fig4, line, throughput, two_vehicle
from provesafe.sim.traceio import load_trace, save_trace

PROTOCOL = get_protocol("lmk")
PARAMS = load_params("paper")


def mixed_line(choice: str, steps: int = 60):
    return line(["iv", "hv", "iv", "iv"], spacing=8, speed=10, steps=steps, iv_choice=choice,
                leader=(Segment(F(-5), 40),))


@pytest.mark.parametrize("choice", ["brake", "max-feasible", "optimal"])
def test_exact_and_float_runs_agree(choice):
    """Float and exact runs of the same scenario stay within 1e-6 m of each other."""
    sc = mixed_line(choice)
    fl = run(sc, PROTOCOL, PARAMS)
    rep = replay_exact(sc, PROTOCOL, PARAMS, float_trace=fl)
    assert rep.max_position_difference is not None
    assert rep.max_position_difference < 1e-6


def test_hv_behind_a_leader_braking_harder_than_a_h_breaks_its_rule():
    """An HV at the rule's minimal gap behind a leader braking with a_i < a_h cannot keep to its rule."""
    sc = two_vehicle(gap=F(21, 10), v=10, vL=10, lead_accel=-8, lead_slots=100, steps=100, follower="hv")
    trace = run(sc, PROTOCOL, PARAMS, exact=True)
    assert "hv-rule" in {v.property for v in trace.violations}


def test_collision_is_detected():
    """A follower too close to a braking leader collides; the exact monitor reports it."""
    sc = two_vehicle(gap=F(1, 2), v=20, vL=10, lead_accel=-8, lead_slots=100, steps=100, follower="hv")
    trace = run(sc, PROTOCOL, PARAMS, exact=True)
    assert "collision" in {v.property for v in trace.violations}


def test_iv_move_callback_is_clamped_into_the_feasible_first_moves():
    """An adversary asking for 1000 m/s gets the largest feasible first move instead."""
    sc = two_vehicle(gap=20, v=10, vL=10, steps=20, iv_choice="optimal")
    seen = []

    def greedy(ctx):
        seen.append((ctx.lower, ctx.upper))
        return 1000.0

    trace = run(sc, PROTOCOL, PARAMS, exact=True, iv_move=greedy)
    assert all(s == "callback" for s in trace.status[:-1, 1])
    assert [hi for _, hi in seen] == list(trace.v[1:, 1])


def test_trace_roundtrip(tmp_path):
    """A saved exact trace loads back equal (Fractions kept exact)."""
    sc = mixed_line("brake", steps=10)
    trace = run(sc, PROTOCOL, PARAMS, exact=True)
    path = save_trace(trace, tmp_path / "t.npz")
    back = load_trace(path)
    assert list(trace.x.reshape(-1)) == list(back.x.reshape(-1))
    assert sc == back.scenario
    assert [v.property for v in trace.violations] == [v.property for v in back.violations]
    fl = run(sc, PROTOCOL, PARAMS)
    back_f = load_trace(save_trace(fl, tmp_path / "f.npz"))
    assert np.array_equal(fl.v, back_f.v)


def test_infeasible_reading_is_recorded():
    """When MPC (5) is infeasible the IV applies the `infeasible` reading, recorded in the status."""
    sc = two_vehicle(gap=F(1, 2), v=20, vL=0, steps=3, iv_choice="optimal")
    trace = run(sc, PROTOCOL, PARAMS, Interpretation({"infeasible": "hold"}), exact=True)
    assert "infeasible:hold" == trace.status[0, 1]
    assert F(20) == trace.v[1, 1]
    assert "mpc-infeasible" in {v.property for v in trace.violations}


def test_fig4_short_forms_platoons():
    """Short Fig. 4: HV-only flow is 3600 veh/h (5 m/s, 5 m); the all-IV line forms its platoon at ~2.5 m."""
    points = fig4(PROTOCOL, PARAMS, short=True)
    assert abs(3600 - points[0].throughput) < 1
    assert points[-1].formed
    assert abs(2.5 - points[-1].spacing) < 0.1


def test_cli_simulate_json(capsys):
    """`provesafe simulate two-vehicle --short --format json` prints one JSON object."""
    code = main(["simulate", "two-vehicle", "--short", "--format", "json"])
    out = json.loads(capsys.readouterr().out)
    assert 0 == code
    assert "two-vehicle" == out["scenario"]


def test_cli_unknown_scenario(capsys):
    """An unknown scenario is a usage error (exit 2), not a traceback."""
    assert 2 == main(["simulate", "nope"])
    assert "unknown scenario" in capsys.readouterr().err


def test_throughput_definition():
    """throughput = 3600 * mean speed / mean spacing."""
    sc = line(["hv", "hv", "hv"], spacing=5, speed=5, steps=1)
    trace = run(sc, PROTOCOL, PARAMS)
    q, _spacing, _speed, formed = throughput(trace)
    assert abs(3600 - q) < 1e-6
    assert formed
    assert replace(sc, steps=1) == trace.scenario


def test_fast_path_trajectory_equals_cvxpy_reference():
    """A 4-IV platoon join: batched fast path and per-vehicle cvxpy give the same positions (1e-6 m)."""
    from provesafe.sim.scenarios import fig4_scenario

    sc = fig4_scenario(1.0, n=4, steps=40)
    fast = run(sc, PROTOCOL, PARAMS)
    ref = run(sc, PROTOCOL, PARAMS, reference=True)
    assert 0 == fast.meta["counts"]["unknown"] == ref.meta["counts"]["unknown"]
    assert float(np.abs(fast.x - ref.x).max()) < 1e-6


@pytest.mark.slow
def test_fig4_full_sweep():
    """The full Fig. 4 sweep (11 shares, 12 vehicles, 1000 slots): HV-only flow 3600 veh/h, the all-IV line
    forms its platoon at 2.5 m."""
    points = fig4(PROTOCOL, PARAMS, lockstep=True)
    assert [k / 10 for k in range(11)] == [p.share for p in points]
    assert abs(3600 - points[0].throughput) < 1
    assert points[-1].formed
    assert abs(2.5 - points[-1].spacing) < 0.1


@pytest.mark.slow
def test_fig4_trajectories_equal_the_reference_on_a_longer_run():
    """80 % IVs, 12 vehicles, 300 slots: fast and per-vehicle cvxpy positions agree to 1e-6 m up to the first
    slot at which cvxpy reports an inaccurate answer."""
    from provesafe.sim.scenarios import fig4_scenario

    sc = fig4_scenario(0.8, n=12, steps=300)
    fast = run(sc, PROTOCOL, PARAMS)
    ref = run(sc, PROTOCOL, PARAMS, reference=True)
    bad = [t for t in range(sc.steps) if any("unknown" in str(s) for s in ref.status[t])]
    first = bad[0] if bad else sc.steps
    assert 0 == fast.meta["counts"]["unknown"]
    assert float(np.abs(fast.x[: first + 1] - ref.x[: first + 1]).max()) <= 1e-6


@pytest.mark.slow
def test_fig4_platoon_tail_loses_its_invariant_under_the_tail_only_reading():
    """Fig. 4 at 80 % IVs (platoon 1-5, an HV behind it), reading platoon.hv-behind=tail-only: the exact replay
    follows the float run (1e-9 m) and confirms, in rationals, the tail's invariant failing at slot 174 and its
    MPC (5) infeasible at slot 175; with the all-a_h reading the same 180 slots show no violation."""
    from provesafe.sim.exact import replay_exact
    from provesafe.sim.scenarios import fig4_scenario

    sc = fig4_scenario(0.8, n=12, steps=180)
    tail_only = Interpretation({"platoon.hv-behind": "tail-only"})
    floats = run(sc, PROTOCOL, PARAMS, tail_only)
    replay = replay_exact(sc, PROTOCOL, PARAMS, tail_only, float_trace=floats)
    assert replay.max_position_difference is not None and replay.max_position_difference < 1e-9
    first = {v.property: (v.step, v.vehicle) for v in reversed(replay.violations)}
    assert (174, 5) == first["invariant"]
    assert (175, 5) == first["mpc-infeasible"]
    all_ah = run(sc, PROTOCOL, PARAMS, Interpretation({"platoon.hv-behind": "all-a_h"}))
    assert [] == all_ah.violations
