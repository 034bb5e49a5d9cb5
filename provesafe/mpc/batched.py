"""MPC (5) in batch form: one follower IV's bounds, first-move margin and distance compiled for many scenarios at
once, with the closed-form largest feasible first move (the batch screening of ``sim.batch`` uses it)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from ..compile import numpy_function
from .model import HorizonModel
from .search import GRID_POINTS, GRID_ROUNDS


def _vector(exprs: Sequence[sp.Expr], names: Sequence[str]) -> Callable[..., np.ndarray]:
    """f(*arrays) -> array of shape broadcast + (len(exprs),), from ONE lambdified function of all the
    expressions with common subexpressions shared (``sympy.lambdify(..., cse=True)``, the numpy
    modules of ``compile.numpy_function``): the per-step cost of the batch path at small batch sizes."""
    syms = [sp.Symbol(n, real=True) for n in names]
    free = {s.name: s for e in exprs for s in e.free_symbols}  # type: ignore[attr-defined]
    syms = [free.get(n, s) for n, s in zip(names, syms, strict=True)]
    if set(free) - set(names):
        raise ValueError(f"expressions still have symbols {sorted(set(free) - set(names))}")
    fn = sp.lambdify(syms, list(exprs), modules=[{"Max": np.maximum, "Min": np.minimum}, "numpy"], cse=True)
    K = len(exprs)

    def evaluate(*args: Any) -> np.ndarray:
        shape = np.broadcast_shapes(*(np.shape(a) for a in args))
        out = np.empty((*shape, K))
        for k, r in enumerate(fn(*args)):
            out[..., k] = r
        return out

    return evaluate


_IV_CACHE: dict[str, IVModelBatch] = {}
"""Compiled batch forms by the model's content digest (equal models compute the same)."""


