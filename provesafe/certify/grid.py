"""Fast rigorous lower bounds of the margins over a product grid of cells (the first stage of ``cells.decide``).

Why it is sound (every step is a proof, none is a sample):

1. *Regions.* The box is cut, per cell variable, at every one-variable clip threshold of the problem's
   margins (``bounds.clip_thresholds``: the exact rational t where ``Max(0, v - t)`` and the like change
   branch). A region is a product of closed intervals between consecutive thresholds. On a region every
   Max/Min/Abs node of a margin whose sign is fixed there -- decided in exact rational arithmetic (one-variable
   thresholds by comparing rationals, any other node by ``exact.bound`` of its decision expression) --
   equals one of its branches on the whole closed region (at a tie both branches are equal). When every node
   is decided, the margin *is* one polynomial on the region: the branches are expanded term by term into
   polynomials with exact ``Fraction`` coefficients, so terms that cancel cancel exactly (the paper's
   unclipped braking margins become the constant 0, not an interval around 0).
2. *Monotonicity, proved per region.* The partial derivative of that polynomial in each variable is
   bounded over the closed region in exact rational interval arithmetic; lower bound >= 0 proves the margin
   non-decreasing in that variable on the region, upper bound <= 0 non-increasing (a zero derivative proves
   both). A region with an undecided node gets no proof.
3. *Cells.* A grid cell is covered by the closed regions it overlaps with positive volume. If every one of
   them proves the same direction for a variable, the margin -- continuous, being built from polynomials and
   Max/Min/Abs -- is monotone in that variable along every segment parallel to its axis inside the cell
   (monotone on each closed piece of the segment, continuous across the pieces). Moving one variable after
   the other to the proved end, the minimum over the cell is the margin at one known corner (a grid vertex).
4. *Vertex values.* The margin at a vertex is a region's polynomial at that vertex, for any closed region
   that contains the vertex and has a single piece. It is evaluated in outward-rounded float interval
   arithmetic (``interval``; every operation rounds its result at least one ulp outward) over the float
   enclosure of the exact rational vertex, so the lower end is <= the exact value.

A cell without a proof in some variable gets ``-inf`` (the caller decides it another way). Everything per
cell is vectorised numpy (no Python per cell); the per-axis bookkeeping is O(edges) exact rational work, and
the region proofs are done once per problem (``plan_for``).
"""

from __future__ import annotations

import bisect
import functools
import itertools
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np
import sympy as sp

from . import exact
from .bounds import UNDECIDED, case_expr, case_nodes, decision_expr, linear_clip
from .interval import Interval, fraction_enclosure
from .margins import Problem
from .regions import region_cuts

INC, DEC = 1, 2
"""Direction bits per variable: 1 -- proved non-decreasing, 2 -- proved non-increasing (3: constant)."""

Poly = dict[tuple[int, ...], Fraction]


@functools.lru_cache(maxsize=65536)
def _term_poly(term: sp.Expr, names: tuple[str, ...], pattern: tuple[int, ...]) -> tuple[tuple[tuple[int, ...],
                                                                                                Fraction], ...] | None:
    """The term with its nodes decided by *pattern*, as exact polynomial monomials; None: not a polynomial."""
    e = case_expr(term, pattern) if pattern else sp.expand(term)
    if e.has(sp.Max, sp.Min, sp.Abs):
        return None
    by_name = {s.name: s for s in e.free_symbols}  # type: ignore[attr-defined]
    if set(by_name) - set(names):
        return None
    gens = [by_name.get(n, sp.Symbol(f"_unused_{n}")) for n in names]
    try:
        poly = sp.Poly(e, *gens)
    except sp.PolynomialError:
        return None
    out = []
    for mon, c in poly.as_dict().items():
        if not c.is_Rational:
            return None
        out.append((tuple(int(x) for x in mon), Fraction(int(c.p), int(c.q))))
    return tuple(out)


@dataclass(frozen=True)
class _Node:
    """How a case node is decided on a region: a one-variable threshold (dim, t, sign of c) or generically."""

    node: sp.Expr
    dim: int | None
    t: Fraction | None
    positive: bool


