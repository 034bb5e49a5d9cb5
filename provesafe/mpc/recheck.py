"""The answer of one MPC (5) solve and its re-check: every plan is substituted into every constraint."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .model import HorizonModel, MPCState
from .status import Outcome, SolveStatus


@dataclass
class MPCResult:
    """The answer of one MPC solve: classified status, the plan (speeds u_0..u_{N-1} [m/s]) and its
    first move, the worst re-checked horizon margin [m] (None if not re-checked) and solve time [s]."""

    status: SolveStatus
    plan: np.ndarray | None = None
    first: float | None = None
    recheck: float | None = None
    seconds: float = 0.0

    @property
    def feasible(self) -> bool:
        return self.status.feasible and self.plan is not None


RECHECK_TOL = 1e-7
"""Float re-check tolerance [m or m/s] for a solver's plan in float mode."""


def recheck_plan(model: HorizonModel, plan: np.ndarray, state: MPCState, tol: float = RECHECK_TOL) -> float:
    """Substitute a plan into every constraint of MPC (5); returns the worst signed slack (>= -tol passes)."""
    h = float(model.h)
    lo0, hi0 = model.bounds0(state.v)
    dv = np.diff(np.concatenate([[plan[0]], plan]))[1:]
    slack = [plan[0] - lo0, hi0 - plan[0], float(np.min(plan)), float(model.v_max) - float(np.max(plan)),
             float(np.min(dv - float(model.a_plan) * h)) if len(dv) else math.inf,
             float(np.min(float(model.a_max) * h - dv)) if len(dv) else math.inf,
             float(np.min(model.plan_margins(plan, state.vL, state.gap)))]
    return float(min(slack))


def recheck_plans(model: HorizonModel, plans: np.ndarray, v: np.ndarray, vL: np.ndarray,
                  gap: np.ndarray) -> np.ndarray:
    """Vectorised ``recheck_plan``: plans (M, N) -> worst signed slack per plan."""
    h = float(model.h)
    lo0 = np.maximum(0.0, v + float(model.a_plan) * h)
    hi0 = np.minimum(float(model.v_max), v + float(model.a_max) * h)
    worst = np.minimum(plans[:, 0] - lo0, hi0 - plans[:, 0])
    worst = np.minimum(worst, plans.min(axis=1))
    worst = np.minimum(worst, float(model.v_max) - plans.max(axis=1))
    if model.horizon > 1:
        dv = np.diff(plans, axis=1)
        worst = np.minimum(worst, (dv - float(model.a_plan) * h).min(axis=1))
        worst = np.minimum(worst, (float(model.a_max) * h - dv).min(axis=1))
    return np.minimum(worst, model.plan_margins(plans, vL, gap).min(axis=1))


def _finish(model: HorizonModel, status: SolveStatus, plan: np.ndarray | None, state: MPCState,
            seconds: float) -> MPCResult:
    if not status.feasible or plan is None:
        return MPCResult(status, None, None, None, seconds)
    worst = recheck_plan(model, plan, state)
    if worst < -RECHECK_TOL:
        return MPCResult(SolveStatus(Outcome.UNKNOWN, f"recheck-failed({worst:.3g})", status.solver), plan,
                         float(plan[0]), worst, seconds)
    return MPCResult(status, plan, float(plan[0]), worst, seconds)
