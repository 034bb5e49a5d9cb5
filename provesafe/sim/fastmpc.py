"""The fast path of MPC (5): the same problem as ``certify.mpc.solve_mpc_cvxpy``, solved much faster.

* ``FastMPC.solve_batch`` (default ``method="ipm"``): every feasible problem of a batch in ONE call of
  the batched interior-point method ``ipm.solve_qcqp`` (the same constraints and objective, from the
  same template rows as the Clarabel form below); an answer is accepted only if the KKT conditions
  hold at the plan itself (``ipm_accept``, tolerance ``KKT_TOL``) and the plan passes the re-check
  in ``claims.horizon_margins``; anything else is re-solved alone by Clarabel (``fallbacks``).
  ``run_lockstep``/``LockstepSolver`` batch the solves of several simulations run side by side.
* ``method="clarabel"``: all IVs of a slot in ONE Clarabel call. The conic matrices of each
  (model, objective shape) are built once, directly from the model's piece decomposition (the same
  data the cvxpy reference is built from): variables (u_0..u_{N-1}, t_0..t_{N-1}) with the rotated
  second-order cones u_k^2 <= t_k; a slot's problem is the block-diagonal stack; only the vectors
  b (state-dependent right-hand sides) and q (objective targets) change between slots, so a cached
  Clarabel solver is updated in place (``solver.update(q=, b=)``). Vehicles whose MPC is infeasible
  are found first by the exact criterion "MPC (5) is feasible iff maximal braking is" (valid for
  monotone models) and left out of the batch; a batch that does not solve cleanly is re-solved
  vehicle by vehicle. Statuses are mapped only by ``certify.status``; every plan is re-checked by
  substituting it into ``claims.horizon_margins``.
* ``largest_first_move``: the largest feasible first move without any solver (monotone models: the
  feasible first moves are [lower, u*], and u feasible iff "u then maximal braking" is), by
  vectorised grid refinement in floats; ``largest_first_move_exact`` by exact bisection on
  ``Fraction`` to a fixed depth (the returned speed is exactly feasible).
"""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any, TypeVar

import clarabel
import numpy as np
import scipy.sparse as sparse
import sympy as sp

from .. import claims
from ..certify.mpc import (
    RECHECK_TOL,
    SOLVER_TOL,
    HorizonModel,
    MPCResult,
    MPCState,
    Objective,
    U,
    recheck_plans,
    rhs_values,
    targets_array,
)
from ..certify.status import Outcome, SolveStatus, classify
from ..vocabulary import SYM
from .ipm import IPMResult, IPMSettings, QCQPBatch, QCQPStructure, kkt_residuals, solve_qcqp