@dataclass
class MarginPlan:
    """The region proofs of one margin: per region its polynomial (or None) and direction bits."""

    label: str
    pieces: dict[tuple[int, ...], Poly | None]
    masks: np.ndarray  # shape (R_1, ..., R_d, d), uint8 direction bits


@dataclass
class GridPlan:
    """Region cuts (exact, per axis) and the per-margin region proofs of a problem."""

    names: tuple[str, ...]
    cuts: list[list[Fraction]]
    margins: list[MarginPlan]
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)


def _poly_add(acc: Poly, mons: Sequence[tuple[tuple[int, ...], Fraction]]) -> None:
    for mon, c in mons:
        v = acc.get(mon, Fraction(0)) + c
        if v:
            acc[mon] = v
        else:
            acc.pop(mon, None)


def _fi_pow(lo: Fraction, hi: Fraction, n: int) -> tuple[Fraction, Fraction]:
    if n == 0:
        return Fraction(1), Fraction(1)
    if n % 2 == 1:
        return lo ** n, hi ** n
    a, b = abs(lo), abs(hi)
    m = Fraction(0) if lo <= 0 <= hi else min(a, b)
    return m ** n, max(a, b) ** n


def _poly_bound(poly: Poly, box: Sequence[tuple[Fraction, Fraction]]) -> tuple[Fraction, Fraction]:
    """Exact interval bound of a polynomial over a box (natural extension of the expanded form)."""
    lo = hi = Fraction(0)
    for mon, c in poly.items():
        plo, phi = Fraction(1), Fraction(1)
        for (a, b), e in zip(box, mon, strict=True):
            if e:
                xlo, xhi = _fi_pow(a, b, e)
                p = (plo * xlo, plo * xhi, phi * xlo, phi * xhi)
                plo, phi = min(p), max(p)
        if c >= 0:
            lo, hi = lo + c * plo, hi + c * phi
        else:
            lo, hi = lo + c * phi, hi + c * plo
    return lo, hi


def _derivative(poly: Poly, j: int) -> Poly:
    out: Poly = {}
    for mon, c in poly.items():
        if mon[j]:
            m = list(mon)
            m[j] -= 1
            out[tuple(m)] = out.get(tuple(m), Fraction(0)) + c * mon[j]
    return {m: c for m, c in out.items() if c}


def _directions(poly: Poly, box: Sequence[tuple[Fraction, Fraction]]) -> list[int]:
    bits = []
    for j in range(len(box)):
        g = _derivative(poly, j)
        if not g:
            bits.append(INC | DEC)
            continue
        lo, hi = _poly_bound(g, box)
        bits.append((INC if lo >= 0 else 0) | (DEC if hi <= 0 else 0))
    return bits


def _assemble(terms: Sequence[sp.Expr], term_nodes: Sequence[tuple[int, ...]], names: tuple[str, ...],
              pattern: tuple[int, ...]) -> Poly | None:
    """The margin under a full case pattern as one exact polynomial (None: some term is not polynomial)."""
    poly: Poly = {}
    for t, tn in zip(terms, term_nodes, strict=True):
        mons = _term_poly(t, names, tuple(pattern[i] for i in tn))
        if mons is None:
            return None
        _poly_add(poly, mons)
    return poly


def _margin_plan(label: str, expr: sp.Expr, names: tuple[str, ...], cuts: list[list[Fraction]]) -> MarginPlan:
    nodes = case_nodes(expr)
    info = []
    for n in nodes:
        lin = linear_clip(decision_expr(n), names)
        info.append(_Node(n, *lin) if lin else _Node(n, None, None, True))
    terms = sp.Add.make_args(expr)
    term_nodes = [tuple(nodes.index(n) for n in case_nodes(t)) for t in terms]
    shape = tuple(len(c) - 1 for c in cuts)
    masks = np.zeros((*shape, len(names)), dtype=np.uint8)
    pieces: dict[tuple[int, ...], Poly | None] = {}
    by_pattern: dict[tuple[int, ...], Poly | None] = {}
    for ridx in itertools.product(*(range(s) for s in shape)):
        box = [(cuts[d][i], cuts[d][i + 1]) for d, i in enumerate(ridx)]
        env = None
        pattern = []
        for nd in info:
            if nd.dim is not None and nd.t is not None:
                a, b = box[nd.dim]
                above = 0 if nd.positive else 1  # decision expr >= 0 when x >= t (c > 0)
                pattern.append(above if a >= nd.t else (1 - above) if b <= nd.t else UNDECIDED)
                continue
            if env is None:
                env = exact.env_of(names, box)
            try:
                d = exact.bound(decision_expr(nd.node), env)
            except exact.ExactUnsupported:
                pattern.append(UNDECIDED)
                continue
            pattern.append(0 if d.lo >= 0 else 1 if d.hi <= 0 else UNDECIDED)
        if UNDECIDED in pattern:
            pieces[ridx] = None
            continue
        key = tuple(pattern)
        if key not in by_pattern:
            by_pattern[key] = _assemble(terms, term_nodes, names, key)
        poly = by_pattern[key]
        pieces[ridx] = poly
        if poly is not None:
            masks[ridx] = _directions(poly, box)
    return MarginPlan(label, pieces, masks)


