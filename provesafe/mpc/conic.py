"""The conic form of one vehicle's MPC (5), built once per (model, objective shape) from the model's piece
decomposition (the same data the cvxpy reference is built from): A z + s = b, s in the cones, objective
z'Pz/2 + q'z; only b (the state) and q (the objective's targets) change between slots."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sparse
import sympy as sp

from .. import claims
from ..vocabulary import SYM
from .model import HorizonModel, U, rhs_values
from .objectives import Objective


@dataclass(eq=False)
class CompiledModel:
    """The claims expressions of one ``HorizonModel`` compiled jointly (``sympy.lambdify`` with common
    subexpressions shared) for batches of vehicles: the same expressions as the model's own evaluators
    (``lead_travel_values``, ``c0``, ``first_move_margin``, ``plan_margins``), one call instead of one per
    expression. Checked against them in tests/sim/test_fastmpc.py."""

    model: HorizonModel
    _state: Callable[..., Any]
    _first: Callable[..., Any]
    _margins: Callable[..., Any]

    @classmethod
    def build(cls, model: HorizonModel) -> CompiledModel:
        vL, gap, u = SYM["vL"], SYM["gap"], claims.u
        mods = [{"Max": np.maximum, "Min": np.minimum}, "numpy"]
        c0s = [p.c0 for row in model.pieces for p in row]
        state = sp.lambdify([vL], [*model.lead_travel, *c0s], modules=mods, cse=True)
        first = sp.lambdify([u, vL, gap], list(model.first_move_margins), modules=mods, cse=True)
        plan = list(U[: model.horizon])
        margins = sp.lambdify([*plan, vL, gap], list(model.margins), modules=mods, cse=True)
        return cls(model, state, first, margins)

    def lead_travel_c0(self, vL: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """LT_k(vL) (M, N) and c0_{k,p}(vL) (M, N, P) [m] for vL of shape (M,)."""
        N, P = self.model.horizon, self.model.n_pieces
        out = _stack(self._state(vL), vL.shape)
        return out[:N].T, out[N:].T.reshape(len(vL), N, P)

    def rhs(self, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """gap + LT_k - c0_{k,p}, shape (M, P, N) (as ``model.rhs_values``) [m]."""
        lt, c0 = self.lead_travel_c0(vL)
        return np.swapaxes(gap[:, None, None] + lt[:, :, None] - c0, -1, -2)

    def first_margin(self, u: np.ndarray, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """min_k margin of "first move u then maximal braking" [m], shape (M,)."""
        return _stack(self._first(u, vL, gap), u.shape).min(axis=0)

    def plan_margins(self, plans: np.ndarray, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """The N horizon margins of plans (M, N) from claims.horizon_margins [m], shape (M, N)."""
        return _stack(self._margins(*plans.T, vL, gap), vL.shape).T

    def recheck(self, plans: np.ndarray, v: np.ndarray, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """``recheck.recheck_plans`` with the jointly compiled margins: worst signed slack per plan."""
        m = self.model
        h = float(m.h)
        lo0 = np.maximum(0.0, v + float(m.a_plan) * h)
        hi0 = np.minimum(float(m.v_max), v + float(m.a_max) * h)
        worst = np.minimum(plans[:, 0] - lo0, hi0 - plans[:, 0])
        worst = np.minimum(worst, plans.min(axis=1))
        worst = np.minimum(worst, float(m.v_max) - plans.max(axis=1))
        if m.horizon > 1:
            dv = np.diff(plans, axis=1)
            worst = np.minimum(worst, (dv - float(m.a_plan) * h).min(axis=1))
            worst = np.minimum(worst, (float(m.a_max) * h - dv).min(axis=1))
        return np.minimum(worst, self.plan_margins(plans, vL, gap).min(axis=1))


def _stack(values: Sequence[Any], shape: tuple[int, ...]) -> np.ndarray:
    out = np.empty((len(values), *shape))
    for i, a in enumerate(values):
        out[i] = a  # broadcasts scalars and arrays alike
    return out


@dataclass(eq=False)
class Template:
    """The conic form of one vehicle's MPC (5): A z + s = b, s in cones; objective z'Pz/2 + q'z."""

    model: HorizonModel
    weights: np.ndarray
    A: sparse.csc_matrix
    P: sparse.csc_matrix
    n_vars: int
    n_nonneg: int
    n_soc: int
    b_const: np.ndarray
    G: np.ndarray  # q_u = G @ r (objective: sum w_k (S u - r)_k^2 -> q = -2 S' W r)
    Q: np.ndarray  # the full (symmetric) u-block of P, for the interior-point path
    A_u: np.ndarray  # the nonnegative-cone rows restricted to u: A_u u + c1 u_k(i) + c2 u_k(i)^2 <= b
    c1: np.ndarray
    c2: np.ndarray
    qidx: np.ndarray
    compiled: CompiledModel | None = None
    key: tuple[Any, ...] = ()
    """(model number, objective shape): the template's content key in its ``FastMPC``."""

    def b_many(self, v: np.ndarray, vL: np.ndarray, gap: np.ndarray, rhs: np.ndarray | None = None) -> np.ndarray:
        """Right-hand sides for M vehicles, shape (M, rows) (rhs: gap + LT_k - c0_{k,p} if already computed)."""
        m = self.model
        N, P, h = m.horizon, m.n_pieces, float(m.h)
        out = np.repeat(self.b_const[None, :], len(v), axis=0)
        if rhs is None:
            rhs = rhs_values(m, vL, gap) if self.compiled is None else self.compiled.rhs(vL, gap)
        out[:, : P * N] = rhs.reshape(len(v), P * N)
        out[:, P * N] = -np.maximum(0.0, v + float(m.a_plan) * h)
        out[:, P * N + 1] = np.minimum(float(m.v_max), v + float(m.a_max) * h)
        return out

    def q_many(self, targets: np.ndarray) -> np.ndarray:
        """Linear objective terms for M vehicles from their targets (M, N-1)."""
        out = np.zeros((targets.shape[0], self.n_vars))
        if self.model.horizon > 1:
            out[:, : self.model.horizon] = (targets / float(self.model.h)) @ self.G.T
        return out


