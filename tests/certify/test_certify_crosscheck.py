"""Solver cross-checks of recursive feasibility and prediction soundness: agreement, and inaccurate solves."""

from __future__ import annotations

from fractions import Fraction

import pytest

from provesafe import mpc
from provesafe.catalog import get_protocol
from provesafe.certify import crosscheck
from provesafe.certify.margins import build_problem
from provesafe.certify.run import solve
from provesafe.interpretations import Interpretation
from provesafe.mpc import Outcome, SolveStatus
from provesafe.params import load_params
from provesafe.verdict import Verdict

BOX = {"v": (Fraction(0), Fraction(3)), "vL": (Fraction(0), Fraction(3))}


@pytest.fixture(scope="module")
def setup():
    protocol, params = get_protocol("lmk"), load_params("paper")
    step = build_problem(protocol, params, "recursive-feasibility", "single.iv.follower-iv", Interpretation(), "a_i",
                         BOX)
    pred = build_problem(protocol, params, "prediction-sound", "single.iv.follower-iv",
                         Interpretation({"lead.index": "hold"}), "a_i", BOX)
    return protocol, params, solve(step, 2, 1), solve(pred, 3, 1)


def test_step_and_prediction_crosschecks_agree(setup):
    """Clarabel agrees with the exact checks at the successor states, on the worst leader speed and the LP."""
    protocol, params, step, pred = setup
    s = crosscheck.crosscheck_outcome(protocol, params, step)
    assert s["states"] > 0 and 0 == s["n_disagreements"] and s["worst_w_solved"] > 0
    p = crosscheck.crosscheck_outcome(protocol, params, pred)
    assert p["solves"] > 0 and 0 == p["n_disagreements"] and p["agree"] > 0


def test_inaccurate_solves_are_unknown_and_change_no_verdict(setup, monkeypatch):
    """With every solve optimal_inaccurate, the cross-checks only count unknowns; the verdicts stay exact."""
    protocol, params, step, pred = setup

    def inaccurate(model, state):
        return mpc.MPCResult(SolveStatus(Outcome.UNKNOWN, "optimal_inaccurate", "mock"), None)

    monkeypatch.setattr(mpc, "solve_feasibility_cvxpy", inaccurate)
    monkeypatch.setattr(crosscheck, "solve_status",
                        lambda problem: SolveStatus(Outcome.UNKNOWN, "optimal_inaccurate", "mock"))
    s = crosscheck.crosscheck_outcome(protocol, params, step)
    assert 0 == s["agree"] and 0 == s["n_disagreements"] and s["solver_unknown"] >= s["states"] > 0
    p = crosscheck.crosscheck_outcome(protocol, params, pred)
    assert p["solves"] == p["solver_unknown"] > 0 and 0 == p["n_disagreements"]
    assert (Verdict.CERTIFIED, Verdict.REFUTED) == (step.verdict, pred.verdict)


def test_lane_change_mpc_respects_the_fixed_obstacle():
    """MPC (15)'s convex part: infeasible when c^l is nearer than its stopping distance, else the plan keeps
    x_t(c^l) - x_{t+(k+1)h} >= d_s(u_k, a) at every step."""
    import numpy as np

    lc = mpc.build_lane_change_model(get_protocol("lmk"), Interpretation(), load_params("paper"), 10,
                                     "single.iv.follower-iv")
    state = mpc.MPCState(10.0, 10.0, 12.0)
    assert Outcome.INFEASIBLE == mpc.solve_lane_change_cvxpy(lc, mpc.Objective("follow"), state, 3.0).status.outcome
    res = mpc.solve_lane_change_cvxpy(lc, mpc.Objective("follow"), state, 12.0)
    assert res.feasible and res.plan is not None
    piece = lc.cl_pieces[0]
    ds = piece.c2 * res.plan**2 + piece.c1 * res.plan + float(piece.c0)
    assert np.all(12.0 - np.cumsum(res.plan) * 0.01 - ds >= -1e-7)