_PLANS: dict[str, GridPlan] = {}


def _branches(expr: sp.Expr) -> list[sp.Expr]:
    """The arguments of a top-level Max (recursively): the margin is >= each of them, so the largest of their
    lower bounds is a lower bound of the margin (``lower_bounds`` combines them so); else [expr]."""
    if isinstance(expr, sp.Max):
        return [b for a in expr.args for b in _branches(a)]
    return [expr]


def plan_for(problem: Problem) -> GridPlan:
    """The region proofs of *problem* (cached by the problem's fingerprint)."""
    fp = problem.fingerprint()
    plan = _PLANS.get(fp)
    if plan is None:
        t0 = time.perf_counter()
        names = tuple(problem.names)
        cuts = region_cuts(problem)
        margins = [_margin_plan(k, b, names, cuts) for k, m in problem.margins.items() for b in _branches(m)]
        plan = _PLANS[fp] = GridPlan(names, cuts, margins, time.perf_counter() - t0)
    return plan


@dataclass
class _Axis:
    """Per-axis bookkeeping of a grid: edge enclosures, region blocks of the edges, region spans of the cells."""

    lo: np.ndarray
    hi: np.ndarray
    blocks: list[tuple[int, int]]  # per region: the slice of edges lying in the closed region
    first: np.ndarray  # per cell: the first region it overlaps (positive length)
    last: np.ndarray  # per cell: the last one


def _axis(edges: Sequence[Fraction], cuts: Sequence[Fraction]) -> _Axis:
    enc = [fraction_enclosure(e) for e in edges]
    lo = np.array([a for a, _ in enc])
    hi = np.array([b for _, b in enc])
    blocks = [(bisect.bisect_left(edges, cuts[r]), bisect.bisect_right(edges, cuts[r + 1]))
              for r in range(len(cuts) - 1)]
    inner = list(cuts[1:-1])
    first = np.array([bisect.bisect_right(inner, edges[i]) for i in range(len(edges) - 1)], dtype=np.intp)
    last = np.array([bisect.bisect_left(inner, edges[i + 1]) for i in range(len(edges) - 1)], dtype=np.intp)
    return _Axis(lo, hi, blocks, first, last)


