"""Cells of a box and the adaptive decision of a problem over them.

A cell is a closed box with exact rational bounds; its ``path`` (the root-grid index and the list
of splits) lets a checker rebuild its bounds and confirm that the cells tile the box.

Deciding a cell (``decide``):
0. on the root grid (a product grid), ``grid``: the margins' monotonicity is proved per region between the
   clip thresholds (exact rational arithmetic), so a cell's minimum is one corner value, bounded with outward
   rounding; a cell whose corner bound is >= 0 for every margin is ``certified`` (see ``grid`` for why); a root
   cell left open whose whole region (between the one-variable clip thresholds) has an exact lower bound >= 0
   for every margin is ``certified`` too (``regions``, method ``exact-region``);
1. vectorised float interval bounds of every margin, case-split per cell (``bounds``): a cell whose
   lower bound is >= 0 for every margin is ``certified``; a cell on which some constraint fails
   everywhere is ``vacuous`` (no admissible state);
2. the margins still open get an exact rational lower bound (``exact.lower_bound``: monotone
   corners, exact intervals; then ``exact.split_certifies``: the cell split along its undecided clips, each
   case region closed by factor signs); all >= 0: ``certified``;
3. exact evaluation at the corners, the centre, the exact minimising corner and a float minimiser
   (a suggestion only): an admissible point with an exact margin < 0 makes the cell ``refuted``;
4. otherwise the cell is split (at a clip threshold inside it, else at the midpoint of its widest
   side) until the depth limit, then it is ``unknown``; also ``unknown`` (with the reason): a cell whose
   open margins and undecided curved clips stayed the same for ``STALL_LIMIT`` splits, and cells beyond the
   exact-stage budget ``MAX_EXACT_CELLS`` (both deterministic: no wall clock involved).
A float screen of each open cell's corners and centre comes first: the most negative float point is checked
exactly and, if it is an exact counterexample, the cell is ``refuted`` at once (the floats only choose
which points to check).
Refuted cells are split too (to ``refine`` levels) so the refuted volume shrinks around the
counterexamples.
"""

from __future__ import annotations

import functools
import itertools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from ..compile import exact_function, numpy_function, to_fraction
from . import exact, grid
from .bounds import UNDECIDED, case_nodes, clip_thresholds, decision_expr, linear_threshold, margin_bounds
from .interval import Interval, fraction_enclosure
from .margins import Problem
from .regions import RegionProver

ExactCell = tuple[tuple[Fraction, Fraction], ...]
CERTIFIED, REFUTED, UNKNOWN, VACUOUS = "certified", "refuted", "unknown", "vacuous"

MAX_EXACT_CELLS = 2500
"""Default budget of cells per problem that enter the exact stage (see ``decide``)."""


@dataclass
class Cell:
    """One leaf cell: exact bounds, its path in the split tree, and its decision."""

    bounds: ExactCell
    root: tuple[int, ...]
    splits: tuple[tuple[int, Fraction, int], ...] = ()
    status: str = UNKNOWN
    lower: float | None = None
    method: str = ""
    point: tuple[Fraction, ...] | None = None
    margin_at_point: Fraction | None = None
    worst_label: str | None = None
    signature: tuple[Any, ...] | None = None
    """What kept the parent open (open margins and their undecided case nodes); see ``STALL_LIMIT``."""
    stall: int = 0
    """How many consecutive splits left that unchanged."""

    @property
    def depth(self) -> int:
        return len(self.splits)

    def volume(self) -> Fraction:
        out = Fraction(1)
        for lo, hi in self.bounds:
            out *= hi - lo
        return out

    def split(self, dim: int, at: Fraction) -> tuple[Cell, Cell]:
        lo, hi = self.bounds[dim]
        left = tuple((lo, at) if i == dim else b for i, b in enumerate(self.bounds))
        right = tuple((at, hi) if i == dim else b for i, b in enumerate(self.bounds))
        return (Cell(left, self.root, (*self.splits, (dim, at, 0)), signature=self.signature, stall=self.stall),
                Cell(right, self.root, (*self.splits, (dim, at, 1)), signature=self.signature, stall=self.stall))


