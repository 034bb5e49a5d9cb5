"""Exact minimisation of a polynomial of degree <= 2 over a bounded polytope, in rationals.

A ``Region`` is a list of linear constraints ``a . x + b >= 0`` over n variables (exact
``Fraction`` coefficients). ``minimise`` returns the exact minimum of a quadratic ``QPoly`` over
the region and a point where it is attained, by enumerating faces: every vertex (n independent
tight constraints), and for every subset S of the constraints tight at some vertex (|S| < n) the
critical point of the polynomial restricted to the affine hull {a_s . x + b_s = 0, s in S}
(the KKT system grad f = sum lambda_s a_s, a_s . x = -b_s, linear for degree <= 2). The minimum
over a compact polytope is attained in the relative interior of some face F; there it is a
critical point of the restriction to aff(F). When the KKT system of that face is singular the
critical set is an affine set of dimension >= 1 on which f is constant, so the same value is
attained on the relative boundary of F, a lower-dimensional face; the induction ends at the
vertices. Hence the least value among the feasible candidates is the exact minimum.
No floating point is used anywhere.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction

Vec = tuple[Fraction, ...]
Monomial = tuple[int, ...]


class Unsupported(Exception):
    """The input is outside what the exact method handles (degree > 2, unbounded region)."""


@dataclass(frozen=True)
class Linear:
    """The constraint ``coef . x + const >= 0`` with a label for the proofs."""

    coef: Vec
    const: Fraction
    label: str = ""

    def value(self, x: Sequence[Fraction]) -> Fraction:
        return sum((c * xi for c, xi in zip(self.coef, x, strict=True)), self.const)


@dataclass
class QPoly:
    """A polynomial in n variables as {exponent tuple: coefficient} (exact)."""

    n: int
    terms: dict[Monomial, Fraction]

    @property
    def degree(self) -> int:
        return max((sum(m) for m, c in self.terms.items() if c != 0), default=0)

    def value(self, x: Sequence[Fraction]) -> Fraction:
        total = Fraction(0)
        for mono, c in self.terms.items():
            t = c
            for xi, e in zip(x, mono, strict=True):
                if e:
                    t *= xi ** e
            total += t
        return total

    def is_linear(self) -> bool:
        return self.degree <= 1

    def as_linear(self, label: str = "") -> Linear:
        if not self.is_linear():
            raise Unsupported("not linear")
        coef = [Fraction(0)] * self.n
        const = Fraction(0)
        for mono, c in self.terms.items():
            if sum(mono) == 0:
                const += c
            else:
                coef[mono.index(1)] += c
        return Linear(tuple(coef), const, label)

    def gradient_system(self) -> tuple[list[list[Fraction]], list[Fraction]]:
        """(H, g) with grad f(x) = H x + g (degree <= 2)."""
        if self.degree > 2:
            raise Unsupported(f"degree {self.degree} > 2")
        n = self.n
        H = [[Fraction(0)] * n for _ in range(n)]
        g = [Fraction(0)] * n
        for mono, c in self.terms.items():
            if c == 0:
                continue
            idx = [i for i, e in enumerate(mono) for _ in range(e)]
            if len(idx) == 1:
                g[idx[0]] += c
            elif len(idx) == 2:
                i, j = idx
                if i == j:
                    H[i][i] += 2 * c
                else:
                    H[i][j] += c
                    H[j][i] += c
        return H, g


def solve(A: list[list[Fraction]], b: list[Fraction]) -> list[Fraction] | None:
    """The unique solution of the square system A x = b, or None when A is singular (exact)."""
    n = len(A)
    M = [[*row, bi] for row, bi in zip(A, b, strict=True)]
    for col in range(n):
        piv = next((r for r in range(col, n) if M[r][col] != 0), None)
        if piv is None:
            return None
        M[col], M[piv] = M[piv], M[col]
        p = M[col][col]
        rowc = M[col]
        for r in range(n):
            if r != col and M[r][col] != 0:
                f = M[r][col] / p
                rowr = M[r]
                for k in range(col, n + 1):
                    if rowc[k]:
                        rowr[k] -= f * rowc[k]
    return [M[i][n] / M[i][i] for i in range(n)]


@dataclass(frozen=True)
class Vertex:
    point: Vec
    active: frozenset[int]


@dataclass
class Region:
    """A polytope {x : c.value(x) >= 0 for c in constraints} over ``n`` named variables."""

    n: int
    constraints: tuple[Linear, ...]
    _vertices: list[Vertex] | None = field(default=None, repr=False)

    def with_constraint(self, c: Linear) -> Region:
        return Region(self.n, (*self.constraints, c))

    def contains(self, x: Sequence[Fraction]) -> bool:
        return all(c.value(x) >= 0 for c in self.constraints)

    def vertices(self) -> list[Vertex]:
        """All vertices (exact), each with the set of constraints tight there."""
        if self._vertices is not None:
            return self._vertices
        found: dict[Vec, set[int]] = {}
        cons = self.constraints
        for subset in itertools.combinations(range(len(cons)), self.n):
            A = [list(cons[i].coef) for i in subset]
            b = [-cons[i].const for i in subset]
            x = solve(A, b)
            if x is None:
                continue
            pt = tuple(x)
            if pt in found:
                continue
            if all(c.value(pt) >= 0 for c in cons):
                found[pt] = {i for i, c in enumerate(cons) if c.value(pt) == 0}
        self._vertices = [Vertex(p, frozenset(a)) for p, a in sorted(found.items())]
        return self._vertices

    def pruned(self) -> Region:
        """The same polytope without redundant constraints (those tight at no vertex)."""
        verts = self.vertices()
        keep = sorted(set().union(*(v.active for v in verts))) if verts else list(range(len(self.constraints)))
        if len(keep) == len(self.constraints):
            return self
        index = {old: new for new, old in enumerate(keep)}
        out = Region(self.n, tuple(self.constraints[i] for i in keep))
        out._vertices = [Vertex(v.point, frozenset(index[i] for i in v.active)) for v in verts]
        return out

    def is_empty(self) -> bool:
        return not self.vertices()

    def lp_min(self, c: Linear) -> Fraction | None:
        """min of c.value over the region (None if empty); exact, by vertices (bounded region)."""
        vs = self.vertices()
        if not vs:
            return None
        return min(c.value(v.point) for v in vs)

    def check_bounded(self) -> None:
        """Raise Unsupported unless the region is bounded (its recession cone is {0})."""
        cone = [Linear(c.coef, Fraction(0)) for c in self.constraints]
        for i in range(self.n):
            e = tuple(Fraction(1 if j == i else 0) for j in range(self.n))
            cone.append(Linear(e, Fraction(1)))
            cone.append(Linear(tuple(-x for x in e), Fraction(1)))
        for vert in Region(self.n, tuple(cone)).vertices():
            if any(x != 0 for x in vert.point):
                raise Unsupported("the region is unbounded")


@dataclass(frozen=True)
class Minimum:
    """The exact minimum ``value`` of a polynomial over a region and a point attaining it."""

    value: Fraction
    point: Vec
    candidates: int


def minimise(f: QPoly, region: Region) -> Minimum | None:
    """Exact minimum of *f* (degree <= 2) over the bounded *region*; None if the region is empty."""
    verts = region.vertices()
    if not verts:
        return None
    best: tuple[Fraction, Vec] | None = None
    count = 0
    for vert in verts:
        val = f.value(vert.point)
        count += 1
        if best is None or val < best[0]:
            best = (val, vert.point)
    if f.degree >= 1:
        H, g = f.gradient_system()
        n = region.n
        faces: set[frozenset[int]] = set()
        for vert in verts:
            act = sorted(vert.active)
            for k in range(0, min(n, len(act) + 1)):
                for sub in itertools.combinations(act, k):
                    faces.add(frozenset(sub))
        cons = region.constraints
        for face in sorted(faces, key=lambda s: (len(s), sorted(s))):
            S = sorted(face)
            m = len(S)
            # [H  -A^T] [x]   [-g]
            # [A   0  ] [l] = [-b]
            A = [[*H[i], *(-cons[s].coef[i] for s in S)] for i in range(n)]
            A += [[*cons[s].coef, *([Fraction(0)] * m)] for s in S]
            rhs = [-gi for gi in g] + [-cons[s].const for s in S]
            sol = solve(A, rhs)
            if sol is None:
                continue
            x = tuple(sol[:n])
            if not region.contains(x):
                continue
            count += 1
            val = f.value(x)
            if best is None or val < best[0]:
                best = (val, x)
    assert best is not None
    return Minimum(best[0], best[1], count)
