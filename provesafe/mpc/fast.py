"""The fast path of MPC (5): the same problem as ``mpc.reference.solve_mpc_cvxpy``, solved much faster.

* ``FastMPC.solve_batch`` (default ``method="ipm"``): every feasible problem of a batch in ONE call of
  the batched interior-point method ``ipm.solve_qcqp`` (the same constraints and objective, from the
  same template rows as the Clarabel form below); an answer is accepted only if the KKT conditions
  hold at the plan itself (``ipm_accept``, tolerance ``KKT_TOL``) and the plan passes the re-check
  in ``claims.horizon_margins``; anything else is re-solved alone by Clarabel (``fallbacks``).
  ``run_lockstep``/``LockstepSolver`` batch the solves of several simulations run side by side.
* Warm start (``keys``: one hashable per request, e.g. (run, vehicle); the engine passes them): before
  the interior point, each problem whose key was answered in the previous call tries the ACTIVE SET of
  that answer (as it was, then shifted by one slot, then up to ``ACTIVE_ROUNDS`` repairs: violated rows
  added, rows with negative multipliers dropped), solved as equalities by ``ipm.solve_active_set`` (one
  stacked 2N x 2N Newton solve per round for the whole batch); degenerate vertices (more tight rows than
  variables, typically "u*, then maximal braking") get a basis of the tight rows and non-negative least-
  squares multipliers (``_vertex_attempt``). Why this is the same problem: MPC (5) is convex (convex
  quadratic objective, convex constraints), so a point satisfying its KKT conditions is a global
  optimum; the objective is strictly convex in u_0..u_{N-2} (the travels s_1..s_{N-1} are an invertible
  triangular map of them), so the optimal u_0..u_{N-2} -- the first move included -- are unique and
  every accepted answer, whichever path found it, is the reference's optimum up to the KKT tolerance.
  u_{N-1} does not enter the objective (any feasible value is optimal): when no active row involves it,
  it is pinned by one extra row (Delta-v at the braking bound, or u >= 0) whose multiplier is set to 0,
  so the KKT check treats that row as inactive. A candidate is accepted ONLY by the interior-point
  acceptance test (``ipm_accept`` on the full problem, every constraint and multiplier, plus the
  re-check); everything else goes on to the interior point and then Clarabel, as before.
* ``method="clarabel"``: all IVs of a slot in ONE Clarabel call. The conic matrices of each
  (model, objective shape) are built once, directly from the model's piece decomposition (the same
  data the cvxpy reference is built from): variables (u_0..u_{N-1}, t_0..t_{N-1}) with the rotated
  second-order cones u_k^2 <= t_k; a slot's problem is the block-diagonal stack; only the vectors
  b (state-dependent right-hand sides) and q (objective targets) change between slots, so a cached
  Clarabel solver is updated in place (``solver.update(q=, b=)``). Vehicles whose MPC is infeasible
  are found first by the criterion "MPC (5) is feasible iff maximal braking is" (valid for monotone
  models; evaluated in floats with the tolerance ``FEASIBILITY_TOL``, both methods) and left out of
  the batch; a batch that does not solve cleanly is re-solved vehicle by vehicle. Statuses are
  mapped only by ``mpc.status``; every plan is re-checked by substituting it into
  ``claims.horizon_margins``.
* ``largest_first_move``: the largest feasible first move without any solver (monotone models: the
  feasible first moves are [lower, u*], and u feasible iff "u then maximal braking" is), by
  vectorised grid refinement in floats; ``largest_first_move_exact`` by exact bisection on
  ``Fraction`` to a fixed depth (the returned speed is exactly feasible).
"""

from __future__ import annotations

import time
from collections import OrderedDict
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import Any

import clarabel
import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.sparse as sparse

from .conic import CompiledModel, Template, conic_template
from .ipm import (
    ActiveSetSettings,
    IPMResult,
    IPMSettings,
    QCQPBatch,
    QCQPStructure,
    kkt_residuals,
    solve_active_set,
    solve_qcqp,
)
from .model import SOLVER_TOL, HorizonModel, MPCState
from .objectives import Objective, targets_array
from .recheck import RECHECK_TOL, MPCResult, recheck_plans
from .status import Outcome, SolveStatus, classify