def _vertex_values(mp: MarginPlan, axes: list[_Axis]) -> np.ndarray:
    """Lower bounds of the margin at every grid vertex (-inf where no region gives a single piece).

    Constant pieces fill their block; the other pieces are evaluated together: every monomial of their
    common basis once over the enclosures of all their vertices, times the enclosure of each region's exact
    coefficient, summed -- all in outward-rounded interval arithmetic (``interval``)."""
    shape = tuple(len(a.lo) for a in axes)
    out = np.full(shape, -np.inf)
    d = len(axes)
    zero = (0,) * d
    flat_idx: list[np.ndarray] = []
    region_of: list[np.ndarray] = []
    polys: list[Poly] = []
    for ridx, poly in mp.pieces.items():
        if poly is None:
            continue
        sl = tuple(slice(*axes[k].blocks[r]) for k, r in enumerate(ridx))
        if any(s.start >= s.stop for s in sl):
            continue
        if not poly or (len(poly) == 1 and zero in poly):
            const = fraction_enclosure(poly[zero])[0] if poly else 0.0
            out[sl] = np.maximum(out[sl], const)
            continue
        grid_idx = np.ix_(*(np.arange(s.start, s.stop) for s in sl))
        flat = np.ravel_multi_index(np.broadcast_arrays(*grid_idx), shape).ravel()
        flat_idx.append(flat)
        region_of.append(np.full(flat.size, len(polys), dtype=np.intp))
        polys.append(poly)
    if not polys:
        return out
    idx = np.concatenate(flat_idx)
    reg = np.concatenate(region_of)
    coords = np.unravel_index(idx, shape)
    xs = [Interval(axes[k].lo[coords[k]], axes[k].hi[coords[k]]) for k in range(d)]
    basis = sorted({m for p in polys for m in p})
    total: Interval | None = None
    for mon in basis:
        term: Interval | None = None
        for k, e in enumerate(mon):
            if e:
                x = xs[k].power(e)
                term = x if term is None else term * x
        enc = [fraction_enclosure(p.get(mon, Fraction(0))) for p in polys]
        c = Interval(np.array([a for a, _ in enc])[reg], np.array([b for _, b in enc])[reg])
        part = c if term is None else c * term
        total = part if total is None else total + part
    assert total is not None
    flat_out = out.reshape(-1)
    np.maximum.at(flat_out, idx, total.lo)
    return out


def _corner_tables(d: int, strides: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every packed direction code (2 bits per variable): the flat offset of the minimising corner from the
    cell's lowest vertex, and whether every variable has a proved direction."""
    codes = np.arange(1 << (2 * d))
    offset = np.zeros(codes.size, dtype=np.intp)
    valid = np.ones(codes.size, dtype=bool)
    for k in range(d):
        bits = (codes >> (2 * k)) & 3
        valid &= bits != 0
        offset += np.where((bits & INC) != 0, 0, 1) * strides[k]
    return offset, valid


def lower_bounds(plan: GridPlan, edges: Sequence[Sequence[Fraction]]) -> dict[str, np.ndarray]:
    """Per margin: rigorous lower bounds over every cell of the product grid of *edges* (exact, sorted, spanning
    the problem's box), shape (n_1, ..., n_d) with n_k = len(edges[k]) - 1; ``-inf`` where nothing was proved."""
    d = len(plan.names)
    for e, c in zip(edges, plan.cuts, strict=True):
        if not e or e[0] < c[0] or e[-1] > c[-1] or any(x >= y for x, y in itertools.pairwise(e)):
            raise ValueError("grid edges must be increasing and lie inside the problem's box")
    axes = [_axis(list(e), c) for e, c in zip(edges, plan.cuts, strict=True)]
    ncell = tuple(len(a.first) for a in axes)
    vshape = tuple(len(a.lo) for a in axes)
    strides = np.array([int(np.prod(vshape[k + 1:])) for k in range(d)], dtype=np.intp)
    offset, valid_code = _corner_tables(d, strides)
    base = np.zeros(ncell, dtype=np.intp)
    for k in range(d):
        shp = [1] * d
        shp[k] = ncell[k]
        base = base + np.arange(ncell[k], dtype=np.intp).reshape(shp) * strides[k]
    out: dict[str, np.ndarray] = {}
    for mp in plan.margins:
        code = np.zeros(mp.masks.shape[:-1], dtype=np.uint8)
        for k in range(d):
            code |= mp.masks[..., k] << (2 * k)
        for k, a in enumerate(axes):  # region axis k -> cell axis k: AND over the regions each cell overlaps
            acc = None
            for o in range(int((a.last - a.first).max()) + 1 if len(a.first) else 1):
                part = np.take(code, np.minimum(a.first + o, a.last), axis=k)
                acc = part if acc is None else acc & part
            assert acc is not None
            code = acc
        values = _vertex_values(mp, axes).reshape(-1)
        lb = values[base + offset[code]]
        bound = np.where(valid_code[code], lb, -np.inf)
        out[mp.label] = bound if mp.label not in out else np.maximum(out[mp.label], bound)
    return out


__all__ = ["DEC", "INC", "GridPlan", "MarginPlan", "lower_bounds", "plan_for", "region_cuts"]
