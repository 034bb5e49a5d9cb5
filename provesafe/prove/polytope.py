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


class _Key:
    """A hashable tuple whose hash is computed once (tuples of Fractions rehash on every lookup)."""

    __slots__ = ("hash", "items")

    def __init__(self, items: tuple[object, ...], hashed: int | None = None) -> None:
        self.items = items
        self.hash = hash(items) if hashed is None else hashed

    def __hash__(self) -> int:
        return self.hash

    def __eq__(self, other: object) -> bool:
        return self is other or (isinstance(other, _Key) and self.hash == other.hash and self.items == other.items)


_GEOMETRIES: dict[_Key, _Key] = {}


def _geometry_key(coef: Vec, const: Fraction) -> _Key:
    """The interned key of a constraint's (coef, const): equal geometries share one object, so cache
    lookups by tuples of them compare by identity."""
    key = _Key((coef, const), hash(tuple((c.numerator, c.denominator) for c in (*coef, const))))
    got = _GEOMETRIES.get(key)
    if got is None:
        if len(_GEOMETRIES) > 200000:
            _GEOMETRIES.clear()
        got = _GEOMETRIES[key] = key
    return got


@dataclass(frozen=True)
class Linear:
    """The constraint ``coef . x + const >= 0`` with a label for the proofs."""

    coef: Vec
    const: Fraction
    label: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "_geometry", _geometry_key(self.coef, self.const))
        object.__setattr__(self, "_hash", hash((self._geometry, self.label)))  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return self._hash  # type: ignore[attr-defined,no-any-return]

    @property
    def geometry(self) -> _Key:
        """(coef, const) without the label: what the polytope depends on (hash computed once)."""
        return self._geometry  # type: ignore[attr-defined,no-any-return]

    def value(self, x: Sequence[Fraction]) -> Fraction:
        return sum((c * xi for c, xi in zip(self.coef, x, strict=True)), self.const)


class QPoly:
    """A polynomial in n variables as {exponent tuple: coefficient} (exact).

    ``terms`` holds ``Fraction`` coefficients, ``qterms()`` the same in python-flint's ``fmpq``; either
    may be given, the other is converted on first use (the engine's inner loops work in fmpq)."""

    __slots__ = ("_q", "_terms", "n")

    def __init__(self, n: int, terms: dict[Monomial, Fraction] | None = None, *,
                 qterms: dict[Monomial, fmpq] | None = None) -> None:
        self.n = n
        self._terms = terms if terms is not None or qterms is not None else {}
        self._q = qterms

    @property
    def terms(self) -> dict[Monomial, Fraction]:
        if self._terms is None:
            assert self._q is not None
            self._terms = {m: _f(c) for m, c in self._q.items()}
        return self._terms

    def qterms(self) -> dict[Monomial, fmpq]:
        """The terms with fmpq coefficients."""
        if self._q is None:
            self._q = {m: _q(c) for m, c in self.terms.items()}
        return self._q

    def __eq__(self, other: object) -> bool:
        return isinstance(other, QPoly) and (self.n, self.terms) == (other.n, other.terms)

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"QPoly(n={self.n}, terms={self.terms!r})"

    @property
    def degree(self) -> int:
        items = self._q if self._terms is None else self._terms
        assert items is not None
        return max((sum(m) for m, c in items.items() if c != 0), default=0)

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
        H, g = self._gradient_q()
        return [[_f(x) for x in row] for row in H], [_f(x) for x in g]

    def _gradient_q(self) -> tuple[list[list[fmpq]], list[fmpq]]:
        if self.degree > 2:
            raise Unsupported(f"degree {self.degree} > 2")
        n = self.n
        H = [[_ZERO] * n for _ in range(n)]
        g = [_ZERO] * n
        for mono, c in self.qterms().items():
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
        self.terms = [(c, [(i, e) for i, e in enumerate(m) if e]) for m, c in f.qterms().items() if c != 0]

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


