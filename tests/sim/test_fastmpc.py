"""The fast MPC path solves the same problem as the per-vehicle cvxpy reference."""

from __future__ import annotations

from fractions import Fraction as F

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from provesafe.catalog import get_protocol
from provesafe.interpretations import Interpretation
from provesafe.mpc import (
    FastMPC,
    IPMSettings,
    MPCState,
    Objective,
    Outcome,
    build_model,
    classify,
    largest_first_move,
    largest_first_move_exact,
    run_lockstep,
    solve_mpc_cvxpy,
)
from provesafe.params import load_params
from provesafe.sim import run
from provesafe.sim.scenarios import fig4_scenario

PROTOCOL = get_protocol("lmk")
PARAMS = load_params("paper")
KEYS = ("single.iv.follower-iv", "single.iv.follower-hv", "multi.iv.leader-hv")
SOLVER = FastMPC()


def model(key: str, reading: str = "raw"):
    return build_model(PROTOCOL, key, Interpretation({"d0.sign": reading}), PARAMS, 6)


states = st.tuples(st.floats(0, 40), st.floats(0, 40), st.floats(0, 80), st.sampled_from(KEYS),
                   st.sampled_from(["follow", "join", "split"]), st.floats(0, 42), st.sampled_from(["raw", "floor"]))


@settings(max_examples=5, deadline=None)
@given(states)
def test_fast_path_first_move_equals_cvxpy(case):
    """On random states the batched interior-point path and cvxpy agree on status and first move.

    The interior-point answer passes a KKT check at 1e-9 (residuals ~1e-12); the cvxpy/Clarabel
    reference (gap tolerance 1e-10) is itself off by up to ~1e-7 m/s at some optima, hence 1e-6."""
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
        assert abs(ref.first - fast.first) < 1e-6


@settings(max_examples=25, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 40), st.floats(0, 40), st.floats(0, 80), st.sampled_from(KEYS),
                          st.sampled_from(["follow", "join", "split"])), min_size=2, max_size=6))
def test_answer_does_not_depend_on_the_batch(cases):
    """A problem solved in a batch gets the plan it gets alone (up to rounding, 1e-12)."""
    reqs = [(model(key), Objective(kind, desired_speed=10.0), MPCState(v, vL, gap)) for v, vL, gap, key, kind in cases]
    together = SOLVER.solve_batch(reqs)
    for req, res in zip(reqs, together, strict=True):
        alone = SOLVER.solve_batch([req])[0]
        assert alone.status.outcome == res.status.outcome
        if res.feasible:
            assert np.allclose(alone.plan, res.plan, rtol=0, atol=1e-12)


def test_ipm_failures_fall_back_to_clarabel():
    """An interior-point run that does not converge is re-solved by Clarabel and counted."""
    solver = FastMPC(ipm_settings=IPMSettings(max_iter=2))
    m = model("single.iv.follower-iv")
    reqs = [(m, Objective("join"), MPCState(5.0, 5.0, 5.0)), (m, Objective("follow", desired_speed=8.0),
                                                              MPCState(5.0, 4.0, 9.0))]
    out = solver.solve_batch(reqs)
    assert 2 == solver.fallbacks
    assert ["clarabel", "clarabel"] == [r.status.solver for r in out]
    for (_m, obj, state), r in zip(reqs, out, strict=True):
        assert abs(solve_mpc_cvxpy(m, obj, state).first - r.first) < 1e-6


def test_compiled_evaluators_equal_the_model_evaluators():
    """The jointly compiled claims expressions give the model's own values."""
    rng = np.random.default_rng(7)
    for key in KEYS[:2]:
        for reading in ("raw", "floor"):
            m = model(key, reading)
            c = SOLVER.compiled(m)
            vL, gap, u = rng.uniform(0, 40, 30), rng.uniform(-5, 80, 30), rng.uniform(0, 40, 30)
            plans = rng.uniform(0, 40, (30, m.horizon))
            lt, c0 = c.lead_travel_c0(vL)
            assert np.allclose(m.lead_travel_values(vL), lt, atol=1e-12)
            assert np.allclose(m.c0(vL), c0, atol=1e-12)
            assert np.allclose(m.first_move_margin(u, vL, gap), c.first_margin(u, vL, gap), atol=1e-9)
            assert np.allclose(m.plan_margins(plans, vL, gap), c.plan_margins(plans, vL, gap), atol=1e-9)
            assert np.allclose(m.first_move_margin(u, vL, gap),
                               [m.first_move_margin_float(*a) for a in zip(u, vL, gap, strict=True)], atol=1e-9)