@dataclass(eq=False)
class IVModelBatch:
    """MPC (5) of one follower IV in batch form: its bounds, its first-move margin, its distance."""

    model: HorizonModel
    distance: Callable[..., Any]
    lead_state: Callable[..., np.ndarray]

    lo_step: float = 0.0
    hi_step: float = 0.0
    v_max: float = 0.0

    @classmethod
    def build(cls, model: HorizonModel) -> IVModelBatch:
        """Compiled once per model content (cached by ``HorizonModel.digest``)."""
        hit = _IV_CACHE.get(model.digest)
        if hit is not None:
            return hit
        c0 = [p.c0 for row in model.pieces for p in row]
        out = cls(model, numpy_function(model.distance, ["v", "vL"]), _vector([*model.lead_travel, *c0], ["vL"]),
                  float(model.a_plan * model.h), float(model.a_max * model.h), float(model.v_max))
        _IV_CACHE[model.digest] = out
        return out

    def state(self, vL: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """LT_k(vL) of shape (m, 1, N) and c0(vL) of shape (m, 1, N, P) (``first_move_margin_pre``)."""
        m = self.model
        both = self.lead_state(vL)
        lt = both[:, None, :m.horizon]
        c0 = both[:, m.horizon:].reshape(vL.shape[0], 1, m.horizon, m.n_pieces)
        return lt, c0

    def margin(self, u: np.ndarray, gap: np.ndarray, lt: np.ndarray, c0: np.ndarray) -> np.ndarray:
        """min_k margin of "first move u, then maximal braking" per row [m].

        For a one-piece distance (the paper's D0_s, D1_s, d_s) the same float operations as
        ``HorizonModel.first_move_margin_pre`` in the same order, without its piece axis (so the same
        values bit for bit, at less cost); otherwise that function itself."""
        m = self.model
        if m.n_pieces != 1:
            return m.first_move_margin_pre(u[:, None], gap[:, None], lt, c0)[:, 0]  # type: ignore[no-any-return]
        h = float(m.h)
        c2, c1 = m._coeffs
        plan = np.maximum(0.0, u[:, None] + np.arange(m.horizon) * (float(m.a_plan) * h))
        cum = np.cumsum(plan, axis=-1) * h
        dist = c2[:, 0] * plan ** 2 + c1[:, 0] * plan + c0[:, 0, :, 0]
        return (gap[:, None] + lt[:, 0] - cum - dist).min(axis=-1)  # type: ignore[no-any-return]

    def root(self, gap: np.ndarray, lt: np.ndarray, c0: np.ndarray) -> np.ndarray:
        """The largest first move u* [m/s] with "u, then maximal braking" feasible, in closed form, per row
        (NaN where the closed form does not apply: there ``largest_feasible`` searches as before).

        With a = a_plan < 0 the continuation is p_j(u) = max(0, u + j a h). For u >= k |a| h every p_j,
        j <= k, is positive, so constraint k, piece p of ``first_move_margin_pre`` reads, with
        w = u + k a h >= 0 (the planned speed at step k):

            c2 w^2 + (c1 + (k+1) h) w <= Q,   Q = gap + LT_k(vL) - c0_kp(vL) + a h^2 k (k+1) / 2,

        whose left side is increasing in w >= 0 (c2, c1 >= 0: a monotone model). Its largest solution is
        the positive root w_kp = 2 Q / (B + sqrt(B^2 + 4 c2 Q)), B = c1 + (k+1) h, when Q >= 0. Each margin
        is non-increasing in u, so u* = min_kp (w_kp - k a h) when every Q_kp >= 0; a row with some
        Q_kp < 0 has u* < k |a| h (a clipped continuation) and gets NaN."""
        m = self.model
        h, a = float(m.h), float(m.a_plan)
        c2, c1 = m._coeffs  # (N, P)
        k = np.arange(m.horizon, dtype=float)[:, None]
        Q = gap[:, None, None] + lt[:, 0, :, None] - c0[:, 0] + (a * h * h / 2) * (k * (k + 1))  # (m, N, P)
        B = c1 + (k + 1) * h
        with np.errstate(invalid="ignore", divide="ignore"):
            w = 2 * Q / (B + np.sqrt(B * B + 4 * c2 * Q))
        r = (w - k * (a * h)).reshape(gap.shape[0], -1)
        ok = (Q >= 0).reshape(gap.shape[0], -1).all(axis=1)
        return np.where(ok, r.min(axis=1), np.nan)


ROOT_TOL = 1e-9
"""[m/s] A grid point farther than this from the closed-form u* (``IVModelBatch.root``) is classified by that
root without evaluating the margin there (the margin's slope in u is at least h per m/s, so the float
margin's sign at such a point is not in doubt); nearer points are evaluated as before."""


def largest_feasible(margin: Callable[[np.ndarray], np.ndarray], lo: np.ndarray, hi: np.ndarray, *,
                     f_lo: np.ndarray | None = None, points: int | None = None,
                     rounds: int | None = None, root: np.ndarray | None = None,
                     margin_rows: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
                     tol: float = ROOT_TOL) -> np.ndarray:
    """Per row, the largest u in [lo, hi] with margin(u) >= 0, for a margin non-increasing in u.

    It reproduces ``mpc.largest_true(lambda u: margin(u) >= 0, lo, hi)`` (same grids of
    ``GRID_POINTS`` points, ``GRID_ROUNDS`` rounds, same float operations, so the same answer bit for
    bit whenever the predicate is monotone on the grid): hi when margin(hi) >= 0, NaN when
    margin(lo) < 0, else the last grid point found feasible. Instead of evaluating all the points of a
    round it guesses the transition by the chord through the bracket's end values and checks the two
    grid points around the guess (bisection over the grid indices when the guess is off), so a round
    costs about two evaluations. f_lo: margin(lo) when already known. margin maps rows (shape (m,))
    to margins of the same shape; rows are independent.

    root: the transition in closed form per row (NaN: unknown), with margin_rows(u, rows) evaluating
    the margin on a subset of rows. Then a round places the transition from the root directly, and
    evaluates only the rows whose root lies within ``tol`` of a grid point of the round (typically
    none in the first rounds, where the grid is coarse); rows without a root are searched as above.
    """
    points = GRID_POINTS if points is None else points
    rounds = GRID_ROUNDS if rounds is None else rounds
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    m = lo.shape[0]
    if margin_rows is None:
        def margin_rows(u: np.ndarray, rows: np.ndarray) -> np.ndarray:
            full = lo.copy()
            full[rows] = u
            return np.asarray(margin(full))[rows]
    f_lo = margin_rows(lo, np.arange(m)) if f_lo is None else np.asarray(f_lo, dtype=float)
    known = np.zeros(m, dtype=bool) if root is None else np.isfinite(root)
    rt = np.where(known, root if root is not None else 0.0, 0.0)
    need_hi = ~known | (np.abs(hi - rt) <= tol)
    f_hi = np.where(rt > hi, 1.0, -1.0)
    idx = np.flatnonzero(need_hi)
    if idx.size:
        f_hi[idx] = margin_rows(hi[idx], idx)
    out = np.where(f_hi >= 0, hi, np.nan)
    act = (f_lo >= 0) & ~(f_hi >= 0)
    if not act.any():
        return out
    frac = np.linspace(0.0, 1.0, points)
    top = points - 1
    rows = np.flatnonzero(act)
    a, b, fa, fb = lo[rows], hi[rows], f_lo[rows], f_hi[rows]
    kr, rr = known[rows], rt[rows]
    for _ in range(rounds):
        w = b - a
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(kr, (rr - a) / w, fa / (fa - fb))
        t = np.where(np.isfinite(t), t, 0.5)
        k0 = np.clip(np.floor(t * top), 0, top - 1).astype(np.int64)
        ul, uh = a + w * frac[k0], a + w * frac[k0 + 1]
        far = kr & ((np.abs(ul - rr) > tol) | (k0 == 0)) & (np.abs(uh - rr) > tol) & (ul <= rr) & (rr < uh)
        a = np.where(far, ul, a)
        b = np.where(far, uh, b)
        fa = np.where(far, 1.0, fa)
        fb = np.where(far, -1.0, fb)
        sel = np.flatnonzero(~far)
        if sel.size:
            rsel = rows[sel]

            def on_rows(u: np.ndarray, r: np.ndarray = rsel) -> np.ndarray:
                return margin_rows(u, r)  # type: ignore[misc]

            a[sel], b[sel], fa[sel], fb[sel] = _grid_round(on_rows, a[sel], b[sel], fa[sel], fb[sel], t[sel], frac,
                                                           points)
    out[rows] = a
    return out


def _grid_round(margin: Callable[[np.ndarray], np.ndarray], a: np.ndarray, b: np.ndarray, fa: np.ndarray,
                fb: np.ndarray, t: np.ndarray, frac: np.ndarray,
                points: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One round of the grid search on rows with a bracket [a, b] (margin(a) >= 0 > margin(b)) and a
    guess t in [0, 1] of the transition: the two grid points around the guess, else bisection over the
    grid indices. Returns the next bracket and the margins at its ends (+-1 where not evaluated)."""
    top = points - 1
    w = b - a
    k0 = np.clip(np.floor(t * top), 0, top - 1).astype(np.int64)
    kl, kh = k0, k0 + 1
    fl = margin(a + w * frac[kl])
    fh = margin(a + w * frac[kh])
    ok_l = (fl >= 0) | (kl == 0)  # the grid's first point counts as feasible (as in largest_true)
    ok_h = fh >= 0
    hit = ok_l & ~ok_h
    if hit.all():  # the usual case: the guess is the transition
        return a + w * frac[kl], a + w * frac[kh], fl, fh
    # bracket over grid indices: klo feasible, khi infeasible (points = beyond the grid), found by
    # galloping away from the guess (steps 1, 2, 4, ...: a missed guess is usually off by a few points)
    klo = np.where(ok_l, np.where(ok_h, kh, kl), kl)
    khi = np.where(ok_l, np.where(ok_h, kh, kh), kl)
    f_klo = np.where(ok_l, np.where(ok_h, fh, fl), fa)
    f_khi = np.where(ok_l, np.where(ok_h, fb, fh), fl)
    up = ok_l & ok_h  # the transition is above kh
    down = ~ok_l  # the transition is below kl
    step = np.ones_like(k0)
    while up.any() or down.any():
        probe = np.where(up, np.minimum(klo + step, points), np.where(down, np.maximum(khi - step, 0), klo))
        edge_up = up & (probe >= points)
        edge_down = down & (probe <= 0)
        fp = margin(a + w * frac[np.clip(probe, 0, top)])
        good = (fp >= 0) & ~edge_up
        # up: a feasible probe raises klo and gallops on; an infeasible one (or the grid's end) closes
        klo = np.where(up & good, probe, klo)
        f_klo = np.where(up & good, fp, f_klo)
        close_up = up & ~good
        khi = np.where(close_up, np.where(edge_up, points, probe), khi)
        f_khi = np.where(close_up, np.where(edge_up, fb, fp), f_khi)
        # down: an infeasible probe lowers khi and gallops on; a feasible one (or the grid's start) closes
        bad_d = down & ~good & ~edge_down
        khi = np.where(bad_d, probe, khi)
        f_khi = np.where(bad_d, fp, f_khi)
        close_down = down & (good | edge_down)
        klo = np.where(close_down, np.where(edge_down, 0, probe), klo)
        f_klo = np.where(close_down, np.where(edge_down, fa, fp), f_klo)
        up, down = up & good, bad_d
        step = step * 2
    while True:
        open_ = khi - klo > 1
        if not open_.any():
            break
        mid = np.where(open_, (klo + khi) // 2, klo)
        fm = margin(a + w * frac[np.minimum(mid, top)])
        good = open_ & (fm >= 0)
        badm = open_ & ~(fm >= 0)
        klo = np.where(good, mid, klo)
        f_klo = np.where(good, fm, f_klo)
        khi = np.where(badm, mid, khi)
        f_khi = np.where(badm, fm, f_khi)
    last = np.minimum(klo, top - 1)
    capped = last != klo
    na, nb = a + w * frac[last], a + w * frac[last + 1]
    fa = np.where(capped, 1.0, f_klo)
    fb = np.where(capped | (khi != last + 1), -1.0, f_khi)
    return na, nb, fa, fb


# --- layout of one group ---------------------------------------------------------------------------
