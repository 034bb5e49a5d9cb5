"""Two-vehicle known answers, hand-derived (paper parameters: a_i = -8, h = 0.01)."""

from __future__ import annotations

from fractions import Fraction as F

import pytest

from provesafe.catalog import get_protocol
from provesafe.params import load_params
from provesafe.sim import run
from provesafe.sim.scenarios import two_vehicle


@pytest.fixture(scope="module")
def paper():
    return get_protocol("lmk"), load_params("paper")


def test_braking_follower_behind_a_stopped_leader_stops_at_hand_derived_position(paper):
    """u_k = 10 - 0.08 k for k = 1..125, so the follower stops at 0.01 (1250 - 0.04*125*126) = 6.2 m."""
    protocol, params = paper
    sc = two_vehicle(gap=20, v=10, vL=0, steps=200, iv_choice="brake")
    trace = run(sc, protocol, params, exact=True)
    assert F(31, 5) == trace.x[-1][1]
    assert F(0) == trace.v[-1][1]
    assert F(20) == trace.x[-1][0]


def test_equal_speeds_braking_positions(paper):
    """After s slots of braking from 10 m/s: x = 0.01 (10 s - 0.04 s (s+1)); the leader is at 10 + 0.1 s."""
    protocol, params = paper
    sc = two_vehicle(gap=10, v=10, vL=10, steps=50, iv_choice="brake")
    trace = run(sc, protocol, params, exact=True)
    for s in (1, 10, 50):
        assert F(1, 100) * (10 * s - F(4, 100) * s * (s + 1)) == trace.x[s][1]
        assert 10 + F(1, 10) * s == trace.x[s][0]


def test_equal_speeds_follow_keeps_speed(paper):
    """Following at the desired (= initial) speed with a safe gap keeps 10 m/s: x = 0.1 s."""
    protocol, params = paper
    sc = two_vehicle(gap=30, v=10, vL=10, steps=30, iv_choice="optimal")
    trace = run(sc, protocol, params)
    for s in (1, 15, 30):
        assert abs(0.1 * s - trace.x[s][1]) < 1e-6


def test_max_feasible_exact_run_keeps_the_invariant_behind_a_stopped_leader(paper):
    """The largest feasible first move, applied exactly, is feasible at every step (no mpc-infeasible)."""
    protocol, params = paper
    sc = two_vehicle(gap=20, v=10, vL=0, steps=150, iv_choice="max-feasible")
    trace = run(sc, protocol, params, exact=True)
    assert [] == [v for v in trace.violations if v.property == "mpc-infeasible"]
    assert all(s in ("max-feasible",) for s in trace.status[:-1, 1])
