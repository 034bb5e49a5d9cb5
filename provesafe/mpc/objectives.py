"""Objectives of Table I for MPC (5): follow, join/maintain, split (see ``mpc.model``).

Every objective is ``sum_k w_k (s_k - r_k)^2`` with s_k = x_{t+kh} - x_t the own travel; only the targets r_k
depend on the state (``objective_targets``). Table I's sign reading is ``TABLE1_READING``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .model import HorizonModel, MPCState

OBJECTIVES = ("follow", "join", "maintain", "split")
TABLE1_READING = ("Table I writes (x_{t+kh} - x^Lead_{t+kh} - d)^2, minimised by a follower d metres AHEAD of its "
                  "leader; implemented: (x^Lead_{t+kh} - x_{t+kh} - d)^2, the gap tending to d (evident intent).")


@dataclass(frozen=True)
class Objective:
    """A Table I objective: ``kind`` and its constants (alpha: discount per slot; spacing d [m];
    split_rate: growth of the split target spacing [m/s]; desired_speed for ``follow`` [m/s])."""

    kind: str = "follow"
    alpha: float = 0.1
    spacing: float = 2.5
    split_rate: float = 1.0
    desired_speed: float | None = None

    def weights(self, horizon: int) -> np.ndarray:
        """w_k for k = 1..N-1 (the k = 0 term is constant)."""
        k = np.arange(1, horizon, dtype=float)
        return np.ones_like(k) if self.kind == "follow" else np.exp(-self.alpha * k)

    def shape_key(self) -> tuple[Any, ...]:
        return (self.kind == "follow", 0.0 if self.kind == "follow" else self.alpha)



def objective_targets(model: HorizonModel, objective: Objective, state: MPCState) -> np.ndarray:
    """r_k, k = 1..N-1: the own travel x_{t+kh} - x_t each objective term aims at [m]."""
    vd = objective.desired_speed if objective.desired_speed is not None else float(model.v_max)
    return targets_array(model, objective.kind, np.array([state.vL]), np.array([state.gap]), np.array([vd]),
                         np.array([objective.spacing]), np.array([objective.split_rate]))[0]


def targets_array(model: HorizonModel, kind: str, vL: np.ndarray, gap: np.ndarray, desired: np.ndarray,
                  spacing: np.ndarray, split_rate: np.ndarray) -> np.ndarray:
    """Vectorised ``objective_targets`` for vehicles sharing one objective kind: shape (M, N-1) [m]."""
    N, h = model.horizon, float(model.h)
    k = np.arange(1, N, dtype=float)[None, :]
    if kind == "follow":
        return k * h * desired[:, None]
    lead = model.lead_travel_values(vL)[:, : N - 1]  # x^Lead_{t+kh} - x^Lead_t for k = 1..N-1
    d = spacing[:, None] + (k * h * split_rate[:, None] if kind == "split" else 0.0)
    return gap[:, None] + lead - d
