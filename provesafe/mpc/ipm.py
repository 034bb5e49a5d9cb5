"""A batched primal-dual interior-point method for many small convex QCQPs at once (numpy, dense).

Each problem b of the batch has N variables x and m constraints

    minimise    1/2 x' Q_b x + q_b' x
    subject to  g_{b,i}(x) = A_i x + c1_{b,i} x_{k(i)} + c2_{b,i} x_{k(i)}^2 - rhs_{b,i} <= 0,

with c2 >= 0 (every constraint convex), Q_b positive semidefinite, and the matrix A and the index k(i)
of the one variable row i is quadratic in shared by the whole batch. This is the form of MPC (5)
(``fastmpc``): the horizon safety constraint k is ``h sum_{j<=k} u_j + c1 u_k + c2 u_k^2 <= rhs``;
the speed and Delta-v bounds are linear (c1 = c2 = 0 on those rows).

The method is Mehrotra's predictor-corrector on the perturbed KKT system

    grad f(x) + J(x)' z = 0,   g(x) + s = 0,   s o z = sigma mu,   s, z > 0,

from an infeasible start. Because J(x) = A + diag(d) E (d_i = c1_i + 2 c2_i x_k(i), E the one-hot
rows of k(i)), the Newton matrix ``Q + diag(2 c2 z) + J' diag(z/s) J`` of every problem is ONE
matrix product of the batch's weights with the fixed tensors A_i (x) A_i, E_i (x) A_i + A_i (x) E_i
and E_i (x) E_i; the step is then one dense N x N solve per problem (``np.linalg.solve`` on the stack).

Every problem runs its own iterations: converged problems are frozen and leave the working set,
so a problem's iterates never mix with other problems' data. A problem is ``converged`` when its
primal residual |g(x) + s|_inf <= tol (1 + |rhs|_inf), dual residual |grad f + J'z|_inf <=
tol (1 + |q|_inf) and gap s'z <= tol (1 + |f(x)|). The caller re-checks the KKT conditions at x
itself (``kkt_residuals``) and falls back to another solver for anything not solved.

``solve_active_set`` is the warm-start companion: Newton's method on the KKT equations of a guessed
active set (the constraints held as equalities, the others dropped), padded to a fixed 2N x 2N system
per problem so that the batch is one stacked solve; its answers are candidates for the same KKT check.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class IPMSettings:
    """tol: residual tolerance (module docstring); max_iter: iteration limit; step: fraction to the
    boundary; s0: floor of the initial slacks (initial multipliers: 1)."""

    tol: float = 1e-11
    max_iter: int = 50
    step: float = 0.99
    s0: float = 0.1


@dataclass(frozen=True, eq=False)
class QCQPStructure:
    """What a batch shares: A (m, N), the quadratic index k(i) (m,), and the precomputed tensors."""

    A: np.ndarray
    qidx: np.ndarray
    E: np.ndarray
    stack: np.ndarray  # (3m, N*N): rows A_i(x)A_i, E_i(x)A_i + A_i(x)E_i, E_i(x)E_i
    AE: np.ndarray  # (2m, N): rows A_i, E_i

    @classmethod
    def build(cls, A: np.ndarray, qidx: np.ndarray) -> QCQPStructure:
        A = np.ascontiguousarray(A, dtype=float)
        m, n = A.shape
        E = np.zeros((m, n))
        E[np.arange(m), qidx] = 1.0
        AA = np.einsum("mi,mj->mij", A, A).reshape(m, n * n)
        EA = (np.einsum("mi,mj->mij", E, A) + np.einsum("mi,mj->mij", A, E)).reshape(m, n * n)
        EE = np.einsum("mi,mj->mij", E, E).reshape(m, n * n)
        return cls(A, np.asarray(qidx, dtype=int), E, np.concatenate([AA, EA, EE]), np.concatenate([A, E]))


@dataclass
class QCQPBatch:
    """The per-problem data: Q (B, N, N), q (B, N), c1, c2, rhs (B, m)."""

    structure: QCQPStructure
    Q: np.ndarray
    q: np.ndarray
    c1: np.ndarray
    c2: np.ndarray
    rhs: np.ndarray

    def take(self, sel: np.ndarray) -> QCQPBatch:
        return QCQPBatch(self.structure, self.Q[sel], self.q[sel], self.c1[sel], self.c2[sel], self.rhs[sel])

    def values(self, x: np.ndarray) -> np.ndarray:
        """g(x), shape (B, m)."""
        xq = x[:, self.structure.qidx]
        return x @ self.structure.A.T + (self.c1 + self.c2 * xq) * xq - self.rhs

    def slopes(self, x: np.ndarray) -> np.ndarray:
        """d_i = c1_i + 2 c2_i x_k(i): J(x) = A + diag(d) E."""
        return self.c1 + 2.0 * self.c2 * x[:, self.structure.qidx]

    def jt(self, d: np.ndarray, v: np.ndarray) -> np.ndarray:
        """J(x)' v per problem, shape (B, N)."""
        return np.concatenate([v, d * v], axis=1) @ self.structure.AE

    def jx(self, d: np.ndarray, dx: np.ndarray) -> np.ndarray:
        """J(x) dx per problem, shape (B, m)."""
        return dx @ self.structure.A.T + d * dx[:, self.structure.qidx]

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return np.einsum("bij,bj->bi", self.Q, x) + self.q