FEASIBILITY_TOL = 1e-9
"""The float feasibility criterion of ``_prepare`` [m]: maximal braking counts as feasible when no horizon margin
is below -FEASIBILITY_TOL (states on the boundary carry rounding of ~1e-14 m; the plan found is then accepted only
by the KKT check, whose primal tolerance is of the same order, like every other plan)."""
ACTIVE_ROUNDS = 4
"""Active-set guesses per problem and slot before the interior-point method takes over."""
ACTIVE_Z = 1e-7
"""A constraint counts as active in a remembered answer when its multiplier exceeds ACTIVE_Z (1 + max z)."""


@dataclass
class _Warm:
    """A remembered answer (``FastMPC.solve_batch`` keys): horizon, constraint rows, plan x, multipliers z."""

    horizon: int
    rows: int
    x: np.ndarray
    z: np.ndarray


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
    templates: tuple[Template, ...]
    solver: Any
    offsets: tuple[int, ...]


_Part = tuple[Template, list[int], np.ndarray, np.ndarray, np.ndarray]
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

    def __init__(self, cache_size: int = 64, method: str = "ipm", ipm_settings: IPMSettings | None = None,
                 warm: bool = True) -> None:
        if method not in ("ipm", "clarabel"):
            raise ValueError(f"method={method!r}: expected 'ipm' or 'clarabel'")
        self.method = method
        self.ipm_settings = ipm_settings or IPMSettings()
        self._templates: dict[tuple[Any, ...], Template] = {}
        self._structures: dict[tuple[Any, ...], QCQPStructure] = {}
        self._compiled: dict[int, CompiledModel] = {}
        self._numbers: dict[str, int] = {}
        self._batches: OrderedDict[tuple[Any, ...], _Batch] = OrderedDict()
        self._cache_size = cache_size
        self.solves = 0
        self.seconds = 0.0
        self.problems = 0
        self.fallbacks = 0
        self.ipm_calls = 0
        self.ipm_iterations = 0
        self.warm = warm
        self.active_set_settings = ActiveSetSettings()
        self.active_set_hits = 0
        self.ipm_solved = 0
        self.vertex_hits = 0
        self.active_set_tries = 0
        self._memory: dict[Hashable, _Warm] = {}
        self._next_memory: dict[Hashable, _Warm] = {}
        self._shifts: dict[tuple[Any, ...], np.ndarray] = {}
        self._worst = np.zeros(0)
        self._flat: tuple[np.ndarray, np.ndarray] = (np.zeros((3, 0)), np.zeros(0, dtype=int))

    def reset_counters(self) -> None:
        """Zero the counters and forget the remembered answers; the compiled models, templates and
        Clarabel batches stay cached (e.g. after a warm-up run, before a timed one)."""
        self.solves = self.problems = self.fallbacks = self.ipm_calls = self.ipm_iterations = 0
        self.active_set_hits = self.active_set_tries = self.ipm_solved = self.vertex_hits = 0
        self.seconds = 0.0
        self._memory = {}
        self._next_memory = {}

    def template(self, model: HorizonModel, objective: Objective) -> Template:
        key = (self._canonical(model), objective.shape_key())
        if key not in self._templates:
            t = conic_template(model, objective)
            t.compiled = self.compiled(model)
            t.key = key
            self._templates[key] = t
        return self._templates[key]

    def _canonical(self, model: HorizonModel) -> int:
        """A small number shared by all models with equal ``model.key`` (the same compiled problem, by content;
        two threads may build equal models at once)."""
        return self._numbers.setdefault(model.digest, len(self._numbers))

    def compiled(self, model: HorizonModel) -> CompiledModel:
        number = self._canonical(model)
        if number not in self._compiled:
            self._compiled[number] = CompiledModel.build(model)
        return self._compiled[number]

    def _batch(self, templates: tuple[Template, ...], q: np.ndarray, b: np.ndarray,
               tol: float = SOLVER_TOL) -> _Batch:
        key = (tol, *(t.key for t in templates))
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

    def solve_batch(self, requests: Sequence[tuple[HorizonModel, Objective, MPCState]],
                    keys: Sequence[Hashable] | None = None) -> list[MPCResult]:
        """Solve MPC (5) for every (model, objective, state) of the batch.

        keys (optional, one hashable per request, e.g. (run, vehicle)): with ``warm``, the answer of the
        request with the same key in the PREVIOUS call is remembered and its active set (shifted by one
        slot, then as it was) is tried first by ``ipm.solve_active_set``; such an answer is accepted only by
        the same checks as an interior-point answer (``ipm_accept`` + re-substitution), anything else goes
        on to the interior-point method. Without keys every problem starts cold.

        method ``ipm``: one batched interior-point call (``ipm.solve_qcqp``) for every feasible
        problem of the same shape, each answer accepted only if it passes ``ipm_accept`` (KKT at the
        plan itself) and the re-substitution into ``claims.horizon_margins``; every other problem is
        solved alone by Clarabel (counted in ``fallbacks``). method ``clarabel``: one Clarabel call.
        """
        start = time.perf_counter()
        results: list[MPCResult | None] = [None] * len(requests)
        parts = self._prepare(requests, results)
        self._next_memory = {}
        if parts:
            if self.method == "ipm":
                # a diverging candidate of a batch overflows to inf/nan; such rows never pass ipm_accept (it
                # requires finite x and KKT residuals <= tol, and nan compares false), so the warnings are noise
                with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
                    self._solve_ipm(parts, results, keys if self.warm else None)
            else:
                self._solve_parts(parts, results, allow_split=True)
        self._memory = self._next_memory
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
        """Group the requests by model, then by objective shape; decide infeasibility by the exact criterion
        (monotone models: MPC (5) is feasible iff maximal braking is); build b and q of the others (the
        model's state functions evaluated once per model)."""
        groups: dict[int, list[int]] = {}
        for i, (model, _obj, _st) in enumerate(requests):
            groups.setdefault(self._canonical(model), []).append(i)
        parts: list[_Part] = []
        for idx in groups.values():
            model = requests[idx[0]][0]
            compiled = self.compiled(model)
            v = np.array([requests[i][2].v for i in idx])
            vL = np.array([requests[i][2].vL for i in idx])
            gap = np.array([requests[i][2].gap for i in idx])
            h = float(model.h)
            lo0 = np.maximum(0.0, v + float(model.a_plan) * h)
            hi0 = np.minimum(float(model.v_max), v + float(model.a_max) * h)
            ok = lo0 <= hi0
            if model.monotone:
                ok &= compiled.first_margin(lo0, vL, gap) >= -FEASIBILITY_TOL
            for j, i in enumerate(idx):
                if not ok[j]:
                    raw = "empty-speed-range" if lo0[j] > hi0[j] else "braking-plan-infeasible"
                    results[i] = MPCResult(SolveStatus(Outcome.INFEASIBLE, raw, "criterion"))
            if not ok.any():
                continue
            rhs = compiled.rhs(vL, gap)
            shapes: dict[tuple[Any, ...], list[int]] = {}
            for j, i in enumerate(idx):
                if ok[j]:
                    obj = requests[i][1]
                    shapes.setdefault((obj.kind, *obj.shape_key()), []).append(j)
            for js in shapes.values():
                sel = np.array(js)
                keep = [idx[j] for j in js]
                obj = requests[keep[0]][1]
                vd = np.array([requests[i][1].desired_speed if requests[i][1].desired_speed is not None
                               else float(model.v_max) for i in keep])
                d = np.array([requests[i][1].spacing for i in keep])
                rate = np.array([requests[i][1].split_rate for i in keep])
                t = self.template(model, obj)
                targets = targets_array(model, obj.kind, vL[sel], gap[sel], vd, d, rate)
                parts.append((t, keep, t.b_many(v[sel], vL[sel], gap[sel], rhs[sel]), t.q_many(targets),
                              np.stack([v[sel], vL[sel], gap[sel]])))
        return parts

    def _solve_ipm(self, parts: list[_Part], results: list[MPCResult | None],
                   keys: Sequence[Hashable] | None = None) -> None:
        by_shape: dict[tuple[int, int], list[_Part]] = {}
        for part in parts:
            by_shape.setdefault((part[0].model.horizon, part[0].n_nonneg), []).append(part)
        fallback: list[_Part] = []
        for group in by_shape.values():
            fallback += self._ipm_group(group, results, keys)
        for part in fallback:
            self.fallbacks += 1
            self._solve_parts([part], results, allow_split=False)

    def _ipm_group(self, group: list[_Part], results: list[MPCResult | None],
                   keys: Sequence[Hashable] | None = None) -> list[_Part]:
        """The problems of one shape: warm active-set candidates first (``_warm_attempts``), then one
        ``solve_qcqp`` call for the rest; returns the problems left for Clarabel."""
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
        flat = [i for _, keep, *_ in group for i in keep]
        part_of = np.repeat(np.arange(len(group)), counts)
        B = len(flat)
        X = np.zeros((B, N))
        Z = np.zeros((B, m))
        solved = np.zeros(B, dtype=bool)
        how = np.zeros(B, dtype=int)  # 1: active set, 2: interior point
        self._worst = np.full(B, -np.inf)
        self._flat = (np.concatenate([st for *_, st in group], axis=1),
                      np.repeat([self._canonical(t.model) for t, *_ in group], counts))
        for t, *_ in group:
            self.compiled(t.model)
        if keys is not None and N >= 2:
            self._warm_attempts(group, batch, flat, part_of, keys, X, Z, solved, how)
        rest = (~solved).nonzero()[0]
        if rest.size:
            sub = batch.take(rest)
            off = t0.model.n_pieces * N  # rows P N and P N + 1: -u_0 <= -lo0 and u_0 <= hi0 (``conic.conic_template``)
            lo0, hi0 = -sub.rhs[:, off], sub.rhs[:, off + 1]
            x0 = np.repeat(np.clip(v[rest], lo0, hi0)[:, None], N, axis=1)
            try:
                sol = solve_qcqp(sub, x0, self.ipm_settings)
            except np.linalg.LinAlgError:  # a singular Newton system: these problems go to Clarabel
                sol = None
            if sol is not None:
                self.ipm_calls += 1
                self.ipm_iterations += int(sol.iterations.sum())
                ok = ipm_accept(sub, sol) & self._recheck_ok(group, part_of, rest, sol.x)
                X[rest], Z[rest] = sol.x, sol.z
                solved[rest[ok]] = True
                how[rest[ok]] = 2
                self.ipm_solved += int(ok.sum())
        left: list[_Part] = []
        labels = {1: classify("Solved", "active-set"), 2: classify("Solved", "ipm")}
        pos = 0
        for t, keep, bm, qm, st in group:
            plans = X[pos: pos + len(keep)]
            worst = self._worst[pos: pos + len(keep)]
            for r, i in enumerate(keep):
                b = pos + r
                if solved[b]:
                    results[i] = MPCResult(labels[int(how[b])], plans[r].copy(), float(plans[r, 0]), float(worst[r]))
                    if keys is not None:
                        self._next_memory[keys[i]] = _Warm(N, m, plans[r].copy(), Z[b].copy())
                else:
                    left.append((t, [i], bm[r: r + 1], qm[r: r + 1], st[:, r: r + 1]))
            pos += len(keep)
        return left

    def _recheck_ok(self, group: list[_Part], part_of: np.ndarray, sel: np.ndarray, plans: np.ndarray) -> np.ndarray:
        """``recheck`` (substitution into claims.horizon_margins) of plans for the flat problems sel, one call
        per model: passes (the worst slack of each is kept in ``self._worst`` for the result record)."""
        ok = np.zeros(len(sel), dtype=bool)
        states, model_of = self._flat
        mids = model_of[sel]
        for mid in np.unique(mids):
            mine = (mids == mid).nonzero()[0]
            loc = sel[mine]
            worst = self._compiled[int(mid)].recheck(plans[mine], states[0, loc], states[1, loc], states[2, loc])
            ok[mine] = worst >= -RECHECK_TOL
            self._worst[loc] = worst
        return ok

    def _warm_attempts(self, group: list[_Part], batch: QCQPBatch, flat: list[int], part_of: np.ndarray,
                       keys: Sequence[Hashable], X: np.ndarray, Z: np.ndarray, solved: np.ndarray,
                       how: np.ndarray) -> None:
        """Active-set candidates (``ipm.solve_active_set``), ``ACTIVE_ROUNDS`` rounds for the whole group at
        once. Problems whose key was answered in the previous call try its active set as it was (from its
        plan), then shifted by one slot (plan shifted too); problems with no memory start from the empty
        set. After a failed round the guess is repaired (violated rows added, rows with negative multipliers
        dropped). Each candidate is accepted only by ``ipm_accept`` and the re-check; u_{N-1}, on which the
        objective does not depend, is pinned by an extra active row when no active row involves it (its
        multiplier is set to 0, so the KKT check treats it as inactive). Remembered problems still unsolved
        then try ``_vertex_attempt``."""
        t0 = group[0][0]
        N, m = t0.model.horizon, t0.n_nonneg
        shift = self._shift(t0)
        lasts = (t0.A_u[:, N - 1] != 0) | ((t0.qidx == N - 1) & ((t0.c1 != 0) | (t0.c2 != 0)))
        base = t0.model.n_pieces * N + 2 + 4 * (N - 2)  # the rows of k = N - 1 (``conic.conic_template``)
        pin_dv, pin_zero = base + 2, base
        a_h = float(t0.model.a_plan) * float(t0.model.h)
        B = len(flat)
        mems = [self._memory.get(keys[i]) for i in flat]
        mems = [w if w is not None and w.horizon == N and w.rows == m else None for w in mems]
        have = np.array([w is not None for w in mems])
        zmem = np.zeros((B, m))
        xmem = np.zeros((B, N))
        for b, w in enumerate(mems):
            if w is not None:
                zmem[b], xmem[b] = w.z, w.x
        act = zmem > ACTIVE_Z * (1.0 + zmem.max(axis=1, initial=0.0))[:, None]
        active = act.copy()  # first guess: the active set as it was (plan as it was); then shifted by one slot
        xin = xmem.copy()
        z0 = zmem.copy()
        off = t0.model.n_pieces * N
        cold = ~have
        start = np.clip(0.0, -batch.rhs[cold, off], batch.rhs[cold, off + 1])
        xin[cold] = start[:, None]
        tol_p = KKT_TOL * (1.0 + np.abs(batch.rhs).max(axis=1))
        work = np.arange(B)
        for rnd in range(ACTIVE_ROUNDS):
            if rnd == 1:
                again = work[have[work]]
                active[again] = (act[again].astype(float) @ shift.T) > 0
                xin[again] = np.concatenate([xmem[again, 1:], xmem[again, -1:]], axis=1)
                z0[again] = zmem[again] @ shift.T
            sub = batch.take(work)
            a = active[work].copy()
            free = ~(a & lasts[None, :]).any(axis=1)
            pin = np.where(xin[work, N - 2] + a_h >= 0, pin_dv, pin_zero)
            rows = free.nonzero()[0]
            a[rows, pin[rows]] = True
            sol = solve_active_set(sub, a, xin[work], z0[work], self.active_set_settings)
            sol.z[rows, pin[rows]] = 0.0
            self.active_set_tries += work.size
            ok = self._accept(sub, sol, group, part_of, work, X, Z, solved, how)
            # next guess for the others: add the violated rows (only the worst one if that would make more
            # than N), drop the rows with a negative multiplier
            bad = (~ok & (sol.converged | ((rnd == 0) & have[work]))).nonzero()[0]
            if bad.size == 0:
                break
            g = sub.take(bad).values(np.nan_to_num(sol.x[bad]))
            viol = g > tol_p[work[bad], None]
            raw = sol.raw_z[bad] if sol.raw_z is not None else sol.z[bad]
            keep = a[bad] & ~(raw < 0)
            keep[np.arange(bad.size), pin[bad]] &= ~free[bad]
            new = keep | viol
            over = new.sum(axis=1) > N
            if over.any():
                worst = np.argmax(np.where(viol[over], g[over], -np.inf), axis=1)
                alt = keep[over].copy()
                alt[np.arange(over.sum()), worst] = True
                new[over] = alt
            work = work[bad]
            active[work] = new
            z0[work] = np.maximum(raw, 0.0)
        left = (have & ~solved).nonzero()[0]
        if left.size:
            self._vertex_attempt(group, batch, part_of, left, act, xmem, X, Z, solved, how)

    def _vertex_attempt(self, group: list[_Part], batch: QCQPBatch, part_of: np.ndarray, sel: np.ndarray,
                        act: np.ndarray, xmem: np.ndarray, X: np.ndarray, Z: np.ndarray, solved: np.ndarray,
                        how: np.ndarray) -> None:
        """Degenerate vertices: the remembered active set has more rows than variables (typically every
        horizon constraint tight under "u*, then maximal braking"). Candidate: the point where a basis of those
        rows (column-pivoted QR of their gradients) holds with equality; multipliers: the non-negative least
        squares fit of grad f + J' z = 0 over the rows tight at that point. Accepted only by ``ipm_accept`` and
        the re-check, like every other candidate."""
        N = batch.q.shape[1]
        S = batch.structure
        many = sel[act[sel].sum(axis=1) > N]
        if many.size == 0:
            return
        sub = batch.take(many)
        d = sub.slopes(xmem[many])
        basis = np.zeros((many.size, act.shape[1]), dtype=bool)
        for r in range(many.size):
            rows = act[many[r]].nonzero()[0]
            J = S.A[rows] + d[r, rows, None] * S.E[rows]
            _q, R, piv = scipy.linalg.qr(J.T, pivoting=True, mode="economic")
            diag = np.abs(np.diag(R))
            rank = int((diag > 1e-10 * max(diag.max(initial=0.0), 1.0)).sum())
            basis[r, rows[piv[:rank]]] = True
        sol = solve_active_set(sub, basis, xmem[many], None, self.active_set_settings)
        self.active_set_tries += many.size
        g = sub.values(np.nan_to_num(sol.x))
        tol_p = KKT_TOL * (1.0 + np.abs(sub.rhs).max(axis=1))
        grad = sub.gradient(np.nan_to_num(sol.x))
        dd = sub.slopes(np.nan_to_num(sol.x))
        for r in range(many.size):
            if not sol.converged[r]:
                continue
            tight = (g[r] >= -tol_p[r]).nonzero()[0]
            J = S.A[tight] + dd[r, tight, None] * S.E[tight]
            sol.z[r] = 0.0
            try:
                z, _res = scipy.optimize.nnls(J.T, -grad[r])
            except RuntimeError:  # NNLS iteration limit: no multipliers, so the KKT check rejects the point
                continue
            sol.z[r, tight] = z
        ok = self._accept(sub, sol, group, part_of, many, X, Z, solved, how)
        self.vertex_hits += int(ok.sum())

    def _accept(self, sub: Any, sol: Any, group: Any, part_of: Any, idx: np.ndarray, X: np.ndarray,
                Z: np.ndarray, solved: np.ndarray, how: np.ndarray) -> np.ndarray:
        """Accept the active-set candidates *sol* for the requests *idx* that pass the KKT check and the
        plan re-check: store them in X, Z, mark them solved (how = 1) and count them; the accepted mask."""
        ok = ipm_accept(sub, sol) & self._recheck_ok(group, part_of, idx, sol.x)
        hit = idx[ok]
        X[hit], Z[hit] = sol.x[ok], sol.z[ok]
        solved[hit] = True
        how[hit] = 1
        self.active_set_hits += int(ok.sum())
        return ok

    def _shift(self, t: Template) -> np.ndarray:
        """(m, m) 0/1 matrix: row r of the next slot corresponds to the rows S[r] of this slot (the horizon
        moves by one slot: step k + 1 becomes step k; the first-move bounds come from the Delta-v rows of
        k = 1, the bound rows of k = 1 included)."""
        key = t.key
        if key not in self._shifts:
            N, P, m = t.model.horizon, t.model.n_pieces, t.n_nonneg
            S = np.zeros((m, m))
            for p in range(P):
                for k in range(N - 1):
                    S[p * N + k, p * N + k + 1] = 1.0
            b1 = P * N + 2
            if N >= 2:
                S[P * N, [b1 + 0, b1 + 2]] = 1.0  # u_0 >= lo0 <- u_1 >= 0 or u_1 - u_0 >= a h
                S[P * N + 1, [b1 + 1, b1 + 3]] = 1.0  # u_0 <= hi0 <- u_1 <= v_max or u_1 - u_0 <= a_max h
            for k in range(1, N - 1):
                for r in range(4):
                    S[P * N + 2 + 4 * (k - 1) + r, P * N + 2 + 4 * k + r] = 1.0
            for p in range(P):  # the last step also keeps its own rows (the horizon's end moves on)
                S[p * N + N - 1, p * N + N - 1] = 1.0
            if N >= 2:
                for r in range(4):
                    S[P * N + 2 + 4 * (N - 2) + r, P * N + 2 + 4 * (N - 2) + r] = 1.0
            self._shifts[key] = S
        return self._shifts[key]

    def _structure(self, t: Template) -> QCQPStructure:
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


__all__ = ["KKT_TOL", "CompiledModel", "FastMPC", "ipm_accept"]
