"""MPC (15): the convex (longitudinal, single-lane) part of the lane-change MPC."""

from __future__ import annotations

import time
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from .. import claims
from ..compile import to_fraction
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from .model import SOLVER_TOL, HorizonModel, MPCState, Piece, _pieces_of, _subs, build_model, rhs_values
from .objectives import Objective, objective_targets
from .recheck import RECHECK_TOL, MPCResult, _finish
from .reference import _cvxpy_constraints
from .status import Outcome, SolveStatus, classify, solve_quietly


@dataclass(frozen=True, eq=False)
class LaneChangeModel:
    """The part of MPC (15) that is a convex program in the own speeds u_0..u_{N-1} along the lane [m/s].

    MPC (15) adds to MPC (5)'s speed bounds two families of horizon constraints: following c^j (the vehicle
    of C+_I1 chosen by (15)), ``cj`` -- an MPC (5) ``HorizonModel`` for the rule row the caller names (the
    simulator uses condition (i)'s distance D0 with the lane-change a_min, ``claims.lane_change.cj_protocol``),
    so its constraints are exactly MPC (5)'s; and keeping behind c^l with x_t(c^l) held fixed over the horizon,
    as printed: ``x_t(c^l) - x_{t+(k+1)h} >= d_s(u_k, a_min)``, i.e. ``h sum_{j<=k} u_j + d_s(u_k) <= gap_l``
    with d_s the protocol's ``ds`` distance (``cl_pieces``: its convex quadratic pieces in u).

    The unicycle part is *not* in the convex program: eq. (1)'s lateral motion y' = v sin(theta) and the
    angular velocity omega enter MPC (15) through sin/cos of the heading, which is not convex. The paper builds
    the angular-velocity region from the velocity region; here the speed u_k is decided first by this convex
    program (the objective J of (15) involves only y and theta, so the speed is chosen like the single-lane
    objectives: ``objective``), and the heading/steering profile is then chosen inside the admissible angular
    region by the simulator (``sim.multilane``, step 5 of its docstring). The speed along the lane is
    u_k cos(theta) <= u_k, so the constraints on u_k bound the longitudinal travel from above (the safe side).
    """

    cj: HorizonModel
    cl_pieces: tuple[Piece, ...]
    a_cl: Fraction


def build_lane_change_model(protocol: Protocol, interp: Interpretation | None, params: Params, horizon: int,
                            cj_rule_key: str, cls: str = "iv") -> LaneChangeModel:
    """MPC (15)'s convex part for the c^j rule row *cj_rule_key* (see ``LaneChangeModel``)."""
    interp = interp or Interpretation()
    cj = build_model(protocol, cj_rule_key, interp, params, horizon, cls)
    a_sym = claims.rule_braking(protocol, cj_rule_key)
    ds = _subs(protocol.call("ds", interp, v=claims.u, a=a_sym), params.subs(cls))
    return LaneChangeModel(cj, _pieces_of(ds, claims.u, "ds (MPC (15), c^l)"), to_fraction(params.subs(cls)[a_sym]))


def solve_lane_change_cvxpy(lc: LaneChangeModel, objective: Objective, state: MPCState, gap_l: float) -> MPCResult:
    """MPC (15)'s convex part solved by cvxpy + Clarabel: MPC (5) to c^j (``state``) plus the c^l constraints
    with gap_l = x_t(c^l) - x_t [m]. The plan is re-checked against c^j's margins and the c^l constraints."""
    import cvxpy as cp

    model = lc.cj
    N, h = model.horizon, float(model.h)
    lo0, hi0 = model.bounds0(state.v)
    if lo0 > hi0:
        return MPCResult(SolveStatus(Outcome.INFEASIBLE, "empty-speed-range", "bounds"), seconds=0.0)
    u, cons, params = _cvxpy_constraints(model)
    params["lo0"].value, params["hi0"].value = lo0, hi0
    for p, row in enumerate(rhs_values(model, state.vL, state.gap)):
        params[f"rhs{p}"].value = row
    cum = cp.cumsum(u) * h
    for piece in lc.cl_pieces:
        c0 = float(piece.c0)
        quad = piece.c2 * cp.square(u) if piece.c2 > 0 else 0
        cons.append(cum + quad + piece.c1 * u + c0 <= gap_l)
    targets = objective_targets(model, objective, state)
    weights = objective.weights(N)
    obj = (cp.sum(cp.multiply(weights, cp.square(cp.hstack([cp.sum(u[:k]) for k in range(1, N)])
                                                 - targets / h))) if N > 1 else cp.Constant(0))
    start = time.perf_counter()
    prob = cp.Problem(cp.Minimize(obj), cons)
    try:
        solve_quietly(prob, solver=cp.CLARABEL, tol_gap_abs=SOLVER_TOL, tol_gap_rel=SOLVER_TOL, tol_feas=SOLVER_TOL)
        status = classify(prob.status, "cvxpy/clarabel")
    except cp.error.SolverError as exc:
        status = SolveStatus(Outcome.UNKNOWN, f"solver-error: {exc}", "cvxpy/clarabel")
    plan = None if u.value is None else np.asarray(u.value, dtype=float)
    res = _finish(model, status, plan, state, time.perf_counter() - start)
    if res.feasible and res.plan is not None:
        cum_v = np.cumsum(res.plan) * h
        slack = min(float(np.min(gap_l - cum_v - (p.c2 * res.plan**2 + p.c1 * res.plan + float(p.c0))))
                    for p in lc.cl_pieces)
        if slack < -RECHECK_TOL:
            return MPCResult(SolveStatus(Outcome.UNKNOWN, f"recheck-failed-cl({slack:.3g})", status.solver),
                             res.plan, res.first, slack, res.seconds)
    return res
