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

Speed: the arithmetic runs in python-flint's exact rationals (``fmpq``, ``fmpq_mat.solve``), which
are exact like ``Fraction`` but an order of magnitude faster; inputs and results stay ``Fraction``
(converted at the boundary, so every reported number is the same exact rational). Vertex sets are
remembered per constraint list and boundedness per list of constraint directions.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from fractions import Fraction

from flint import fmpq, fmpq_mat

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


QVec = tuple[fmpq, ...]
_ZERO = fmpq(0)


def _q(x: Fraction) -> fmpq:
    return fmpq(x.numerator, x.denominator)


def _f(x: fmpq) -> Fraction:
    return Fraction(int(x.p), int(x.q))


def solve(A: list[list[Fraction]], b: list[Fraction]) -> list[Fraction] | None:
    """The unique solution of the square system A x = b, or None when A is singular (exact)."""
    x = _solve_q([[_q(a) for a in row] for row in A], [_q(bi) for bi in b])
    return None if x is None else [_f(xi) for xi in x]


def _solve_q(A: Sequence[Sequence[fmpq]], b: Sequence[fmpq]) -> QVec | None:
    n = len(A)
    try:
        x = fmpq_mat(n, n, [a for row in A for a in row]).solve(fmpq_mat(n, 1, list(b)))
    except ZeroDivisionError:  # singular
        return None
    return tuple(x.entries())


def _dot(row: Sequence[fmpq], x: Sequence[fmpq]) -> fmpq:
    total = _ZERO
    for c, xi in zip(row, x, strict=True):
        if c:
            total += c * xi
    return total


class _QPolyQ:
    """A QPoly in fmpq for fast exact evaluation."""

    __slots__ = ("terms",)

    def __init__(self, f: QPoly) -> None:
        self.terms = [(_q(c), [(i, e) for i, e in enumerate(m) if e]) for m, c in f.terms.items() if c != 0]

    def value(self, x: Sequence[fmpq]) -> fmpq:
        total = _ZERO
        for c, factors in self.terms:
            t = c
            for i, e in factors:
                t = t * x[i] if e == 1 else t * x[i] ** e
            total += t
        return total


@dataclass(frozen=True)
class Vertex:
    point: Vec
    active: frozenset[int]


_VERTS: dict[tuple[Linear, ...], tuple[list[Vertex], list[QVec]]] = {}
_BOUNDED: dict[tuple[Vec, ...], bool] = {}
_CACHE_LIMIT = 100000