def test_fig4_trajectories_equal_the_cvxpy_reference():
    """A shortened Fig. 4 run (100 % IVs, 6 vehicles, 30 slots): positions within 1e-6 m of the reference."""
    sc = fig4_scenario(1.0, n=6, steps=30)
    fast = run(sc, PROTOCOL, PARAMS, solver=FastMPC())
    ref = run(sc, PROTOCOL, PARAMS, reference=True)
    assert 0 == fast.meta["counts"]["unknown"]
    assert float(np.abs(fast.x - ref.x).max()) <= 1e-6


@settings(max_examples=10, deadline=None)
@given(states, st.tuples(st.floats(0, 40), st.floats(0, 40), st.floats(0, 80)))
def test_warm_started_answer_equals_cvxpy(case, before):
    """A problem solved after another one under the same key (its active set tried first) gets the cvxpy
    reference's status and first move (1e-6)."""
    v, vL, gap, key, kind, vd, reading = case
    m = model(key, reading)
    obj = Objective(kind, desired_speed=vd)
    solver = FastMPC()
    solver.solve_batch([(m, obj, MPCState(*before))], keys=["car"])
    fast = solver.solve_batch([(m, obj, MPCState(v, vL, gap))], keys=["car"])[0]
    ref = solve_mpc_cvxpy(m, obj, MPCState(v, vL, gap))
    if ref.status.outcome is Outcome.UNKNOWN or fast.status.outcome is Outcome.UNKNOWN:
        return
    assert ref.status.outcome == fast.status.outcome
    if ref.feasible:
        assert abs(ref.first - fast.first) < 1e-6


@pytest.mark.slow
def test_warm_start_keeps_the_trajectories_of_the_reference():
    """Fig. 4 at 60 % IVs (5 vehicles, 200 slots; degenerate vertices from slot ~150): the warm-started
    path (active set, vertex and interior-point answers) gives the cold interior-point path's positions
    (1e-8 m) throughout, and the cvxpy reference's (1e-6 m) up to the first slot where cvxpy/Clarabel
    reports an inaccurate answer (the reference engine then brakes, so later slots are not comparable)."""
    sc = fig4_scenario(0.6, n=5, steps=200)
    warm = FastMPC()
    fast = run(sc, PROTOCOL, PARAMS, solver=warm)
    cold = run(sc, PROTOCOL, PARAMS, solver=FastMPC(warm=False))
    ref = run(sc, PROTOCOL, PARAMS, reference=True)
    assert warm.active_set_hits > 0.9 * warm.problems
    assert warm.vertex_hits >= 1
    assert 0 == warm.fallbacks == fast.meta["counts"]["unknown"] == cold.meta["counts"]["unknown"]
    assert float(np.abs(fast.x - cold.x).max()) <= 1e-8
    assert fast.status.tolist() == cold.status.tolist()
    bad = [t for t in range(sc.steps) if any("unknown" in str(s) for s in ref.status[t])]
    first = bad[0] if bad else sc.steps
    assert first >= 150
    assert float(np.abs(fast.x[: first + 1] - ref.x[: first + 1]).max()) <= 1e-6


def test_lockstep_runs_equal_one_by_one_runs():
    """Shares run in lockstep (batched solves) give the traces of separate runs (up to rounding)."""
    scenarios = [fig4_scenario(s, n=5, steps=20) for s in (0.0, 0.6, 1.0)]
    alone = [run(sc, PROTOCOL, PARAMS, solver=FastMPC()) for sc in scenarios]
    inner = FastMPC()
    together = run_lockstep([lambda sv, sc=sc: run(sc, PROTOCOL, PARAMS, solver=sv) for sc in scenarios], inner)
    for a, b in zip(alone, together, strict=True):
        assert np.allclose(a.x, b.x, rtol=0, atol=1e-9)
    assert inner.problems == sum(t.meta["counts"]["solves"] for t in together)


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


def test_reset_counters_keeps_the_caches_and_forgets_the_answers():
    """After reset_counters the counters are zero, nothing is remembered, and the answer is unchanged."""
    solver = FastMPC()
    req = [(model("single.iv.follower-iv"), Objective("join"), MPCState(5.0, 5.0, 5.0))]
    first = solver.solve_batch(req, keys=["car"])[0]
    solver.reset_counters()
    assert (0, 0, 0) == (solver.problems, solver.active_set_hits, solver.ipm_calls)
    again = solver.solve_batch(req, keys=["car"])[0]
    assert 1 == solver.problems
    assert abs(first.first - again.first) < 1e-9
