"""The fast path of MPC (5): the same problem as ``certify.mpc.solve_mpc_cvxpy``, solved much faster.

* ``FastMPC.solve_batch``: all IVs of a slot in ONE Clarabel call. The conic matrices of each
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

import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import clarabel
import numpy as np
import scipy.sparse as sparse

from ..certify.mpc import (
    RECHECK_TOL,
    SOLVER_TOL,
    HorizonModel,
    MPCResult,
    MPCState,
    Objective,
    recheck_plans,
    rhs_values,
    targets_array,
)
from ..certify.status import Outcome, SolveStatus, classify

GRID_POINTS = 257
GRID_ROUNDS = 5
EXACT_DEPTH = 40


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

    def b_many(self, v: np.ndarray, vL: np.ndarray, gap: np.ndarray) -> np.ndarray:
        """Right-hand sides for M vehicles, shape (M, rows)."""
        m = self.model
        N, P, h = m.horizon, m.n_pieces, float(m.h)
        out = np.repeat(self.b_const[None, :], len(v), axis=0)
        out[:, : P * N] = rhs_values(m, vL, gap).reshape(len(v), P * N)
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
    return _Template(model, weights, A, sparse.csc_matrix(np.triu(Pfull)), n_vars, n_nonneg, n_soc,
                     np.array(b), G)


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


class FastMPC:
    """Batched Clarabel solves of MPC (5); ``solve_batch`` is the per-slot entry point."""

    def __init__(self, cache_size: int = 64) -> None:
        self._templates: dict[tuple[Any, ...], _Template] = {}
        self._batches: OrderedDict[tuple[Any, ...], _Batch] = OrderedDict()
        self._cache_size = cache_size
        self.solves = 0
        self.seconds = 0.0

    def template(self, model: HorizonModel, objective: Objective) -> _Template:
        key = (id(model), objective.shape_key())
        if key not in self._templates:
            self._templates[key] = _template(model, objective)
        return self._templates[key]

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
        """Solve MPC (5) for every (model, objective, state); one Clarabel call for the feasible ones."""
        start = time.perf_counter()
        results: list[MPCResult | None] = [None] * len(requests)
        groups: dict[tuple[int, tuple[Any, ...]], list[int]] = {}
        for i, (model, obj, _st) in enumerate(requests):
            groups.setdefault((id(model), (obj.kind, *obj.shape_key())), []).append(i)
        parts: list[tuple[_Template, list[int], np.ndarray, np.ndarray, np.ndarray]] = []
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
                ok &= model.first_move_margin(lo0, vL, gap) >= 0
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
        if parts:
            self._solve_parts(parts, results, allow_split=True)
        elapsed = time.perf_counter() - start
        self.seconds += elapsed
        out = []
        for r in results:
            assert r is not None
            r.seconds = elapsed / max(len(requests), 1)
            out.append(r)
        return out

    def _solve_parts(self, parts: list[tuple[_Template, list[int], np.ndarray, np.ndarray, np.ndarray]],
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
        retry: list[tuple[_Template, list[int], np.ndarray, np.ndarray, np.ndarray]] = []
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


__all__ = ["FastMPC", "largest_first_move", "largest_first_move_exact", "largest_true", "largest_true_exact"]