GRID_POINTS = 257
GRID_ROUNDS = 5
EXACT_DEPTH = 40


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
        """gap + LT_k - c0_{k,p}, shape (M, P, N) (as ``certify.mpc.rhs_values``) [m]."""
        lt, c0 = self.lead_travel_c0(vL)
        return np.swapaxes(gap[:, None, None] + lt[:, :, None] - c0, -1, -2)

    def first_margin(self, u: np.ndarray, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """min_k margin of "first move u then maximal braking" [m], shape (M,)."""
        return _stack(self._first(u, vL, gap), u.shape).min(axis=0)

    def plan_margins(self, plans: np.ndarray, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """The N horizon margins of plans (M, N) from claims.horizon_margins [m], shape (M, N)."""
        return _stack(self._margins(*plans.T, vL, gap), vL.shape).T

    def recheck(self, plans: np.ndarray, v: np.ndarray, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """``certify.mpc.recheck_plans`` with the jointly compiled margins: worst signed slack per plan."""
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
    return np.stack([np.broadcast_to(np.asarray(a, dtype=float), shape) for a in values])


@dataclass(eq=False)
class _Template:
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

    def b_many(self, v: np.ndarray, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """Right-hand sides for M vehicles, shape (M, rows)."""
        m = self.model
        N, P, h = m.horizon, m.n_pieces, float(m.h)
        out = np.repeat(self.b_const[None, :], len(v), axis=0)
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


def _template(model: HorizonModel, objective: Objective) -> _Template:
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
    return _Template(model, weights, A, sparse.csc_matrix(np.triu(Pfull)), n_vars, n_nonneg, n_soc,
                     np.array(b), G, Puu, A_u, c1, c2, qidx)


LOOSE_TOL = 1e-8
"""Retry tolerance (Clarabel's default) for a single vehicle whose tight solve ended AlmostSolved."""


def _settings(tol: float = SOLVER_TOL) -> clarabel.DefaultSettings:
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = tol
    s.tol_gap_rel = tol
    s.tol_feas = tol
    s.presolve_enable = False  # keep the structure fixed so that update(q=, b=) is allowed
    return s


@dataclass
class _Batch:
    templates: tuple[_Template, ...]
    solver: Any
    offsets: tuple[int, ...]


_Part = tuple[_Template, list[int], np.ndarray, np.ndarray, np.ndarray]
"""(template, request indices, b rows, q rows, states (v, vL, gap) as a (3, M) array)."""

KKT_TOL = 1e-9
"""Acceptance of an interior-point answer, checked at the plan itself (``ipm_accept``): every constraint
g_i(u) <= KKT_TOL (1 + |rhs|_inf) [m, m/s], |grad f + J'z|_inf <= KKT_TOL (1 + |q|_inf) (objective
scaled to |q|_inf ~ 1), z_i |g_i(u)| <= KKT_TOL for every i, z >= 0."""


def ipm_accept(batch: QCQPBatch, sol: IPMResult, tol: float = KKT_TOL) -> np.ndarray:
    """Per problem: the method converged and the KKT conditions hold at (x, z) to ``tol``."""
    k = kkt_residuals(batch, sol.x, sol.z)
    scale_p = 1.0 + np.abs(batch.rhs).max(axis=1)
    scale_d = 1.0 + np.abs(batch.q).max(axis=1)
    return (sol.converged & np.isfinite(sol.x).all(axis=1) & (k.primal <= tol * scale_p)
            & (k.dual <= tol * scale_d) & (k.complementarity <= tol) & (k.dual_sign >= 0))


class FastMPC:
    """Fast solves of MPC (5); ``solve_batch`` is the per-slot entry point. method: ``ipm`` (batched
    interior point, Clarabel fallback) or ``clarabel`` (one batched Clarabel call)."""

    def __init__(self, cache_size: int = 64, method: str = "ipm", ipm_settings: IPMSettings | None = None) -> None:
        if method not in ("ipm", "clarabel"):
            raise ValueError(f"method={method!r}: expected 'ipm' or 'clarabel'")
        self.method = method
        self.ipm_settings = ipm_settings or IPMSettings()
        self._templates: dict[tuple[Any, ...], _Template] = {}
        self._structures: dict[tuple[Any, ...], QCQPStructure] = {}
        self._compiled: dict[int, CompiledModel] = {}
        self._ids: dict[int, tuple[HorizonModel, int]] = {}
        self._numbers: dict[tuple[Any, ...], int] = {}
        self._batches: OrderedDict[tuple[Any, ...], _Batch] = OrderedDict()
        self._cache_size = cache_size
        self.solves = 0
        self.seconds = 0.0
        self.problems = 0
        self.fallbacks = 0
        self.ipm_calls = 0
        self.ipm_iterations = 0

    def template(self, model: HorizonModel, objective: Objective) -> _Template:
        key = (self._canonical(model), objective.shape_key())
        if key not in self._templates:
            t = _template(model, objective)
            t.compiled = self.compiled(model)
            self._templates[key] = t
        return self._templates[key]

    def _canonical(self, model: HorizonModel) -> int:
        """A small id shared by all models with equal ``model.key`` (the same compiled problem; two
        threads may build equal models at once)."""
        hit = self._ids.get(id(model))
        if hit is None or hit[0] is not model:
            number = self._numbers.setdefault(model.key, len(self._numbers))
            hit = self._ids[id(model)] = (model, number)
        return hit[1]

    def compiled(self, model: HorizonModel) -> CompiledModel:
        number = self._canonical(model)
        if number not in self._compiled:
            self._compiled[number] = CompiledModel.build(model)
        return self._compiled[number]

    def _batch(self, templates: tuple[_Template, ...], q: np.ndarray, b: np.ndarray,
               tol: float = SOLVER_TOL) -> _Batch:
        key = (tol, *(id(t) for t in templates))
        batch = self._batches.get(key)
        if batch is not None:
            self._batches.move_to_end(key)
            batch.solver.update(q=q, b=b)
            return batch
        A = sparse.block_diag([t.A for t in templates], format="csc")
        P = sparse.block_diag([t.P for t in templates], format="csc")
        cones: list[Any] = []
        offsets = [0]
        for t in templates:
            cones.append(clarabel.NonnegativeConeT(t.n_nonneg))
            cones.extend(clarabel.SecondOrderConeT(3) for _ in range(t.n_soc))
            offsets.append(offsets[-1] + t.n_vars)
        solver = clarabel.DefaultSolver(P, q, A, b, cones, _settings(tol))
        batch = _Batch(templates, solver, tuple(offsets))
        self._batches[key] = batch
        if len(self._batches) > self._cache_size:
            self._batches.popitem(last=False)
        return batch

    def solve_batch(self, requests: Sequence[tuple[HorizonModel, Objective, MPCState]]) -> list[MPCResult]:
        """Solve MPC (5) for every (model, objective, state) of the batch.

        method ``ipm``: one batched interior-point call (``ipm.solve_qcqp``) for every feasible
        problem of the same shape, each answer accepted only if it passes ``ipm_accept`` (KKT at the
        plan itself) and the re-substitution into ``claims.horizon_margins``; every other problem is
        solved alone by Clarabel (counted in ``fallbacks``). method ``clarabel``: one Clarabel call.
        """
        start = time.perf_counter()
        results: list[MPCResult | None] = [None] * len(requests)
        parts = self._prepare(requests, results)
        if parts:
            if self.method == "ipm":
                self._solve_ipm(parts, results)
            else:
                self._solve_parts(parts, results, allow_split=True)
        elapsed = time.perf_counter() - start
        self.seconds += elapsed
        self.problems += len(requests)
        out = []
        for r in results:
            assert r is not None
            r.seconds = elapsed / max(len(requests), 1)
            out.append(r)
        return out

    def _prepare(self, requests: Sequence[tuple[HorizonModel, Objective, MPCState]],
                 results: list[MPCResult | None]) -> list[_Part]:
        """Group the requests by (model, objective shape); decide infeasibility by the exact criterion
        (monotone models: MPC (5) is feasible iff maximal braking is); build b and q of the others."""
        groups: dict[tuple[Any, ...], list[int]] = {}
        for i, (model, obj, _st) in enumerate(requests):
            groups.setdefault((self._canonical(model), obj.kind, *obj.shape_key()), []).append(i)
        parts: list[_Part] = []
        for idx in groups.values():
            model, obj, _ = requests[idx[0]]
            v = np.array([requests[i][2].v for i in idx])
            vL = np.array([requests[i][2].vL for i in idx])
            gap = np.array([requests[i][2].gap for i in idx])
            h = float(model.h)
            lo0 = np.maximum(0.0, v + float(model.a_plan) * h)
            hi0 = np.minimum(float(model.v_max), v + float(model.a_max) * h)
            ok = lo0 <= hi0
            if model.monotone:
                ok &= self.compiled(model).first_margin(lo0, vL, gap) >= 0
            for j, i in enumerate(idx):
                if not ok[j]:
                    raw = "empty-speed-range" if lo0[j] > hi0[j] else "braking-plan-infeasible"
                    results[i] = MPCResult(SolveStatus(Outcome.INFEASIBLE, raw, "criterion"))
            keep = [i for j, i in enumerate(idx) if ok[j]]
            if not keep:
                continue
            sel = ok.nonzero()[0]
            vd = np.array([requests[i][1].desired_speed if requests[i][1].desired_speed is not None
                           else float(model.v_max) for i in keep])
            d = np.array([requests[i][1].spacing for i in keep])
            rate = np.array([requests[i][1].split_rate for i in keep])
            t = self.template(model, obj)
            targets = targets_array(model, obj.kind, vL[sel], gap[sel], vd, d, rate)
            parts.append((t, keep, t.b_many(v[sel], vL[sel], gap[sel]), t.q_many(targets),
                          np.stack([v[sel], vL[sel], gap[sel]])))
        return parts

    def _solve_ipm(self, parts: list[_Part], results: list[MPCResult | None]) -> None:
        by_shape: dict[tuple[int, int], list[_Part]] = {}
        for part in parts:
            by_shape.setdefault((part[0].model.horizon, part[0].n_nonneg), []).append(part)
        fallback: list[_Part] = []
        for group in by_shape.values():
            fallback += self._ipm_group(group, results)
        for part in fallback:
            self.fallbacks += 1
            self._solve_parts([part], results, allow_split=False)

    def _ipm_group(self, group: list[_Part], results: list[MPCResult | None]) -> list[_Part]:
        """One ``solve_qcqp`` call for parts of one shape; returns the problems left for Clarabel."""
        t0 = group[0][0]
        N, m = t0.model.horizon, t0.n_nonneg
        counts = [len(keep) for _, keep, *_ in group]
        rep = lambda arr, j: np.repeat(arr[None], counts[j], axis=0)  # noqa: E731
        Q = np.concatenate([rep(t.Q, j) for j, (t, *_) in enumerate(group)])
        q = np.concatenate([qm[:, :N] for _, _, _, qm, _ in group])
        scale = 1.0 + np.abs(q).max(axis=1)  # the optimiser is invariant under positive scaling
        structure = self._structure(t0)
        batch = QCQPBatch(structure, Q / scale[:, None, None], q / scale[:, None],
                          np.concatenate([rep(t.c1, j) for j, (t, *_) in enumerate(group)]),
                          np.concatenate([rep(t.c2, j) for j, (t, *_) in enumerate(group)]),
                          np.concatenate([bm[:, :m] for _, _, bm, _, _ in group]))
        v = np.concatenate([st[0] for *_, st in group])
        off = t0.model.n_pieces * N  # rows P N and P N + 1: -u_0 <= -lo0 and u_0 <= hi0 (``_template``)
        lo0, hi0 = -batch.rhs[:, off], batch.rhs[:, off + 1]
        x0 = np.repeat(np.clip(v, lo0, hi0)[:, None], N, axis=1)
        try:
            sol = solve_qcqp(batch, x0, self.ipm_settings)
        except np.linalg.LinAlgError:  # a singular Newton system: every problem of the group goes to Clarabel
            return list(group)
        self.ipm_calls += 1
        self.ipm_iterations += int(sol.iterations.sum())
        accept = ipm_accept(batch, sol)
        left: list[_Part] = []
        pos = 0
        status = classify("Solved", "ipm")
        for t, keep, bm, qm, st in group:
            plans = sol.x[pos: pos + len(keep)]
            worst = self.compiled(t.model).recheck(plans, st[0], st[1], st[2])
            for j, i in enumerate(keep):
                if accept[pos + j] and worst[j] >= -RECHECK_TOL:
                    results[i] = MPCResult(status, plans[j].copy(), float(plans[j, 0]), float(worst[j]))
                else:
                    left.append((t, [i], bm[j: j + 1], qm[j: j + 1], st[:, j: j + 1]))
            pos += len(keep)
        return left

    def _structure(self, t: _Template) -> QCQPStructure:
        key = (t.A_u.shape, t.A_u.tobytes(), t.qidx.tobytes())
        if key not in self._structures:
            self._structures[key] = QCQPStructure.build(t.A_u, t.qidx)
        return self._structures[key]

    def _solve_parts(self, parts: list[_Part],
                     results: list[MPCResult | None], *, allow_split: bool) -> None:
        templates = tuple(t for t, keep, *_ in parts for _ in keep)
        b = np.concatenate([bm.reshape(-1) for _, _, bm, _, _ in parts])
        q = np.concatenate([qm.reshape(-1) for _, _, _, qm, _ in parts])
        batch = self._batch(templates, q, b)
        sol = batch.solver.solve()
        self.solves += 1
        status = classify(sol.status, "clarabel")
        if not allow_split and status.outcome is Outcome.UNKNOWN:
            batch = self._batch(templates, q, b, LOOSE_TOL)  # one retry at Clarabel's default tolerance
            sol = batch.solver.solve()
            self.solves += 1
            status = classify(sol.status, f"clarabel@{LOOSE_TOL:g}")
        x = np.asarray(sol.x, dtype=float)
        retry: list[_Part] = []
        pos = 0
        for t, keep, bm, qm, st in parts:
            N = t.model.horizon
            if status.feasible:
                plans = np.stack([x[batch.offsets[pos + j]: batch.offsets[pos + j] + N] for j in range(len(keep))])
                worst = recheck_plans(t.model, plans, st[0], st[1], st[2])
            for j, i in enumerate(keep):
                if status.feasible and worst[j] >= -RECHECK_TOL:
                    results[i] = MPCResult(status, plans[j], float(plans[j, 0]), float(worst[j]))
                elif allow_split:
                    retry.append((t, [i], bm[j: j + 1], qm[j: j + 1], st[:, j: j + 1]))
                elif status.feasible:
                    results[i] = MPCResult(SolveStatus(Outcome.UNKNOWN, f"recheck-failed({worst[j]:.3g})",
                                                       status.solver), plans[j], float(plans[j, 0]),
                                           float(worst[j]))
                else:
                    results[i] = MPCResult(status)
            pos += len(keep)
        if len(parts) == 1 and len(parts[0][1]) == 1:
            allow_split = False
        for part in retry:
            self._solve_parts([part], results, allow_split=False)


# --- lockstep batching of several simulations ---------------------------------------------------
class LockstepSolver:
    """A ``FastMPC`` shared by simulations running in threads (``run_lockstep``): each thread's
    ``solve_batch`` waits until every live participant has submitted its slot's requests (or
    finished), then ONE inner ``solve_batch`` covers them all. Requests are concatenated in
    participant order, so the composition of every joint batch, hence every result, is deterministic."""

    def __init__(self, inner: FastMPC, participants: int) -> None:
        self.inner = inner
        self._alive = participants
        self._cv = threading.Condition()
        self._pending: dict[int, Sequence[tuple[HorizonModel, Objective, MPCState]]] = {}
        self._results: dict[int, list[MPCResult]] = {}
        self._error: BaseException | None = None
        self._round = 0
        self._local = threading.local()
        self.rounds = 0

    @property
    def seconds(self) -> float:
        return self.inner.seconds

    def join(self, participant: int) -> None:
        """Bind the calling thread to participant number *participant*."""
        self._local.index = participant

    def solve_batch(self, requests: Sequence[tuple[HorizonModel, Objective, MPCState]]) -> list[MPCResult]:
        me = self._local.index
        with self._cv:
            self._pending[me] = requests
            my_round = self._round
            self._maybe_solve()
            while self._round == my_round and self._error is None:
                self._cv.wait()
            if self._error is not None:
                raise RuntimeError("lockstep solve failed in another participant") from self._error
            return self._results.pop(me)

    def leave(self) -> None:
        """The calling participant has finished its simulation."""
        with self._cv:
            self._alive -= 1
            self._maybe_solve()

    def _maybe_solve(self) -> None:
        if not self._pending or len(self._pending) < self._alive:
            return
        order = sorted(self._pending)
        flat = [r for k in order for r in self._pending[k]]
        try:
            out = self.inner.solve_batch(flat)
        except BaseException as exc:  # propagate to every waiting participant
            self._error = exc
            self._cv.notify_all()
            raise
        pos = 0
        for k in order:
            n = len(self._pending[k])
            self._results[k] = out[pos: pos + n]
            pos += n
        self._pending.clear()
        self._round += 1
        self.rounds += 1
        self._cv.notify_all()


T = TypeVar("T")


def run_lockstep(jobs: Sequence[Callable[[LockstepSolver], T]], inner: FastMPC | None = None) -> list[T]:
    """Run jobs (each ``job(solver) -> result``, e.g. one simulation with ``solver=solver``) in threads
    whose MPC solves are batched together by one ``LockstepSolver``; results in job order."""
    solver = LockstepSolver(inner or FastMPC(), len(jobs))
    results: list[Any] = [None] * len(jobs)
    errors: list[BaseException] = []

    def work(k: int) -> None:
        solver.join(k)
        try:
            results[k] = jobs[k](solver)
        except BaseException as exc:
            errors.append(exc)
        finally:
            solver.leave()

    threads = [threading.Thread(target=work, args=(k,), name=f"lockstep-{k}") for k in range(len(jobs))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    if errors:
        raise errors[0]
    return results


# --- solver-free first moves ---------------------------------------------------------------------
def largest_true(pred: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, hi: np.ndarray, *,
                 points: int = GRID_POINTS, rounds: int = GRID_ROUNDS) -> np.ndarray:
    """Per row, the largest u in [lo, hi] found with pred(u) true, for a pred monotone (true, then false).

    pred maps an array of shape (M, K) to booleans of that shape; rows whose pred(lo) is false give
    NaN. The answer is the lower end of the final bracket, so pred is true there (as evaluated).
    """
    lo = np.asarray(lo, dtype=float).copy()
    hi = np.asarray(hi, dtype=float).copy()
    ends = pred(np.stack([lo, hi], axis=1))
    out = np.where(ends[:, 1], hi, np.nan)
    active = ends[:, 0] & ~ends[:, 1]
    frac = np.linspace(0.0, 1.0, points)
    a, b = lo[active], hi[active]
    for _ in range(rounds):
        if a.size == 0:
            break
        grid = a[:, None] + (b - a)[:, None] * frac[None, :]
        ok = pred_rows(pred, grid, active)
        ok[:, 0] = True
        last = points - 1 - np.argmax(ok[:, ::-1], axis=1)  # last true index (monotone)
        last = np.minimum(last, points - 2)
        rows = np.arange(grid.shape[0])
        a, b = grid[rows, last], grid[rows, last + 1]
    out[active] = a
    return out


def pred_rows(pred: Callable[[np.ndarray], np.ndarray], grid: np.ndarray, active: np.ndarray) -> np.ndarray:
    """Apply a row-aligned predicate to the active rows only (``pred`` sees full-height arrays)."""
    full = np.full((active.shape[0], grid.shape[1]), np.nan)
    full[active] = grid
    res = pred(np.where(np.isnan(full), 0.0, full))
    return np.asarray(res[active], dtype=bool)


def largest_true_exact(pred: Callable[[Fraction], bool], lo: Fraction, hi: Fraction, *,
                       depth: int = EXACT_DEPTH) -> Fraction | None:
    """The largest u found by exact bisection with pred(u) true (pred monotone); None if pred(lo) fails."""
    if not pred(lo):
        return None
    if pred(hi):
        return hi
    a, b = lo, hi
    for _ in range(depth):
        mid = (a + b) / 2
        if pred(mid):
            a = mid
        else:
            b = mid
    return a


def largest_first_move(model: HorizonModel, v: np.ndarray, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
    """u* per vehicle: the largest feasible first move of MPC (5) (NaN: infeasible); floats, no solver."""
    if not model.monotone:
        raise ValueError(f"rule {model.rule_key}: the distance is not monotone in the own speed; use the solver")
    v, vL, gap = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (v, vL, gap))
    h = float(model.h)
    lo = np.maximum(0.0, v + float(model.a_plan) * h)
    hi = np.minimum(float(model.v_max), v + float(model.a_max) * h)
    empty = lo > hi
    hi = np.where(empty, lo, hi)

    lt = model.lead_travel_values(vL[:, None])
    c0 = model.c0(vL[:, None])
    g = gap[:, None]

    def ok(u: np.ndarray) -> np.ndarray:
        return np.asarray(model.first_move_margin_pre(u, g, lt, c0) >= 0)

    out = largest_true(ok, lo, hi)
    return np.where(empty, np.nan, out)


def largest_first_move_exact(model: HorizonModel, v: Fraction, vL: Fraction, gap: Fraction) -> Fraction | None:
    """u*: the largest first move found exactly feasible (exact bisection); None: MPC (5) infeasible."""
    if not model.monotone:
        raise ValueError(f"rule {model.rule_key}: the distance is not monotone in the own speed; use the solver")
    lo, hi = model.bounds0(Fraction(v))
    if lo > hi:
        return None

    def ok(u: Fraction) -> bool:
        return model.first_move_margin_exact(u, vL, gap) >= 0

    # the float answer as a starting point, accepted only if exactly feasible
    guess = largest_first_move(model, np.array([float(v)]), np.array([float(vL)]), np.array([float(gap)]))[0]
    if not np.isnan(guess):
        cand = hi if float(guess) >= float(hi) else max(lo, min(hi, Fraction(float(guess))))
        if ok(cand):
            return cand
    return largest_true_exact(ok, lo, hi)


__all__ = [
    "KKT_TOL",
    "CompiledModel",
    "FastMPC",
    "LockstepSolver",
    "ipm_accept",
    "largest_first_move",
    "largest_first_move_exact",
    "largest_true",
    "largest_true_exact",
    "run_lockstep",
]
