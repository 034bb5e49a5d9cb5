"""The MPC layer beneath every engine: MPC (5) and the convex part of MPC (15), compiled from the claims.

* ``model``: ``HorizonModel`` -- one rule row of the protocol compiled for a horizon N (the piece decomposition
  of the horizon constraints, checked against ``claims.horizon_margins`` when it is built);
* ``objectives``: Table I; ``recheck``: the answer record and the re-check of every plan;
* ``reference``: the per-vehicle cvxpy + Clarabel reference; ``status``: the one map of solver statuses;
* ``fast`` (+ ``ipm``): the batched fast path (warm active set, batched interior point, Clarabel fallback);
  ``lockstep``: several simulations sharing one batched solver; ``search``: solver-free largest first moves;
* ``lanechange``: MPC (15)'s longitudinal part.

The engines (prove, certify, sim, hunt) import this package; it imports only the model layer (claims, protocol,
params, compile, ball).
"""

from __future__ import annotations

from .fast import KKT_TOL, CompiledModel, FastMPC, ipm_accept
from .ipm import IPMSettings
from .lanechange import LaneChangeModel, build_lane_change_model, solve_lane_change_cvxpy
from .lockstep import LockstepSolver, run_lockstep
from .model import SOLVER_TOL, HorizonModel, MPCState, Piece, U, braking_feasible_float, build_model, rhs_values
from .objectives import OBJECTIVES, TABLE1_READING, Objective, objective_targets, targets_array
from .recheck import RECHECK_TOL, MPCResult, recheck_plan, recheck_plans
from .reference import solve_feasibility_cvxpy, solve_mpc_cvxpy
from .search import (
    EXACT_DEPTH,
    GRID_POINTS,
    GRID_ROUNDS,
    largest_first_move,
    largest_first_move_exact,
    largest_true,
    largest_true_exact,
    pred_rows,
)
from .status import Outcome, SolveStatus, classify

__all__ = [
    "EXACT_DEPTH",
    "GRID_POINTS",
    "GRID_ROUNDS",
    "KKT_TOL",
    "OBJECTIVES",
    "RECHECK_TOL",
    "SOLVER_TOL",
    "TABLE1_READING",
    "CompiledModel",
    "FastMPC",
    "HorizonModel",
    "IPMSettings",
    "LaneChangeModel",
    "LockstepSolver",
    "MPCResult",
    "MPCState",
    "Objective",
    "Outcome",
    "Piece",
    "SolveStatus",
    "U",
    "braking_feasible_float",
    "build_lane_change_model",
    "build_model",
    "classify",
    "ipm_accept",
    "largest_first_move",
    "largest_first_move_exact",
    "largest_true",
    "largest_true_exact",
    "objective_targets",
    "pred_rows",
    "recheck_plan",
    "recheck_plans",
    "rhs_values",
    "run_lockstep",
    "solve_feasibility_cvxpy",
    "solve_lane_change_cvxpy",
    "solve_mpc_cvxpy",
    "targets_array",
]