def conic_template(model: HorizonModel, objective: Objective) -> Template:
    N, P, h = model.horizon, model.n_pieces, float(model.h)
    has_t = any(p.c2 > 0 for row in model.pieces for p in row)
    n_vars = 2 * N if has_t else N
    rows: list[np.ndarray] = []
    b: list[float] = []
    for p in range(P):
        for k in range(N):
            r = np.zeros(n_vars)
            r[: k + 1] = h
            r[k] += model.pieces[k][p].c1
            if has_t:
                r[N + k] = model.pieces[k][p].c2
            rows.append(r)
            b.append(0.0)  # state-dependent
    e = np.eye(n_vars)
    rows += [-e[0], e[0]]
    b += [0.0, 0.0]  # -lo0, hi0: state-dependent
    for k in range(1, N):
        rows += [-e[k], e[k], e[k - 1] - e[k], e[k] - e[k - 1]]
        b += [0.0, float(model.v_max), -float(model.a_plan) * h, float(model.a_max) * h]
    n_nonneg = len(rows)
    n_soc = 0
    if has_t:
        for k in range(N):  # (t+1, t-1, 2u) in SOC3  <=>  u^2 <= t
            rows += [-e[N + k], -e[N + k], -2 * e[k]]
            b += [1.0, -1.0, 0.0]
            n_soc += 1
    A = sparse.csc_matrix(np.array(rows))
    weights = objective.weights(N)
    S = np.zeros((max(N - 1, 0), N))
    for k in range(1, N):
        S[k - 1, :k] = 1.0  # the objective is scaled by 1/h^2 (same optimiser, better conditioned)
    W = np.diag(weights) if N > 1 else np.zeros((0, 0))
    Puu = 2 * S.T @ W @ S if N > 1 else np.zeros((N, N))
    Pfull = np.zeros((n_vars, n_vars))
    Pfull[:N, :N] = Puu
    G = -2 * S.T @ W if N > 1 else np.zeros((N, 0))
    dense = np.array(rows[:n_nonneg])
    c2 = dense[:, N:].sum(axis=1) if has_t else np.zeros(n_nonneg)
    qidx = np.zeros(n_nonneg, dtype=int)
    qidx[: P * N] = np.tile(np.arange(N), P)
    c1 = np.zeros(n_nonneg)
    c1[: P * N] = [model.pieces[k][p].c1 for p in range(P) for k in range(N)]
    A_u = dense[:, :N].copy()
    A_u[np.arange(n_nonneg), qidx] -= c1
    return Template(model, weights, A, sparse.csc_matrix(np.triu(Pfull)), n_vars, n_nonneg, n_soc,
                     np.array(b), G, Puu, A_u, c1, c2, qidx)
