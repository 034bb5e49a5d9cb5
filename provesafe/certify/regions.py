"""Exact lower bounds of the margins over whole regions of the box (a stage of ``cells.decide``).

A *region* is a product of closed intervals between consecutive one-variable clip thresholds of the problem's
margins (``grid.region_cuts``: the exact rational points where ``Max(0, v - t)``, ``Min(v_max, vL + t)`` and the
like change branch, e.g. the speeds at which the follower or the leader stops within the slot). On a region every
such clip is one of its branches, so each margin is the region's *piece* (``exact.exact_case``), and the root grid
is cut at the same thresholds (``cells.root_edges``), so every root cell lies in exactly one region.

Each piece is bounded below over the whole region by ``exact.lower_bound`` -- exact rational arithmetic only
(monotone corners, the exact pairing / distribution of the clips left, whose decisions are curves through the
region: ``exact.paired_pieces``). A region where every margin's bound is >= 0 proves every root cell inside it
(a lower bound over a box is a lower bound over each sub-box): those cells are ``certified`` with no per-cell
work, method ``exact-region``. The certificate checker does not trust this: it re-bounds each such cell by
itself (``certificate._certified_ok``).
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from fractions import Fraction

import sympy as sp

from . import exact
from .bounds import clip_thresholds
from .margins import Problem

MAX_REGIONS = 64
"""At most this many regions are bounded per problem (the cells of the others are decided one by one)."""

Box = tuple[tuple[Fraction, Fraction], ...]


@dataclass(frozen=True)
class RegionBound:
    """One region and the least exact lower bound [m] of the problem's margins over it (``lower``), with the
    margin it belongs to and, when that bound is a margin's exact minimum, the point where it is attained."""

    box: Box
    lower: Fraction
    label: str
    point: tuple[Fraction, ...] | None


def region_cuts(problem: Problem) -> list[list[Fraction]]:
    """Per cell variable: the box ends and every one-variable clip threshold strictly inside (exact)."""
    out = []
    for (lo, hi), ts in zip(problem.box, clip_thresholds(problem), strict=True):
        out.append(sorted({lo, hi} | {t for t in ts if lo < t < hi}))
    return out


class RegionProver:
    """The regions of one problem, each bounded lazily -- only when a root cell left open by the earlier stages lies
    in it -- and at most *max_regions* of them (deterministic: the cells come in a fixed order)."""

    def __init__(self, problem: Problem, max_regions: int = MAX_REGIONS) -> None:
        self.problem = problem
        self.names = tuple(problem.names)
        self.cuts = region_cuts(problem)
        self.max_regions = max_regions
        self.done: dict[tuple[int, ...], RegionBound | None] = {}

    def region_of(self, cell: Box) -> tuple[int, ...] | None:
        """The index of the region containing *cell* (None if it straddles a cut)."""
        idx = []
        for (lo, hi), cuts in zip(cell, self.cuts, strict=True):
            k = bisect.bisect_right(cuts, lo) - 1
            if k < 0 or k >= len(cuts) - 1 or hi > cuts[k + 1]:
                return None
            idx.append(k)
        return tuple(idx)

    def bound(self, index: tuple[int, ...]) -> RegionBound | None:
        """The region's bound (None: not bounded, over the budget, or a margin outside the exact method)."""
        if index in self.done:
            return self.done[index]
        if len(self.done) >= self.max_regions:
            return None
        box = tuple((self.cuts[d][k], self.cuts[d][k + 1]) for d, k in enumerate(index))
        worst: RegionBound | None = None
        for label, m in self.problem.margins.items():
            try:
                b = exact.lower_bound(exact.exact_case(m, self.names, box), self.names, box)
            except (exact.ExactUnsupported, sp.PolynomialError, TypeError):
                worst = None
                break
            if worst is None or b.lo < worst.lower:
                worst = RegionBound(box, b.lo, label, b.point)
            if worst.lower < 0:
                break
        self.done[index] = worst
        return worst

    def proves(self, cell: Box) -> RegionBound | None:
        """The bound of the region containing *cell* when it is >= 0 for every margin, else None."""
        index = self.region_of(cell)
        if index is None:
            return None
        r = self.bound(index)
        return r if r is not None and r.lower >= 0 else None