@dataclass
class Region:
    """A polytope {x : c.value(x) >= 0 for c in constraints} over ``n`` named variables."""

    n: int
    constraints: tuple[Linear, ...]
    _vertices: list[Vertex] | None = field(default=None, repr=False)
    _qverts: list[QVec] | None = field(default=None, repr=False)
    _rows: tuple[list[QVec], list[fmpq]] | None = field(default=None, repr=False)

    def with_constraint(self, c: Linear) -> Region:
        return Region(self.n, (*self.constraints, c))

    def qrows(self) -> tuple[list[QVec], list[fmpq]]:
        """The constraints as fmpq rows and constants."""
        if self._rows is None:
            self._rows = ([tuple(_q(a) for a in c.coef) for c in self.constraints],
                          [_q(c.const) for c in self.constraints])
        return self._rows

    def contains(self, x: Sequence[Fraction]) -> bool:
        return self._contains_q(tuple(_q(xi) for xi in x))

    def _contains_q(self, x: Sequence[fmpq]) -> bool:
        rows, consts = self.qrows()
        return all(_dot(r, x) + b >= 0 for r, b in zip(rows, consts, strict=True))

    def vertices(self) -> list[Vertex]:
        """All vertices (exact), each with the set of constraints tight there."""
        if self._vertices is None:
            self._enumerate()
        assert self._vertices is not None
        return self._vertices

    def qvertices(self) -> list[QVec]:
        """The vertices' points in fmpq (same order as ``vertices``)."""
        if self._qverts is None:
            self._enumerate()
        assert self._qverts is not None
        return self._qverts

    def _enumerate(self) -> None:
        got = _VERTS.get(self.constraints)
        if got is None:
            got = self._enumerate_fresh()
            if len(_VERTS) > _CACHE_LIMIT:
                _VERTS.clear()
            _VERTS[self.constraints] = got
        self._vertices, self._qverts = got

    def _enumerate_fresh(self) -> tuple[list[Vertex], list[QVec]]:
        found: dict[QVec, frozenset[int]] = {}
        rows, consts = self.qrows()
        m = len(rows)
        seen: set[QVec] = set()
        for subset in itertools.combinations(range(m), self.n):
            x = _solve_q([rows[i] for i in subset], [-consts[i] for i in subset])
            if x is None or x in seen:
                continue
            seen.add(x)
            vals = [_dot(rows[i], x) + consts[i] for i in range(m)]
            if all(v >= 0 for v in vals):
                found[x] = frozenset(i for i, v in enumerate(vals) if v == 0)
        ordered = sorted(found.items())
        return ([Vertex(tuple(_f(xi) for xi in p), a) for p, a in ordered], [p for p, _ in ordered])

    def pruned(self) -> Region:
        """The same polytope without redundant constraints (those tight at no vertex)."""
        verts = self.vertices()
        keep = sorted(set().union(*(v.active for v in verts))) if verts else list(range(len(self.constraints)))
        if len(keep) == len(self.constraints):
            return self
        index = {old: new for new, old in enumerate(keep)}
        out = Region(self.n, tuple(self.constraints[i] for i in keep))
        out._vertices = [Vertex(v.point, frozenset(index[i] for i in v.active)) for v in verts]
        out._qverts = self.qvertices()
        return out

    def is_empty(self) -> bool:
        return not self.vertices()

    def lp_min(self, c: Linear) -> Fraction | None:
        """min of c.value over the region (None if empty); exact, by vertices (bounded region)."""
        vs = self.qvertices()
        if not vs:
            return None
        row = tuple(_q(a) for a in c.coef)
        const = _q(c.const)
        return _f(min(_dot(row, v) + const for v in vs))

    def check_bounded(self) -> None:
        """Raise Unsupported unless the region is bounded (its recession cone is {0})."""
        key = tuple(c.coef for c in self.constraints)
        ok = _BOUNDED.get(key)
        if ok is None:
            cone = [Linear(c.coef, Fraction(0)) for c in self.constraints]
            for i in range(self.n):
                e = tuple(Fraction(1 if j == i else 0) for j in range(self.n))
                cone.append(Linear(e, Fraction(1)))
                cone.append(Linear(tuple(-x for x in e), Fraction(1)))
            ok = not any(any(x != 0 for x in vert.point) for vert in Region(self.n, tuple(cone)).vertices())
            _BOUNDED[key] = ok
        if not ok:
            raise Unsupported("the region is unbounded")


@dataclass(frozen=True)
class Minimum:
    """The exact minimum ``value`` of a polynomial over a region and a point attaining it."""

    value: Fraction
    point: Vec
    candidates: int


_FACES: dict[tuple[Linear, ...], list[list[int]]] = {}


def _faces(region: Region) -> list[list[int]]:
    """Every subset S (|S| < n) of the constraints tight at some vertex, in the order (|S|, S)."""
    got = _FACES.get(region.constraints)
    if got is None:
        n = region.n
        faces: set[frozenset[int]] = set()
        for vert in region.vertices():
            act = sorted(vert.active)
            for k in range(0, min(n, len(act) + 1)):
                for sub in itertools.combinations(act, k):
                    faces.add(frozenset(sub))
        got = [sorted(s) for s in sorted(faces, key=lambda s: (len(s), sorted(s)))]
        if len(_FACES) > _CACHE_LIMIT:
            _FACES.clear()
        _FACES[region.constraints] = got
    return got


def minimise(f: QPoly, region: Region) -> Minimum | None:
    """Exact minimum of *f* (degree <= 2) over the bounded *region*; None if the region is empty."""
    qverts = region.qvertices()
    if not qverts:
        return None
    fq = _QPolyQ(f)
    best: tuple[fmpq, QVec] | None = None
    count = 0
    for pt in qverts:
        val = fq.value(pt)
        count += 1
        if best is None or val < best[0]:
            best = (val, pt)
    if f.degree >= 1:
        Hf, gf = f.gradient_system()
        H = [[_q(x) for x in row] for row in Hf]
        g = [_q(x) for x in gf]
        n = region.n
        rows, consts = region.qrows()
        for S in _faces(region):
            m = len(S)
            # [H  -A^T] [x]   [-g]
            # [A   0  ] [l] = [-b]
            A = [[*H[i], *(-rows[s][i] for s in S)] for i in range(n)]
            A += [[*rows[s], *([_ZERO] * m)] for s in S]
            rhs = [-gi for gi in g] + [-consts[s] for s in S]
            sol = _solve_q(A, rhs)
            if sol is None:
                continue
            x = sol[:n]
            if not region._contains_q(x):
                continue
            count += 1
            val = fq.value(x)
            if best is None or val < best[0]:
                best = (val, x)
    assert best is not None
    return Minimum(_f(best[0]), tuple(_f(xi) for xi in best[1]), count)
