"""The screen of undecided cells: exact counterexamples at their corners and centres.

An ``unknown`` cell claims nothing, but it must not hide a counterexample at the points anyone would test
first. The engine screens every cell still ``unknown`` after ``cells.decide`` (``close_unknown``): the margins
and constraints are evaluated in floats at the corners and the centre of every such cell at once (numpy; the
floats only choose which points to check), and the candidate points of each cell are replayed exactly on the
claim (``replay.replay``), most negative first; a confirmed one makes the cell ``refuted``.

The certificate checker runs the same screen (``hidden_counterexamples``) with a stricter float threshold
(``CHECK_BELOW`` and ``CHECK_ADMISSIBLE`` against the engine's ``ENGINE_BELOW`` / ``ENGINE_ADMISSIBLE``), so every
point the checker confirms the engine has confirmed too: a certificate the engine wrote never fails this test,
while a refuted cell relabelled ``unknown`` (its point removed, or its split subtree collapsed) is caught
whenever a corner or the centre of the relabelled cell is a counterexample. This is a screen, not a proof:
an ``unknown`` cell may still hold counterexamples elsewhere (docs/formats.md#certificate).
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from fractions import Fraction
from typing import Any

import numpy as np

from ..compile import numpy_function
from .margins import Problem

ENGINE_BELOW = -1e-9
"""The engine checks exactly every screened point whose float margin is below this [m]."""
ENGINE_ADMISSIBLE = -1e-9
"""... and whose float constraints are all above this (lenient: float round-off near the boundary)."""
CHECK_BELOW = -1e-6
"""The checker's thresholds are stricter, so its candidates are a subset of the engine's."""
CHECK_ADMISSIBLE = 1e-6

Box = tuple[tuple[Fraction, Fraction], ...]


def screen_points(bounds: Box) -> list[tuple[Fraction, ...]]:
    """The corners and the centre of a cell (exact rationals)."""
    return [*itertools.product(*bounds), tuple((lo + hi) / 2 for lo, hi in bounds)]


def hidden_counterexamples(problem: Problem, cells: Sequence[Box], *, below: float,
                           admissible: float) -> dict[int, dict[str, Any]]:
    """For each cell (by index) whose screen confirms an exact counterexample: the replayed record
    (``replay.replay``) with the exact ``point`` added. The candidates of a cell (float margin below *below*, float
    constraints above *admissible*) are replayed most negative first until one is confirmed, so that whatever the
    stricter checker confirms, the engine has confirmed at the same or an earlier candidate."""
    from .replay import Replayer

    if not cells or not problem.margins:
        return {}
    names = list(problem.names)
    per = 2 ** len(names) + 1
    cols = _float_screen_columns(cells, len(names))
    n = len(cells) * per
    with np.errstate(all="ignore"):
        worst = np.full(n, np.inf)
        label = np.full(n, -1)
        labels = list(problem.margins)
        for li, k in enumerate(labels):
            try:
                vals = np.broadcast_to(np.asarray(numpy_function(problem.margins[k], names)(*cols), dtype=float),
                                       (n,))
            except (TypeError, ValueError, ZeroDivisionError):
                continue
            better = vals < worst
            worst = np.where(better, vals, worst)
            label = np.where(better, li, label)
        ok = np.ones(n, dtype=bool)
        for c in problem.constraints:
            try:
                ok &= np.broadcast_to(np.asarray(numpy_function(c, names)(*cols), dtype=float), (n,)) >= admissible
            except (TypeError, ValueError, ZeroDivisionError):
                continue
    flagged = ok & (worst < below) & (label >= 0)
    out: dict[int, dict[str, Any]] = {}
    replay = Replayer(problem) if flagged.any() else None
    for ci in [int(i) for i in np.flatnonzero(flagged.reshape(len(cells), per).any(axis=1))]:
        pts = screen_points(cells[ci])  # the exact points, only for the cells with a candidate
        idx = sorted((ci * per + j for j in range(per) if flagged[ci * per + j]), key=lambda i: (worst[i], i))
        for i in idx:  # every candidate until one replays: the checker's candidates are a subset of the engine's
            assert replay is not None
            rec = replay(pts[i - ci * per], labels[int(label[i])])
            if rec is not None:
                rec["point"] = pts[i - ci * per]
                out[ci] = rec
                break
    return out


def _float_screen_columns(cells: Sequence[Box], dims: int) -> list[np.ndarray]:
    """Float coordinates of every cell's screen points in ``screen_points`` order (corners, then the centre), one
    column per variable: each cell bound converted once (the floats only rank the points)."""
    lo = np.array([[float(b[0]) for b in c] for c in cells], dtype=float).reshape(len(cells), dims)
    hi = np.array([[float(b[1]) for b in c] for c in cells], dtype=float).reshape(len(cells), dims)
    corners = list(itertools.product((0, 1), repeat=dims))
    per = len(corners) + 1
    out = []
    for j in range(dims):
        col = np.empty((len(cells), per))
        for k, corner in enumerate(corners):
            col[:, k] = hi[:, j] if corner[j] else lo[:, j]
        col[:, -1] = (lo[:, j] + hi[:, j]) / 2
        out.append(col.reshape(-1))
    return out


def close_unknown(problem: Problem, cells: Sequence[Any]) -> int:
    """Mark every ``unknown`` cell whose screen confirms an exact counterexample as ``refuted`` (in place);
    the number of cells changed."""
    from .cells import REFUTED, UNKNOWN

    open_cells = [c for c in cells if c.status == UNKNOWN]
    found = hidden_counterexamples(problem, [c.bounds for c in open_cells], below=ENGINE_BELOW,
                                   admissible=ENGINE_ADMISSIBLE)
    for i, rec in found.items():
        c = open_cells[i]
        c.status, c.method = REFUTED, "exact counterexample (screen of the undecided cells)"
        c.point, c.worst_label = rec["point"], rec["margin"]
        c.margin_at_point = Fraction(rec["value"])
    return len(found)
