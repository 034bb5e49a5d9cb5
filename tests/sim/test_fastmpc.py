"""The fast MPC path solves the same problem as the per-vehicle cvxpy reference."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.certify.mpc import MPCState, Objective, build_model, solve_mpc_cvxpy
from provesafe.certify.status import Outcome, classify
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.protocols import get_protocol
from provesafe.sim.fastmpc import FastMPC, largest_first_move, largest_first_move_exact

PROTOCOL = get_protocol("lmk")
PARAMS = load_params("paper")
KEYS = ("single.iv.follower-iv", "single.iv.follower-hv", "multi.iv.leader-hv")
SOLVER = FastMPC()


def model(key: str, reading: str = "raw"):
    return build_model(PROTOCOL, key, Interpretation({"d0.sign": reading}), PARAMS, 6)


states = st.tuples(st.floats(0, 40), st.floats(0, 40), st.floats(0, 80), st.sampled_from(KEYS),
                   st.sampled_from(["follow", "join", "split"]), st.floats(0, 42), st.sampled_from(["raw", "floor"]))


@settings(max_examples=40, deadline=None)
@given(states)
def test_fast_path_first_move_equals_cvxpy(case):
    """On random states the batched Clarabel path and cvxpy agree on status and first move.

    Tolerance 1e-5 m/s: at degenerate optima (v = 0, zero objective, solver gap tolerance 1e-10) the two
    interior-point answers differ by up to ~5e-6; elsewhere they agree to ~1e-9. A fast solve that ended
    AlmostSolved is retried at tolerance 1e-8 and is then only accurate to ~2e-5 (compared at 1e-4)."""
    v, vL, gap, key, kind, vd, reading = case
    m = model(key, reading)
    obj = Objective(kind, desired_speed=vd)
    state = MPCState(v, vL, gap)
    ref = solve_mpc_cvxpy(m, obj, state)
    fast = SOLVER.solve_batch([(m, obj, state), (m, Objective("join"), MPCState(v, vL, gap + 1))])[0]
    if ref.status.outcome is Outcome.UNKNOWN or fast.status.outcome is Outcome.UNKNOWN:
        return  # inaccurate answers are never compared
    assert ref.status.outcome == fast.status.outcome
    if ref.feasible:
        loose = fast.status.solver != "clarabel"  # retried at Clarabel's default tolerance 1e-8
        assert abs(ref.first - fast.first) < (1e-4 if loose else 1e-5)


@settings(max_examples=40, deadline=None)
@given(st.floats(0, 40), st.floats(0, 40), st.floats(0, 60), st.sampled_from(KEYS))
def test_piece_margins_equal_claims_margins(v, vL, gap, key):
    """The fast first-move margins (piece decomposition) equal the claims-compiled ones."""
    m = model(key, "floor")
    u = np.array([[v, v / 2, 0.0]])
    fast = m.first_move_margin_fast(u, np.array([[vL]]), np.array([[gap]]))
    ref = m.first_move_margin(u, np.array([[vL]]), np.array([[gap]]))
    assert np.allclose(ref, fast, atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(st.fractions(0, 40, max_denominator=100), st.fractions(0, 40, max_denominator=100),
       st.fractions(0, 60, max_denominator=100), st.sampled_from(KEYS))
def test_largest_first_move_is_feasible_and_maximal(v, vL, gap, key):
    """u* (float) is feasible, u* + 1e-6 is not (unless u* is the speed bound); exact u* is exactly feasible."""
    m = model(key)
    lo, hi = m.bounds0(F(v))
    u = largest_first_move(m, np.array([float(v)]), np.array([float(vL)]), np.array([float(gap)]))[0]
    ue = largest_first_move_exact(m, F(v), F(vL), F(gap))
    feasible_lo = lo <= hi and m.first_move_margin_exact(lo, F(vL), F(gap)) >= 0
    assert feasible_lo == (ue is not None)
    if ue is None:
        return
    assert m.first_move_margin_exact(ue, F(vL), F(gap)) >= 0
    assert lo <= ue <= hi
    assert float(m.first_move_margin(u, vL, gap)) >= 0
    if u < float(hi) - 1e-6:
        assert float(m.first_move_margin(u + 1e-6, vL, gap)) < 0


@pytest.mark.parametrize(("raw", "outcome"), [("optimal", Outcome.OPTIMAL), ("infeasible", Outcome.INFEASIBLE),
                                              ("optimal_inaccurate", Outcome.UNKNOWN),
                                              ("infeasible_inaccurate", Outcome.UNKNOWN),
                                              ("Solved", Outcome.OPTIMAL), ("AlmostSolved", Outcome.UNKNOWN),
                                              ("PrimalInfeasible", Outcome.INFEASIBLE),
                                              ("solver_error", Outcome.UNKNOWN), ("whatever", Outcome.UNKNOWN)])
def test_status_mapping(raw, outcome):
    """Only optimal is feasible and only infeasible is infeasible; everything else is unknown."""
    assert outcome == classify(raw).outcome
