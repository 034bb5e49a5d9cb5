"""Solver-free first moves of MPC (5): the largest feasible first move by vectorised grid refinement (floats)
or exact bisection (``Fraction``); valid for monotone models, where the feasible first moves are [lower, u*]
and u is feasible iff "u, then maximal braking" is."""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction

import numpy as np

from ..ball import certainly
from .model import HorizonModel

GRID_POINTS = 257
GRID_ROUNDS = 5
EXACT_DEPTH = 40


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
    """The largest u found by exact bisection with pred(u) true (pred monotone); None if pred(lo) fails.

    With enclosures (``ball.Ball`` state), pred(lo) must be decided (``ball.Undecided`` propagates: the replay
    cannot tell whether any move is allowed); elsewhere an undecided pred counts as false, so the answer
    is always a u for which pred is known to hold."""
    if not pred(lo):
        return None
    if certainly(lambda: pred(hi)):
        return hi
    a, b = lo, hi
    for _ in range(depth):
        mid = (a + b) / 2
        if certainly(lambda: pred(mid)):  # noqa: B023 -- evaluated at once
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
        if certainly(lambda: ok(cand)):
            return cand
    return largest_true_exact(ok, lo, hi)