def uniform_edges(lo: Fraction, hi: Fraction, n: int) -> list[Fraction]:
    return [lo + (hi - lo) * Fraction(k, n) for k in range(n + 1)]


def root_edges(problem: Problem, counts: Sequence[int]) -> list[list[Fraction]]:
    """Root-grid edges per dimension: a uniform grid plus every clip threshold inside the box, so
    that on each root cell every one-variable clip has a fixed branch."""
    edges = []
    for (lo, hi), n, ts in zip(problem.box, counts, clip_thresholds(problem), strict=True):
        pts = set(uniform_edges(lo, hi, n)) | {t for t in ts if lo < t < hi}
        edges.append(sorted(pts))
    return edges


def root_grid(edges: Sequence[Sequence[Fraction]]) -> list[Cell]:
    """The product grid of the given edges (exact bounds)."""
    out = []
    for idx in itertools.product(*(range(len(e) - 1) for e in edges)):
        out.append(Cell(tuple((edges[d][i], edges[d][i + 1]) for d, i in enumerate(idx)), tuple(idx)))
    return out


def enclosure(cells: Sequence[Cell], names: Sequence[str]) -> dict[str, Interval]:
    """Float intervals enclosing the exact cell bounds (outward rounded)."""
    n, d = len(cells), len(names)
    lo = np.empty((n, d))
    hi = np.empty((n, d))
    cache: dict[Fraction, tuple[float, float]] = {}
    for i, c in enumerate(cells):
        for j, (a, b) in enumerate(c.bounds):
            ea = cache.get(a) or cache.setdefault(a, fraction_enclosure(a))
            eb = cache.get(b) or cache.setdefault(b, fraction_enclosure(b))
            lo[i, j] = ea[0]
            hi[i, j] = eb[1]
    return {name: Interval(lo[:, j], hi[:, j]) for j, name in enumerate(names)}


@dataclass
class Decision:
    """The outcome of one problem over its box."""

    cells: list[Cell]
    edges: list[list[Fraction]] = field(default_factory=list)
    counterexamples: list[dict[str, Any]] = field(default_factory=list)
    worst: tuple[Fraction, tuple[Fraction, ...], str] | None = None
    unsupported: list[str] = field(default_factory=list)
    truncated: bool = False
    timed_out: bool = False
    exact_cells: int = 0
    exact_budget_hit: bool = False


def _corners(cell: ExactCell) -> list[tuple[Fraction, ...]]:
    return list(itertools.product(*cell))


def _centre(cell: ExactCell) -> tuple[Fraction, ...]:
    return tuple((lo + hi) / 2 for lo, hi in cell)


def _float_minimiser(fn: Any, cell: ExactCell) -> tuple[Fraction, ...] | None:
    """A float guess of the minimiser of *fn* over *cell* (grid search, then L-BFGS-B): a suggestion."""
    try:
        axes = [np.linspace(float(lo), float(hi), 5) for lo, hi in cell]
        mesh = np.meshgrid(*axes, indexing="ij")
        vals = np.asarray(fn(*mesh), dtype=float) * np.ones(mesh[0].shape)
        k = np.unravel_index(int(np.nanargmin(vals)), vals.shape)
        x0 = np.array([axes[d][k[d]] for d in range(len(cell))])
        from scipy.optimize import minimize

        res = minimize(lambda x: float(fn(*x)), x0, method="L-BFGS-B",
                       bounds=[(float(lo), float(hi)) for lo, hi in cell], options={"maxiter": 40})
        x = res.x if np.all(np.isfinite(res.x)) else x0
    except Exception:  # a suggestion only: any failure just means no extra candidate
        return None
    return tuple(min(max(Fraction(float(xi)), lo), hi) for xi, (lo, hi) in zip(x, cell, strict=True))