@dataclass
class IPMResult:
    """Per problem: x (B, N), multipliers z (B, m), slacks s (B, m), iterations used, converged flag."""

    x: np.ndarray
    z: np.ndarray
    s: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    raw_z: np.ndarray | None = None  # solve_active_set: the multipliers before clipping at 0


@dataclass
class KKTResiduals:
    """KKT conditions at x itself: worst constraint value max_i g_i(x), dual residual
    |grad f + J'z|_inf, complementarity max_i z_i |g_i(x)|, smallest multiplier min_i z_i."""

    primal: np.ndarray
    dual: np.ndarray
    complementarity: np.ndarray
    dual_sign: np.ndarray


def kkt_residuals(batch: QCQPBatch, x: np.ndarray, z: np.ndarray) -> KKTResiduals:
    """The KKT residuals of (x, z), independent of the method's slacks."""
    g = batch.values(x)
    rd = batch.gradient(x) + batch.jt(batch.slopes(x), z)
    return KKTResiduals(g.max(axis=1), np.abs(rd).max(axis=1), (z * np.abs(g)).max(axis=1), z.min(axis=1))


def solve_qcqp(batch: QCQPBatch, x0: np.ndarray, settings: IPMSettings | None = None) -> IPMResult:
    """Solve every problem of the batch from the starting points x0 (B, N) (need not be feasible)."""
    st = settings or IPMSettings()
    B, n = batch.q.shape
    m = batch.rhs.shape[1]
    stack = batch.structure.stack
    x_out = np.array(x0, dtype=float, copy=True)
    z_out = np.ones((B, m))
    s_out = np.ones((B, m))
    iters = np.zeros(B, dtype=int)
    conv = np.zeros(B, dtype=bool)

    work = np.arange(B)
    bw = batch
    tol_p = st.tol * (1.0 + np.abs(batch.rhs).max(axis=1))
    tol_d = st.tol * (1.0 + np.abs(batch.q).max(axis=1))
    Qflat = batch.Q.reshape(B, n * n)
    x = x_out.copy()
    g = bw.values(x)
    s = np.maximum(-g, st.s0)
    z = np.ones((B, m))
    for it in range(st.max_iter + 1):
        d = bw.slopes(x)
        grad = bw.gradient(x)
        rd = grad + bw.jt(d, z)
        rp = g + s
        gap = (s * z).sum(axis=1)
        f = 0.5 * np.einsum("bi,bi->b", x, grad + bw.q)
        ok = (np.abs(rp).max(axis=1) <= tol_p) & (np.abs(rd).max(axis=1) <= tol_d) & (gap <= st.tol * (1 + np.abs(f)))
        done = ok | (it == st.max_iter)
        if done.any():
            idx = work[done]
            x_out[idx], z_out[idx], s_out[idx] = x[done], z[done], s[done]
            iters[idx] = it
            conv[idx] = ok[done]
            keep = ~done
            if not keep.any():
                break
            work = work[keep]
            bw = bw.take(keep)
            tol_p, tol_d, Qflat = tol_p[keep], tol_d[keep], Qflat[keep]
            x, z, s, g, d, rd, rp, gap = x[keep], z[keep], s[keep], g[keep], d[keep], rd[keep], rp[keep], gap[keep]
        mu = gap / m
        w = z / s
        weights = np.concatenate([w, w * d, w * d * d + 2.0 * bw.c2 * z], axis=1)
        M = (Qflat + weights @ stack).reshape(-1, n, n)

        def direction(rc: np.ndarray, M: np.ndarray = M, bw: QCQPBatch = bw, d: np.ndarray = d,
                      rd: np.ndarray = rd, rp: np.ndarray = rp, z: np.ndarray = z,
                      s: np.ndarray = s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            rhs_v = -rd + bw.jt(d, (rc - z * rp) / s)
            dx = np.linalg.solve(M, rhs_v[:, :, None])[:, :, 0]
            ds = -rp - bw.jx(d, dx)
            dz = (-rc - z * ds) / s
            return dx, ds, dz

        dx, ds, dz = direction(s * z)
        a_aff = np.minimum(_max_step(s, ds), _max_step(z, dz))
        mu_aff = ((s + a_aff[:, None] * ds) * (z + a_aff[:, None] * dz)).sum(axis=1) / m
        sigma = (mu_aff / mu) ** 3
        dx, ds, dz = direction(s * z + ds * dz - (sigma * mu)[:, None])
        alpha = np.minimum(1.0, st.step * np.minimum(_max_step(s, ds), _max_step(z, dz)))
        x = x + alpha[:, None] * dx
        s = s + alpha[:, None] * ds
        z = z + alpha[:, None] * dz
        g = bw.values(x)
    return IPMResult(x_out, z_out, s_out, iters, conv)


@dataclass(frozen=True)
class ActiveSetSettings:
    """max_iter: Newton iterations on the active constraints; tol: stop when the last step |dx|_inf <=
    tol (1 + |x|_inf) (Newton converges quadratically: the error left is then of the order of tol^2)."""

    max_iter: int = 30
    tol: float = 1e-9


def solve_active_set(batch: QCQPBatch, active: np.ndarray, x0: np.ndarray, z0: np.ndarray | None = None,
                     settings: ActiveSetSettings | None = None) -> IPMResult:
    """Per problem, the KKT point of the problem with the constraints marked ``active`` (B, m) as equalities
    and the others dropped: Newton's method on grad f + J_W(x)' z_W = 0, g_W(x) = 0 (exact Lagrangian
    Hessian Q + sum_W 2 c2_i z_i E_i' E_i; one step when every active row is linear), from x0 (B, N) and the
    multipliers z0 (B, m) (zero when None).

    Every problem's system is padded to the fixed size 2N (at most N active rows; problems with more are
    not converged), so the step of the whole batch is one stacked dense solve. The answer is a candidate
    only: ``converged`` means the Newton iteration settled, NOT that the point is optimal -- the caller
    accepts it only if the KKT conditions of the FULL problem hold at it (``kkt_residuals``: every dropped
    constraint satisfied, every multiplier >= 0, stationarity, complementarity), which for a convex problem
    makes it a global optimum. Multipliers are returned clipped at 0 (the check is then on those values)."""
    st = settings or ActiveSetSettings()
    B, n = batch.q.shape
    m = batch.rhs.shape[1]
    S = batch.structure
    count = active.sum(axis=1)
    order = np.argsort(~active, axis=1, kind="stable")[:, :n]  # active rows first
    valid = np.arange(n)[None, :] < count[:, None]
    rows_A = S.A[order] * valid[:, :, None]  # (B, n, N)
    rows_E = S.E[order] * valid[:, :, None]
    c2w = np.take_along_axis(batch.c2, order, axis=1) * valid
    quad = (c2w > 0).any(axis=1)
    x = np.array(x0, dtype=float, copy=True)
    lam = np.zeros((B, n)) if z0 is None else np.take_along_axis(z0, order, axis=1) * valid
    iters = np.zeros(B, dtype=int)
    done = np.zeros(B, dtype=bool)
    pad = np.zeros((B, n, n))
    pad[:, np.arange(n), np.arange(n)] = ~valid
    eye = np.arange(n)
    for it in range(st.max_iter):
        work = ~done
        if not work.any():
            break
        w = work.nonzero()[0]
        xw = x[w]
        bw = batch.take(w)
        d = np.take_along_axis(bw.slopes(xw), order[w], axis=1)
        gW = np.take_along_axis(bw.values(xw), order[w], axis=1) * valid[w]
        C = rows_A[w] + d[:, :, None] * rows_E[w]  # J_W(x), padded rows zero
        K = np.empty((w.size, 2 * n, 2 * n))
        H = K[:, :n, :n]
        H[...] = bw.Q
        if quad[w].any():
            H[:, eye, eye] += np.einsum("bj,bjk->bk", 2.0 * c2w[w] * lam[w], rows_E[w])
        K[:, :n, n:] = np.swapaxes(C, 1, 2)
        K[:, n:, :n] = C
        K[:, n:, n:] = pad[w]
        # Newton for the new point (x+, z+): H x+ + C' z+ = H x - grad f(x);  C x+ = C x - g_W(x)
        rhs = np.concatenate([_hess_shift(H, bw, xw), np.einsum("bij,bj->bi", C, xw) - gW], axis=1)
        sol = _stacked_solve(K, rhs)
        x_new = sol[:, :n]
        lam[w] = sol[:, n:] * valid[w]
        step = np.abs(x_new - xw).max(axis=1)
        x[w] = x_new
        iters[w] = it + 1
        settled = ~np.isfinite(step) | ~quad[w] | (step <= st.tol * (1.0 + np.abs(x_new).max(axis=1)))
        done[w[settled]] = True
    raw = np.zeros((B, m))
    np.put_along_axis(raw, order, lam * valid, axis=1)
    z = np.maximum(raw, 0.0)
    finite = np.isfinite(x).all(axis=1) & np.isfinite(z).all(axis=1)
    conv = done & finite & (count <= n)
    g = batch.values(np.where(np.isfinite(x), x, 0.0))
    return IPMResult(x, z, np.maximum(-g, 0.0), iters, conv, raw)


def _hess_shift(H: np.ndarray, bw: QCQPBatch, x: np.ndarray) -> np.ndarray:
    """H x - grad f(x): the Newton system is written for the new point x + dx directly."""
    return np.einsum("bij,bj->bi", H, x) - bw.gradient(x)


def _stacked_solve(K: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """Solve K_b y_b = rhs_b for the stack; a singular system gives NaN for that problem only."""
    try:
        return np.linalg.solve(K, rhs[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        out = np.full(rhs.shape, np.nan)
        for b in range(K.shape[0]):
            with contextlib.suppress(np.linalg.LinAlgError):
                out[b] = np.linalg.solve(K[b], rhs[b])
        return out


def _max_step(v: np.ndarray, dv: np.ndarray) -> np.ndarray:
    """Largest alpha <= 1 (per row) with v + alpha dv >= 0 (v > 0)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(dv < 0, -v / dv, np.inf)
    return np.minimum(1.0, ratio.min(axis=1))


__all__ = [
    "ActiveSetSettings",
    "IPMResult",
    "IPMSettings",
    "KKTResiduals",
    "QCQPBatch",
    "QCQPStructure",
    "kkt_residuals",
    "solve_active_set",
    "solve_qcqp",
]