_VERTS: dict[tuple[_Key, ...], tuple[list[Vertex], list[QVec]]] = {}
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
    _parent: Region | None = field(default=None, repr=False)

    def with_constraint(self, c: Linear) -> Region:
        """The region with *c* added (its vertices are found from this region's, see ``_enumerate``)."""
        return Region(self.n, (*self.constraints, c), _parent=self)

    def geometry(self) -> tuple[_Key, ...]:
        """The constraints without their labels (what vertices, faces and minima depend on)."""
        return tuple(c.geometry for c in self.constraints)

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
        key = self.geometry()
        got = _VERTS.get(key)
        if got is None:
            parent = self._parent
            if (parent is not None and len(parent.constraints) + 1 == len(self.constraints)
                    and parent.constraints == self.constraints[:-1]):
                got = self._enumerate_from(parent)
            else:
                got = self._enumerate_fresh()
            if len(_VERTS) > _CACHE_LIMIT:
                _VERTS.clear()
            _VERTS[key] = got
        self._vertices, self._qverts = got
        self._parent = None

    def _enumerate_fresh(self) -> tuple[list[Vertex], list[QVec]]:
        rows, consts = self.qrows()
        m = len(rows)
        points: set[QVec] = set()
        for subset in itertools.combinations(range(m), self.n):
            x = _solve_q([rows[i] for i in subset], [-consts[i] for i in subset])
            if x is not None:
                points.add(x)
        return self._vertex_list(points)

    def _enumerate_from(self, parent: Region) -> tuple[list[Vertex], list[QVec]]:
        """The vertices of parent ∩ {c >= 0} (c: the last constraint) from the parent's vertices.

        A vertex of the new polytope is a vertex of the parent with c >= 0, or a point with c = 0 on an
        edge [v1, v2] of the parent (n independent tight constraints, one of them c, and the parent's
        tight ones of rank n - 1; were c = 0 on the whole edge the point would not be a vertex), with
        c(v1) > 0 for one end. The edge's n - 1 constraints are tight at v1, so the candidates are c
        together with every (n - 1)-subset of the constraints tight at a parent vertex with c > 0. The
        set found is the set ``_enumerate_fresh`` finds (every feasible point with n independent tight
        constraints), so the result is the same."""
        rows, consts = self.qrows()
        row, const = rows[-1], consts[-1]
        points: set[QVec] = set()
        subsets: set[tuple[int, ...]] = set()
        for vert, q in zip(parent.vertices(), parent.qvertices(), strict=True):
            val = _dot(row, q) + const
            if val >= 0:
                points.add(q)
            if val > 0:
                subsets.update(itertools.combinations(sorted(vert.active), self.n - 1))
        last = len(rows) - 1
        for subset in sorted(subsets):
            idx = (*subset, last)
            x = _solve_q([rows[i] for i in idx], [-consts[i] for i in idx])
            if x is not None:
                points.add(x)
        return self._vertex_list(points)

    def _vertex_list(self, points: set[QVec]) -> tuple[list[Vertex], list[QVec]]:
        """The feasible *points* (sorted) with the constraints tight at each."""
        rows, consts = self.qrows()
        m = len(rows)
        found: dict[QVec, frozenset[int]] = {}
        for x in points:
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


_FACES: dict[tuple[_Key, ...], list[list[int]]] = {}


def _faces(region: Region) -> list[list[int]]:
    """Every subset S (|S| < n) of the constraints tight at some vertex, in the order (|S|, S)."""
    key = region.geometry()
    got = _FACES.get(key)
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
        _FACES[key] = got
    return got


_MINIMA: dict[tuple[_Key, tuple[_Key, ...]], Minimum | None] = {}


def minimise(f: QPoly, region: Region) -> Minimum | None:
    """Exact minimum of *f* (degree <= 2) over the bounded *region*; None if the region is empty.

    Remembered per (f, the region's constraints without labels): the result depends on nothing else."""
    key = (_Key(tuple(sorted((m, c) for m, c in f.qterms().items() if c != 0))), region.geometry())
    if key in _MINIMA:
        return _MINIMA[key]
    got = _minimise(f, region)
    if len(_MINIMA) > _CACHE_LIMIT:
        _MINIMA.clear()
    _MINIMA[key] = got
    return got


def _minimise(f: QPoly, region: Region) -> Minimum | None:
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
    # A linear f has H = 0: the KKT matrix [[0, -A_S^T], [A_S, 0]] of a face with |S| < n has rank
    # <= 2|S| < n + |S|, so it is singular on every face and only the vertices are candidates.
    if f.degree >= 2:
        H, g = f._gradient_q()
        n = region.n
        rows, consts = region.qrows()
        # The KKT matrix of face S is nonsingular only if Z^T H Z is (Z: a basis of {x : A_S x = 0}, of
        # dimension >= n - |S|), which needs n - |S| <= rank H: smaller faces are skipped (all singular).
        least = n - fmpq_mat(n, n, [x for row in H for x in row]).rank()
        for S in _faces(region):
            m = len(S)
            if m < least:
                continue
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