def _split_choice(problem: Problem, cell: Cell, open_exprs: list[sp.Expr]) -> tuple[int, Fraction]:
    """Split at an exact clip threshold inside the cell when there is one, else bisect the widest side."""
    names = problem.names
    for e in open_exprs:
        for node in case_nodes(e):
            found = linear_threshold(decision_expr(node), names)
            if found is None:
                continue
            dim, t = found
            lo, hi = cell.bounds[dim]
            if lo < t < hi:
                return dim, t
    widths = [(hi - lo) / (bhi - blo) if bhi > blo else Fraction(0)
              for (lo, hi), (blo, bhi) in zip(cell.bounds, problem.box, strict=True)]
    dim = max(range(len(widths)), key=lambda i: widths[i])
    lo, hi = cell.bounds[dim]
    return dim, (lo + hi) / 2


class _Exact:
    """Exact evaluators of a problem's margins and constraints (cached per problem)."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        names = list(problem.names)
        self.margins = {k: exact_function(m, names) for k, m in problem.margins.items()}
        self.constraints = [exact_function(c, names) for c in problem.constraints]
        self.floats = {k: numpy_function(m, names) for k, m in problem.margins.items()}
        self.constraint_floats = [numpy_function(c, names) for c in problem.constraints]
        self._pieces: dict[sp.Expr, Any] = {}

    def admissible(self, point: tuple[Fraction, ...]) -> bool:
        return all(_rational(c(*point)) >= 0 for c in self.constraints)

    def piece(self, expr: sp.Expr, point: tuple[Fraction, ...]) -> Fraction:
        fn = self._pieces.get(expr)
        if fn is None:
            fn = self._pieces[expr] = exact_function(expr, list(self.problem.names))
        return _rational(fn(*point))

    def margin(self, label: str, point: tuple[Fraction, ...]) -> Fraction:
        return _rational(self.margins[label](*point))


def _rational(x: Any) -> Fraction:
    """``compile.to_fraction``, with an irrational value reported as outside the exact method."""
    try:
        return to_fraction(x)
    except TypeError:
        raise exact.ExactUnsupported(f"value {x} is not rational") from None


def decide(problem: Problem, counts: Sequence[int], depth: int, *, refine: int | None = None,
           max_cells: int = 50_000, edges: Sequence[Sequence[Fraction]] | None = None,
           deadline: float | None = None, max_exact: int = MAX_EXACT_CELLS,
           progress: Callable[[int, int], None] | None = None, use_regions: bool = True) -> Decision:
    """Decide *problem* over its box (see the module docstring).

    deadline: a ``time.monotonic()`` instant after which every cell not yet decided is ``unknown``
    ("time budget exhausted"); None (the default) keeps the run deterministic. max_exact: how many cells may
    enter the exact rational stage (the costly per-cell Python path); later ones are ``unknown`` with that
    reason -- deterministic, since the cells are processed in a fixed order. progress: called now and then with
    (cells decided, cells still to go) for a progress display (it does not change the result). use_regions: the
    root cells the grid stage leaves open are certified when their whole region is proved (``regions``).
    """
    refine = depth if refine is None else refine
    ex = _Exact(problem)
    names = problem.names
    labels = list(problem.margins)
    edges = [list(e) for e in edges] if edges is not None else root_edges(problem, counts)
    work = root_grid(edges)
    out = Decision(cells=[], edges=edges)
    total = len(work)
    fast = _fast_stage(problem, edges)
    if fast is None and use_regions:
        fast = {k: np.full(len(work), -np.inf) for k in labels}
    prover = RegionProver(problem) if use_regions else None
    seen_regions: set[tuple[tuple[Fraction, Fraction], ...]] = set()
    while work:
        env = enclosure(work, names)
        from .bounds import constraint_upper

        vacuous = constraint_upper(problem.constraints, env)
        if fast is not None:  # root grid: cells whose proved-monotone corner bound is >= 0 are certified
            flo = np.minimum.reduce([fast[k] for k in labels]) if labels else np.zeros(len(work))
            keep: list[int] = []
            for i, cell in enumerate(work):
                if not vacuous[i] and flo[i] >= 0:
                    cell.status, cell.method, cell.lower = CERTIFIED, "monotone-corner", float(flo[i])
                    out.cells.append(cell)
                    continue
                if prover is not None and deadline is not None and time.monotonic() > deadline:
                    prover = None  # out of time: the cells left go on (and the loop below stops them)
                region = None if vacuous[i] or prover is None else prover.proves(cell.bounds)
                if region is not None:  # the margins' exact bound over the cell's whole region is >= 0
                    cell.status, cell.method, cell.lower = CERTIFIED, "exact-region", _down_float(region.lower)
                    out.cells.append(cell)
                    if region.box not in seen_regions:  # its exact corner values: the worst margin found
                        seen_regions.add(region.box)
                        _search(ex, labels, _corners(region.box), out, {}, exact_all=True)
                    continue
                keep.append(i)
            certified_idx = [i for i in range(len(work)) if not vacuous[i] and flo[i] >= 0]
            if certified_idx:  # the least corner bound: its exact corner values are the worst margin found
                low = min(certified_idx, key=lambda i: flo[i])
                _search(ex, labels, _corners(work[low].bounds), out, {}, exact_all=True)
            fast_rest = {k: fast[k][keep] for k in labels}
            work = [work[i] for i in keep]
            vacuous = vacuous[keep]
            env = {n: Interval(iv.lo[keep], iv.hi[keep]) for n, iv in env.items()}
            fast = None
        else:
            fast_rest = None
        if deadline is not None and time.monotonic() > deadline and work:
            # out of time before this level's interval bounds (the costliest vectorised step): the rest is unknown
            for rest in work:
                rest.status, rest.method = UNKNOWN, "time budget exhausted"
                out.cells.append(rest)
            out.truncated = True
            out.timed_out = True
            return out
        mb = {k: margin_bounds(problem.margins[k], env) for k in labels}
        if fast_rest is not None:
            for k in labels:
                mb[k].lo = np.maximum(mb[k].lo, fast_rest[k])
        nxt: list[Cell] = []
        for i, cell in enumerate(work):
            if progress is not None and i % 64 == 0:
                progress(len(out.cells), len(work) - i + len(nxt))
            if deadline is not None and time.monotonic() > deadline:
                for rest in [*work[i:], *nxt]:
                    rest.status, rest.method = UNKNOWN, "time budget exhausted"
                    out.cells.append(rest)
                out.truncated = True
                out.timed_out = True
                return out
            if vacuous[i]:
                cell.status, cell.method = VACUOUS, "a constraint fails on the whole cell"
                out.cells.append(cell)
                continue
            lows = {k: float(mb[k].lo[i]) for k in labels}
            open_labels = [k for k in labels if not lows[k] >= 0]
            if open_labels:  # a float screen of the corners and the centre, then the exact check of the worst
                quick = _search(ex, open_labels, [*_corners(cell.bounds), _centre(cell.bounds)], out, {},
                                below=-SCREEN_TOL)
                if quick is not None:
                    cell.status, cell.method = REFUTED, "exact counterexample"
                    cell.point, cell.margin_at_point, cell.worst_label = quick
                    cell.lower = min(lows.values())
                    if cell.depth < refine and total < max_cells:
                        exprs = [exact.exact_case(problem.margins[k], names, cell.bounds) for k in open_labels]
                        dim, at = _split_choice(problem, cell, exprs)
                        nxt.extend(cell.split(dim, at))
                        total += 1
                    else:
                        out.cells.append(cell)
                    continue
            if open_labels and out.exact_cells >= max_exact:
                cell.status, cell.method = UNKNOWN, (
                    f"exact-stage budget exhausted ({max_exact} cells per problem): not bounded exactly")
                cell.lower = min(lows.values())
                out.truncated = True
                out.exact_budget_hit = True
                out.cells.append(cell)
                continue
            if open_labels:
                out.exact_cells += 1
            method = "float-interval"
            open_exprs: list[sp.Expr] = []
            candidates: list[tuple[Fraction, ...]] = []
            still_open = []
            pieces: dict[str, sp.Expr] = {}
            for k in open_labels:
                try:
                    e = exact.exact_case(problem.margins[k], names, cell.bounds)
                    b = exact.lower_bound(e, names, cell.bounds)
                except exact.ExactUnsupported as exc:
                    out.unsupported.append(str(exc))
                    still_open.append(k)
                    open_exprs.append(e)
                    continue
                if b.lo < 0 and cell.stall == 0 and exact.split_certifies(e, names, cell.bounds):
                    b = exact.ExactBound(Fraction(0), None, "case-split-signs")
                if b.lo >= 0:
                    method = "exact-bound" if b.method != "case-split-signs" else "exact-case-split"
                    lows[k] = max(lows[k], _down_float(b.lo))
                    if (b.point is not None and (out.worst is None or b.lo < out.worst[0])
                            and ex.admissible(b.point)):
                        out.worst = (b.lo, b.point, k)  # the exact minimum of the piece, attained at a corner
                    continue
                if b.point is not None:
                    candidates.append(b.point)
                still_open.append(k)
                open_exprs.append(e)
                pieces[k] = e
            cell.lower = min(lows.values()) if lows else None
            if not still_open:
                cell.status, cell.method = CERTIFIED, method
                out.cells.append(cell)
                continue
            # exact search for a counterexample
            pts = [*candidates, *_corners(cell.bounds), _centre(cell.bounds)]
            if cell.depth >= depth:
                for k in still_open:
                    guess = _float_minimiser(ex.floats[k], cell.bounds)
                    if guess is not None:
                        pts.append(guess)
            found = _search(ex, still_open, pts, out, pieces)
            if found is not None:
                cell.status, cell.method = REFUTED, "exact counterexample"
                cell.point, cell.margin_at_point, cell.worst_label = found
            sig = _signature(still_open, open_exprs)
            if found is None and sig is not None and sig == cell.signature:
                cell.stall += 1
            else:
                cell.stall = 0
            cell.signature = sig
            stalled = found is None and cell.stall >= STALL_LIMIT
            can_split = (cell.depth < (refine if found is not None else depth) and total < max_cells
                         and not stalled)
            if can_split:
                dim, at = _split_choice(problem, cell, open_exprs)
                nxt.extend(cell.split(dim, at))
                total += 1
                continue
            if found is None:
                if stalled and cell.depth < depth:
                    cell.status, cell.method = UNKNOWN, (
                        f"no progress in {STALL_LIMIT} splits: the margin stays undecided where the case node(s) "
                        f"{_node_text(sig)} change branch on a curve through the cell (interval bounds "
                        "cannot separate a margin that is 0 or nearly 0 there)")
                else:
                    cell.status, cell.method = UNKNOWN, (
                        "depth limit reached" if cell.depth >= depth else "cell budget exhausted")
                    if cell.depth < depth:
                        out.truncated = True
            out.cells.append(cell)
        work = nxt
    return out


STALL_LIMIT = 3
"""A cell is not split further (it is ``unknown``, with the reason) when the same margins stayed open with the
same undecided multi-variable case nodes for this many consecutive splits: splitting along a curve where a clip
changes branch and the margin is ~0 only multiplies cells (2^depth per root cell on the curve) without
deciding any. Deterministic: it depends on the cells only, never on time."""


def _signature(labels: Sequence[str], exprs: Sequence[sp.Expr]) -> tuple[Any, ...] | None:
    """The open margins and their undecided case nodes that are not one-variable thresholds; None if there
    are none (then a split can still fix a clip at a threshold and is progress)."""
    nodes = frozenset(n for e in exprs for n in case_nodes(e) if len(n.free_symbols) > 1)
    if not nodes:
        return None
    return (frozenset(labels), nodes)


@functools.lru_cache(maxsize=1024)
def _node_text(sig: tuple[Any, ...] | None) -> str:
    nodes = list(sig[1]) if sig else []
    first = str(min(nodes, key=sp.count_ops)) if nodes else ""
    more = f" (+{len(nodes) - 1} more)" if len(nodes) > 1 else ""
    return (first if len(first) <= 120 else first[:117] + "...") + more


def _fast_stage(problem: Problem, edges: Sequence[Sequence[Fraction]]) -> dict[str, np.ndarray] | None:
    """Lower bounds of every margin over the root grid from ``grid`` (monotonicity proved per region, then one
    outward-rounded corner value per cell), flattened in the root-grid order; None when it does not apply."""
    try:
        plan = grid.plan_for(problem)
        bounds = grid.lower_bounds(plan, edges)
    except (sp.PolynomialError, exact.ExactUnsupported, ValueError, TypeError):
        return None
    return {k: b.reshape(-1) for k, b in bounds.items()}


def _down_float(x: Fraction) -> float:
    return fraction_enclosure(x)[0]


def _search(ex: _Exact, labels: list[str], points: list[tuple[Fraction, ...]], out: Decision,
            pieces: dict[str, sp.Expr], exact_all: bool = False,
            below: float | None = None) -> tuple[tuple[Fraction, ...], Fraction, str] | None:
    """The admissible point with the least exact margin < 0 among the few most promising *points*, if any.

    The points are ranked by a float evaluation (a suggestion only); the ones whose float margin is below
    *below* (default ``SCREEN_TOL``; at most ``SCREEN_POINTS`` of them; all with *exact_all*) are checked exactly --
    admissibility and margins in rational arithmetic -- so nothing here rests on the floats. pieces: the
    margins simplified on the cell (equal to them on the cell, cheaper to evaluate); every counterexample is
    replayed on the original claim afterwards.
    """
    pts = list(dict.fromkeys(points))
    if not pts:
        return None
    chosen = pts if exact_all else _screen(ex, labels, pts, SCREEN_TOL if below is None else below)
    best: tuple[tuple[Fraction, ...], Fraction, str] | None = None
    for p in chosen:
        try:
            if not ex.admissible(p):
                continue
            for k in labels:
                m = ex.piece(pieces[k], p) if k in pieces else ex.margin(k, p)
                if out.worst is None or m < out.worst[0]:
                    out.worst = (m, p, k)
                if m < 0 and (best is None or m < best[1]):
                    best = (p, m, k)
        except exact.ExactUnsupported:
            continue
        if best is not None and below is not None:  # the quick screen stops at its first exact counterexample
            break
    return best


SCREEN_TOL = 1e-9
"""Float margins [m] below this are checked exactly (float rounding of margins near 0 is far below it)."""
SCREEN_POINTS = 4


def _screen(ex: _Exact, labels: list[str], pts: list[tuple[Fraction, ...]], below: float) -> list[tuple[Fraction, ...]]:
    """The points worth an exact check: float-admissible (within SCREEN_TOL) with float margin < *below*, least
    float margin first."""
    cols = [np.array([float(p[j]) for p in pts]) for j in range(len(pts[0]))]
    try:
        with np.errstate(all="ignore"):
            worst = np.full(len(pts), np.inf)
            for k in labels:
                worst = np.minimum(worst, np.broadcast_to(np.asarray(ex.floats[k](*cols), dtype=float), worst.shape))
            ok = np.ones(len(pts), dtype=bool)
            for c in ex.constraint_floats:
                ok &= np.broadcast_to(np.asarray(c(*cols), dtype=float), ok.shape) >= -SCREEN_TOL
    except (TypeError, ValueError, ZeroDivisionError):  # no float evaluator: check every point exactly
        return pts
    order = [int(i) for i in np.argsort(worst, kind="stable") if ok[i] and worst[i] < below]
    return [pts[i] for i in order[:SCREEN_POINTS]]


def undecided_nodes(expr: sp.Expr, pattern: tuple[int, ...]) -> list[sp.Expr]:
    return [n for n, d in zip(case_nodes(expr), pattern, strict=True) if d == UNDECIDED]
