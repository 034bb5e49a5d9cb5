"""The per-vehicle reference: MPC (5) as a DPP cvxpy problem solved by Clarabel (statuses mapped by
``mpc.status``; plans re-checked by ``mpc.recheck``)."""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from .model import SOLVER_TOL, HorizonModel, MPCState, rhs_values
from .objectives import Objective, objective_targets
from .recheck import MPCResult, _finish
from .status import Outcome, SolveStatus, classify, solve_quietly


@dataclass
class CvxpyMPC:
    """MPC (5) as a DPP cvxpy problem (compiled once per model and objective shape)."""

    model: HorizonModel
    objective_key: tuple[Any, ...]
    problem: Any
    u: Any
    params: dict[str, Any]


@functools.lru_cache(maxsize=128)
def _cvxpy_problem(model: HorizonModel, objective_key: tuple[Any, ...], weights: tuple[float, ...]) -> CvxpyMPC:
    import cvxpy as cp

    N = model.horizon
    u, cons, params = _cvxpy_constraints(model)
    target = cp.Parameter(max(N - 1, 1), name="target")
    if N > 1:
        travel = cp.hstack([cp.sum(u[:k]) for k in range(1, N)])  # objective scaled by 1/h^2 (same optimiser)
        obj = cp.sum(cp.multiply(np.array(weights), cp.square(travel - target)))
    else:
        obj = cp.Constant(0)
    problem = cp.Problem(cp.Minimize(obj), cons)
    return CvxpyMPC(model, objective_key, problem, u, {"target": target, **params})


@functools.lru_cache(maxsize=128)
def _cvxpy_feasibility(model: HorizonModel) -> CvxpyMPC:
    """MPC (5)'s constraints with a zero objective: a pure feasibility problem (DPP, compiled once)."""
    import cvxpy as cp

    u, cons, params = _cvxpy_constraints(model)
    return CvxpyMPC(model, ("feasibility",), cp.Problem(cp.Minimize(cp.Constant(0)), cons), u, params)


def _cvxpy_constraints(model: HorizonModel) -> tuple[Any, list[Any], dict[str, Any]]:
    """The decision speeds and the constraints of MPC (5) with the state as cvxpy Parameters."""
    import cvxpy as cp

    N, h = model.horizon, float(model.h)
    P = model.n_pieces
    u = cp.Variable(N, name="u")
    lo0 = cp.Parameter(name="lo0")
    hi0 = cp.Parameter(name="hi0")
    rhs = [cp.Parameter(N, name=f"rhs{p}") for p in range(P)]  # gap + LT_k - c0_{k,p}
    cum = cp.cumsum(u) * h
    cons = [u[0] >= lo0, u[0] <= hi0, u >= 0, u <= float(model.v_max)]
    if N > 1:
        du = u[1:] - u[:-1]
        cons += [du >= float(model.a_plan) * h, du <= float(model.a_max) * h]
    for p in range(P):
        c2 = np.array([model.pieces[k][p].c2 for k in range(N)])
        c1 = np.array([model.pieces[k][p].c1 for k in range(N)])
        quad = cp.multiply(c2, cp.square(u)) if np.any(c2 > 0) else 0
        cons.append(cum + quad + cp.multiply(c1, u) <= rhs[p])
    return u, cons, {"lo0": lo0, "hi0": hi0, **{f"rhs{p}": r for p, r in enumerate(rhs)}}


def solve_mpc_cvxpy(model: HorizonModel, objective: Objective, state: MPCState) -> MPCResult:
    """The per-vehicle reference: MPC (5) solved by cvxpy + Clarabel, plan re-checked in floats."""
    weights = tuple(float(w) for w in objective.weights(model.horizon))
    prob = _cvxpy_problem(model, objective.shape_key(), weights)
    targets = objective_targets(model, objective, state)
    return _solve_prepared(prob, model, state, targets / float(model.h) if len(targets) else np.zeros(1))


def _solve_prepared(prob: Any, model: HorizonModel, state: MPCState, target: np.ndarray | None) -> MPCResult:
    """Set the DPP parameters of *prob* for *state* (and the objective *target*, if any), solve with
    Clarabel, map the status (``status.classify``) and re-check the plan."""
    import cvxpy as cp

    lo0, hi0 = model.bounds0(state.v)
    start = time.perf_counter()
    if lo0 > hi0:
        return MPCResult(SolveStatus(Outcome.INFEASIBLE, "empty-speed-range", "bounds"), seconds=0.0)
    prob.params["lo0"].value = lo0
    prob.params["hi0"].value = hi0
    for p, row in enumerate(rhs_values(model, state.vL, state.gap)):
        prob.params[f"rhs{p}"].value = row
    if target is not None:
        prob.params["target"].value = target
    try:
        solve_quietly(prob.problem, solver=cp.CLARABEL, tol_gap_abs=SOLVER_TOL, tol_gap_rel=SOLVER_TOL,
                      tol_feas=SOLVER_TOL)
        status = classify(prob.problem.status, "cvxpy/clarabel")
    except cp.error.SolverError as exc:
        status = SolveStatus(Outcome.UNKNOWN, f"solver-error: {exc}", "cvxpy/clarabel")
    plan = None if prob.u.value is None else np.asarray(prob.u.value, dtype=float)
    return _finish(model, status, plan, state, time.perf_counter() - start)


def solve_feasibility_cvxpy(model: HorizonModel, state: MPCState) -> MPCResult:
    """MPC (5) as a pure feasibility problem (zero objective) solved by cvxpy + Clarabel, plan re-checked in
    floats; the status goes through ``status.classify`` like every other solve."""

    return _solve_prepared(_cvxpy_feasibility(model), model, state, None)
