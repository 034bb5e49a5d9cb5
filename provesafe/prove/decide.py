"""Decide a ``Claim`` with concrete parameters exactly: proved, violated at a point, or unknown.

Procedure (see ``docs`` in proofs/): (1) eliminate ``gap``: every constraint that involves it
must read ``gap - L >= 0`` and every margin ``gap + rest``; the worst gap is max_i L_i, so a
margin becomes max_i (L_i + rest). (2) ``max``/``min`` whose arguments are linear in the state
("linear atoms", e.g. the clipping max(0, v + a h)) are removed by splitting the region into
the pieces where each argument is the largest (exact LP prunes empty pieces and skips splits
whose sign is fixed). (3) Every other ``max``/``min`` is moved into lattice normal form:
a margin is min over clauses of max over disjuncts; margin >= 0 iff every clause holds, a clause
holds where at least one disjunct is >= 0. (4) On each piece every disjunct is a polynomial of
degree <= 2 minimised exactly over the polytope (``polytope.minimise``). A clause is proved on
a piece when one disjunct's minimum is >= 0; a linear disjunct that fails somewhere splits the
piece; a point where all disjuncts are negative is a violation. Anything else is unknown.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import sympy as sp
from flint import fmpq

from ..claims import Claim
from ..compile import exact_function
from ..vocabulary import SYM
from .lattice import cnf as lattice_cnf
from .memo import sstr
from .polytope import Linear, Minimum, QPoly, Region, Unsupported, minimise

GAP = SYM["gap"]


@dataclass
class Disjunct:
    """One alternative of a clause: the polynomial (with linear atoms) and whether it must be > 0."""

    expr: sp.Expr
    strict: bool = False


Clause = list[Disjunct]


@dataclass
class Leaf:
    """One piece of the case split and what was found there."""

    margin: str
    pieces: list[str]
    status: str  # proved | violated | unknown
    minimum: Fraction | None = None
    where: dict[str, Fraction] | None = None
    polynomial: str = ""


@dataclass
class Decision:
    """The outcome for one claim: ``proved`` / ``violated`` (with ``point``) / ``unknown``."""

    status: str
    reason: str
    point: dict[str, Fraction] | None = None
    margin_label: str | None = None
    margin_value: Fraction | None = None
    leaves: list[Leaf] = field(default_factory=list)
    min_value: Fraction | None = None
    min_where: dict[str, Fraction] | None = None
    simplified: dict[str, str] = field(default_factory=dict)
    exprs: dict[str, sp.Expr] = field(default_factory=dict, repr=False)
    gap_bounds: list[str] = field(default_factory=list)
    n_leaves: int = 0

    @property
    def latex(self) -> dict[str, str]:
        """The simplified margins in LaTeX (computed on demand: sympy's printer is slow)."""
        return {k: sp.latex(e) for k, e in self.exprs.items()}

    def summary(self) -> dict[str, Any]:
        return {"status": self.status, "reason": self.reason, "leaves": self.n_leaves,
                "min_value": None if self.min_value is None else _fs(self.min_value),
                "min_where": None if self.min_where is None else {k: _fs(v) for k, v in self.min_where.items()}}


def _fs(x: Fraction) -> str:
    return str(x.numerator) if x.denominator == 1 else f"{x.numerator}/{x.denominator}"


# -- expression analysis -------------------------------------------------------------------------

_IS_POLY: dict[tuple[sp.Basic, tuple[sp.Symbol, ...], int | None], bool] = {}
_QPOLY: dict[tuple[sp.Basic, tuple[sp.Symbol, ...]], dict[tuple[int, ...], Fraction] | str] = {}


def _is_poly(e: sp.Expr, syms: tuple[sp.Symbol, ...], max_deg: int | None = None) -> bool:
    """Whether *e* is a polynomial in *syms* with rational coefficients (of degree <= max_deg); remembered."""
    key = (e, syms, max_deg)
    got = _IS_POLY.get(key)
    if got is None:
        if len(_IS_POLY) > 200000:
            _IS_POLY.clear()
        got = _IS_POLY[key] = _is_poly_fresh(e, syms, max_deg)
    return got


def _is_poly_fresh(e: sp.Expr, syms: tuple[sp.Symbol, ...], max_deg: int | None) -> bool:
    if e.has(sp.Max, sp.Min):
        return False
    try:
        p = sp.Poly(e, *syms)
    except sp.PolynomialError:
        return False
    if any(not c.is_Rational for c in p.coeffs()):
        return False
    return max_deg is None or p.total_degree() <= max_deg


def _is_linear_atom(e: sp.Basic, syms: tuple[sp.Symbol, ...]) -> bool:
    return isinstance(e, (sp.Max, sp.Min)) and all(_is_poly(a, syms, 1) for a in e.args)


def _cnf(e: sp.Expr, syms: tuple[sp.Symbol, ...]) -> list[list[sp.Expr]]:
    """Lattice normal form (prove/lattice.py), keeping a max/min of linear arguments as a polytope atom."""
    return lattice_cnf(e, is_atom=lambda m: _is_linear_atom(m, syms), is_constant=lambda f: bool(f.is_number),
                       sign=lambda k: 0 if k == 0 else (1 if k > 0 else -1))


def _atoms(e: sp.Basic, syms: tuple[sp.Symbol, ...], out: dict[sp.Basic, None]) -> None:
    if _is_linear_atom(e, syms):
        out[e] = None
        return
    for a in e.args:
        _atoms(a, syms, out)


def _qpoly(e: sp.Expr, syms: tuple[sp.Symbol, ...]) -> QPoly:
    """*e* as a QPoly in *syms* (exact coefficients); remembered per (expression, symbols)."""
    key = (e, syms)
    got = _QPOLY.get(key)
    if got is None:
        if len(_QPOLY) > 200000:
            _QPOLY.clear()
        try:
            got = _qpoly_terms(e, syms)
        except Unsupported as exc:
            got = str(exc)
        _QPOLY[key] = got
    if isinstance(got, str):
        raise Unsupported(got)
    return QPoly(len(syms), dict(got))


def _qpoly_atoms(e: sp.Expr, syms: tuple[sp.Symbol, ...], atoms: tuple[sp.Basic, ...], rep: dict[sp.Basic, sp.Basic],
                 allsyms: tuple[sp.Symbol, ...]) -> QPoly:
    """``_qpoly(e.xreplace(rep), allsyms)``: *e* as a polynomial in the symbols and the atoms (each atom
    replaced by its dummy in *rep*), read directly from *e* when the converter applies."""
    direct = _terms_of(e, (*syms, *atoms))
    if direct is not None:
        return QPoly(len(allsyms), dict(direct))
    return _qpoly(e.xreplace(rep), allsyms)


def _qpoly_terms(e: sp.Expr, syms: tuple[sp.Symbol, ...]) -> dict[tuple[int, ...], Fraction]:
    direct = _terms_of(e, syms)
    if direct is not None:
        return direct
    p = sp.Poly(sp.expand(e), *syms)
    terms: dict[tuple[int, ...], Fraction] = {}
    for mono, c in p.terms():
        if not c.is_Rational:
            raise Unsupported(f"non-rational coefficient {c}")
        terms[tuple(int(m) for m in mono)] = Fraction(int(c.p), int(c.q))
    return terms


_TERMS: dict[tuple[sp.Basic, tuple[sp.Basic, ...]], Terms | None] = {}


def _terms_of(e: sp.Expr, gens: tuple[sp.Basic, ...]) -> Terms | None:
    """The polynomial *e* in the generators *gens* (symbols, or whole subexpressions such as a linear
    atom, matched structurally as ``xreplace`` matches them) as exact terms, in the order
    ``sympy.Poly(...).terms()`` lists them; None where the small converter does not apply (a
    non-rational number, another symbol, a negative power, ...): the caller then asks sympy."""
    key = (e, gens)
    if key in _TERMS:
        return _TERMS[key]
    index = {g: i for i, g in enumerate(gens)}
    memo: dict[sp.Basic, Terms | None] = {}
    got = _terms_rec(e, index, len(gens), memo)
    if got is not None:
        zero = (0,) * len(gens)
        got = dict(sorted(((m, c) for m, c in got.items() if c != 0), reverse=True)) or {zero: Fraction(0)}
    if len(_TERMS) > 200000:
        _TERMS.clear()
    _TERMS[key] = got
    return got


def _terms_rec(e: sp.Basic, index: dict[sp.Basic, int], n: int, memo: dict[sp.Basic, Terms | None]) -> Terms | None:
    if e in memo:
        return memo[e]
    out: Terms | None
    if e in index:
        mono = [0] * n
        mono[index[e]] = 1
        out = {tuple(mono): Fraction(1)}
    elif e.is_Rational:
        out = {(0,) * n: Fraction(int(e.p), int(e.q))}  # type: ignore[attr-defined]
    elif e.is_Add:
        out = {}
        for a in e.args:
            t = _terms_rec(a, index, n, memo)
            if t is None:
                out = None
                break
            for m, c in t.items():
                out[m] = out.get(m, Fraction(0)) + c
    elif e.is_Mul:
        out = {(0,) * n: Fraction(1)}
        for a in e.args:
            t = _terms_rec(a, index, n, memo)
            if t is None:
                out = None
                break
            out = _mul(out, t)
    elif e.is_Pow and e.exp.is_Integer and int(e.exp) >= 0:  # type: ignore[attr-defined]
        base = _terms_rec(e.base, index, n, memo)  # type: ignore[attr-defined]
        out = None
        if base is not None:
            out = {(0,) * n: Fraction(1)}
            for _ in range(int(e.exp)):  # type: ignore[attr-defined]
                out = _mul(out, base)
    else:
        out = None
    memo[e] = out
    return out


Terms = dict[tuple[int, ...], Fraction]


def _mul(a: Terms, b: Terms) -> Terms:
    r: Terms = {}
    for ma, ca in a.items():
        for mb, cb in b.items():
            m = tuple(x + y for x, y in zip(ma, mb, strict=True))
            r[m] = r.get(m, Fraction(0)) + ca * cb
    return r


class _Composer:
    """f(x, z) with z_j (indices >= n: the atoms) replaced by linear polynomials in x, for one
    polynomial and many choices of the atoms' linear pieces.

    The terms are grouped by the atoms they contain; each group's expansion is remembered per
    choice of those atoms' pieces (identified by their number), so a leaf of the case split
    only adds up expansions shared with its neighbours. Exact: the same sums in another order.
    """

    def __init__(self, f: QPoly, n: int) -> None:
        self.n = n
        groups: dict[tuple[tuple[int, int], ...], QTerms] = {}
        for mono, c in f.qterms().items():
            support = tuple((n + j, e) for j, e in enumerate(mono[n:]) if e)
            g = groups.setdefault(support, {})
            xm = tuple(mono[:n])
            g[xm] = g.get(xm, _QZERO) + c
        self.groups = list(groups.items())
        self.memo: dict[tuple[int, tuple[int, ...]], QTerms] = {}

    def compose(self, subs: dict[int, QPoly], which: dict[int, int]) -> QPoly:
        """f with atom j replaced by ``subs[j]``, the piece number ``which[j]`` of that atom."""
        n = self.n
        out: QTerms = {}
        for gi, (support, terms) in enumerate(self.groups):
            key = (gi, tuple(which[j] for j, _ in support))
            expanded = self.memo.get(key)
            if expanded is None:
                expanded = dict(terms)
                for j, e in support:
                    for _ in range(e):
                        expanded = _mul_q(expanded, subs[j].qterms())
                self.memo[key] = expanded
            for m, cc in expanded.items():
                got = out.get(m)
                out[m] = cc if got is None else got + cc
        zero = (0,) * n
        out = {m: c for m, c in out.items() if c != 0} or {zero: _QZERO}
        return QPoly(n, qterms=out)


QTerms = dict[tuple[int, ...], fmpq]
_QZERO = fmpq(0)


def _mul_q(a: QTerms, b: QTerms) -> QTerms:
    r: QTerms = {}
    for ma, ca in a.items():
        for mb, cb in b.items():
            m = tuple(x + y for x, y in zip(ma, mb, strict=True))
            got = r.get(m)
            r[m] = ca * cb if got is None else got + ca * cb
    return r


# -- the decision ----------------------------------------------------------------------------------

@dataclass
class _Prepared:
    names: tuple[str, ...]
    syms: tuple[sp.Symbol, ...]
    region: Region
    gap_bounds: list[tuple[sp.Expr, bool, str]]
    margins: dict[str, list[Clause]]
    cache: dict[tuple[Linear, ...], Region] = field(default_factory=dict)

    def add(self, region: Region, lin: Linear) -> Region:
        """region + lin (pruned of redundant constraints), cached by its constraint list."""
        key = (*region.constraints, lin)
        got = self.cache.get(key)
        if got is None:
            got = region.with_constraint(lin)
            if not got.is_empty():
                got = got.pruned()
            self.cache[key] = got
        return got


def prepare(claim: Claim, *, strict: bool = False) -> _Prepared:
    """Gap elimination, region construction and lattice normal form (raises Unsupported)."""
    syms = tuple(s for s in claim.variables if s != GAP)
    has_gap = GAP in claim.variables
    bounds: list[tuple[sp.Expr, bool, str]] = []
    cons: list[Linear] = []
    for b in claim.constraints:
        e = b.expr
        if has_gap and e.has(GAP):
            rest = sp.expand(e - GAP) if not e.has(sp.Max, sp.Min) else e - GAP
            if rest.has(GAP) or sp.simplify(sp.diff(e, GAP) - 1) != 0:
                raise Unsupported(f"constraint {b.label!r} is not of the form gap - L >= 0")
            bounds.append((-rest, b.strict, b.label))
            continue
        if not _is_poly(e, syms, 1):
            raise Unsupported(f"constraint {b.label!r} is not linear in {', '.join(map(str, syms))}")
        lin = _qpoly(e, syms).as_linear(b.label)
        cons.append(lin)
    if has_gap and not bounds:
        raise Unsupported("gap has no lower bound")
    region = Region(len(syms), tuple(cons))
    region.check_bounded()
    margins: dict[str, list[Clause]] = {}
    for label, m in claim.margins.items():
        if has_gap:
            rest = m - GAP
            if rest.has(GAP):
                rest = sp.expand(rest)
            if rest.has(GAP):
                raise Unsupported(f"margin {label} is not gap + (terms free of gap)")
            clauses: list[Clause] = []
            per_bound = []
            for L, bstrict, _ in bounds:
                cl = _cnf(L + rest, syms)
                per_bound.append([[Disjunct(x, strict and not bstrict) for x in c] for c in cl])
            # max over bounds of (min over clauses): distribute
            for combo in itertools.product(*per_bound):
                clauses.append([d for c in combo for d in c])
        else:
            clauses = [[Disjunct(x, strict) for x in c] for c in _cnf(m, syms)]
        margins[label] = clauses
    return _Prepared(tuple(str(s) for s in syms), syms, region, bounds, margins)


def decide(claim: Claim, *, strict: bool = False, stop_at_first: bool = True, max_leaves: int = 200000) -> Decision:
    """Decide *claim* (parameters already substituted). ``strict``: every margin must be > 0.

    A claim left ``unknown`` is decided again after its curved clips that switch on a straight line are
    rewritten exactly as linear ones (``factorsplit.linearise``, an identity on the admissible set)."""
    dec = _decide(claim, strict=strict, stop_at_first=stop_at_first, max_leaves=max_leaves)
    if dec.status != "unknown":
        return dec
    from .factorsplit import linearise

    alt = linearise(claim)
    if alt is None:
        return dec
    dec2 = _decide(alt[0], strict=strict, stop_at_first=stop_at_first, max_leaves=max_leaves)
    if dec2.status == "unknown":
        return dec
    dec2.reason = (f"{dec2.reason}, after splitting at the line where each curved clip switches: "
                   + "; ".join(alt[1]))
    return dec2


def _decide(claim: Claim, *, strict: bool = False, stop_at_first: bool = True, max_leaves: int = 200000) -> Decision:
    try:
        prep = prepare(claim, strict=strict)
    except Unsupported as exc:
        return Decision("unknown", f"outside the exact method: {exc}")
    dec = Decision("proved", "", gap_bounds=[f"{lab}: gap >= {sstr(L)}" for L, _, lab in prep.gap_bounds])
    for label, m in claim.margins.items():
        simp = m if m.has(sp.Max, sp.Min) else sp.expand(m)
        dec.simplified[label] = sstr(simp)
        dec.exprs[label] = simp
    unknown_reason = ""
    for label, clauses in prep.margins.items():
        try:
            res = _decide_margin(label, clauses, prep, dec, stop_at_first, max_leaves)
        except Unsupported as exc:
            unknown_reason = f"margin {label}: {exc}"
            continue
        if res == "violated":
            dec.status = "violated"
            if stop_at_first:
                break
        elif res == "unknown" and not unknown_reason:
            unknown_reason = f"margin {label}: no disjunct proved and no common violation found on some piece"
    if dec.status != "violated" and unknown_reason:
        dec.status = "unknown"
        dec.reason = unknown_reason
    elif dec.status == "proved":
        low = _fs(dec.min_value or Fraction(0))
        dec.reason = f"every margin >= 0 on all {dec.n_leaves} pieces (exact minimum {low})"
    return dec


def _decide_margin(label: str, clauses: list[Clause], prep: _Prepared, dec: Decision, stop: bool,
                   max_leaves: int) -> str:
    syms = prep.syms
    n = len(syms)
    atoms_d: dict[sp.Basic, None] = {}
    for cl in clauses:
        for d in cl:
            _atoms(d.expr, syms, atoms_d)
    atoms = list(atoms_d)
    zs = tuple(sp.Dummy(f"z{j}") for j in range(len(atoms)))
    allsyms = syms + zs
    rep = dict(zip(atoms, zs, strict=True))
    qclauses = [[(_qpoly_atoms(d.expr, syms, tuple(atoms), rep, allsyms), d.strict, d.expr) for d in cl]
                for cl in clauses]
    composers = [[_Composer(q, n) if len(q.terms) and q.n > n else None for q, _, _ in qcl] for qcl in qclauses]
    atom_args = [[_qpoly(a, syms) for a in atom.args] for atom in atoms]
    atom_strs = [[sstr(a) for a in atom.args] for atom in atoms]
    used: set[int] = set()
    for qcl in qclauses:
        for q, _, _ in qcl:
            for mono in q.terms:
                used |= {j for j, e in enumerate(mono[n:]) if e}
    order = [j for j in range(len(atoms)) if j in used]
    outcome = "proved"

    def leaf(region: Region, choice: dict[int, int], pieces: list[str]) -> str:
        nonlocal outcome
        dec.n_leaves += 1
        if dec.n_leaves > max_leaves:
            raise Unsupported(f"more than {max_leaves} pieces")
        subs = {n + j: atom_args[j][i] for j, i in choice.items()}
        which = {n + j: i for j, i in choice.items()}
        result = "proved"
        for cl, comps in zip(qclauses, composers, strict=True):
            polys = [(comp.compose(subs, which) if comp is not None else QPoly(n, dict(q.terms)), s)
                     for (q, s, _), comp in zip(cl, comps, strict=True)]
            r = _clause(label, region, polys, pieces, prep, dec)
            if r == "violated":
                return "violated"
            if r == "unknown":
                result = "unknown"
        return result

    atom_lins: dict[int, list[list[Linear]]] = {}  # per atom, per branch i: "arg i is the largest/least" pieces
    for j in order:
        is_max = isinstance(atoms[j], sp.Max)
        args = atom_args[j]
        atom_lins[j] = [[(_sub(ai, ak) if is_max else _sub(ak, ai)).as_linear(
                            f"{atom_strs[j][i]} {'>=' if is_max else '<='} {atom_strs[j][kk]}")
                         for kk, ak in enumerate(args) if kk != i] for i, ai in enumerate(args)]

    def dfs(k: int, region: Region, choice: dict[int, int], pieces: list[str]) -> str:
        if k == len(order):
            return leaf(region, choice, pieces)
        j = order[k]
        args = atom_args[j]
        result = "proved"
        for i in range(len(args)):
            reg = region
            extra: list[str] = []
            empty = False
            for lin in atom_lins[j][i]:
                lo = reg.lp_min(lin)
                if lo is None:
                    empty = True
                    break
                if lo >= 0:
                    continue
                reg = prep.add(reg, lin)
                extra.append(lin.label)
                if reg.is_empty():
                    empty = True
                    break
            if empty:
                continue
            r = dfs(k + 1, reg, {**choice, j: i}, pieces + extra)
            if r == "violated":
                return "violated"
            if r == "unknown":
                result = "unknown"
        return result

    outcome = dfs(0, prep.region, {}, [])
    return outcome


def _sub(a: QPoly, b: QPoly) -> QPoly:
    t = dict(a.terms)
    for m, c in b.terms.items():
        t[m] = t.get(m, Fraction(0)) - c
    return QPoly(a.n, t)


def _to_expr(q: QPoly, syms: tuple[sp.Symbol, ...]) -> sp.Expr:
    return sp.Add(*[sp.Rational(c.numerator, c.denominator) * sp.Mul(*[s ** e for s, e in zip(syms, m, strict=True)])
                    for m, c in sorted(q.terms.items()) if c != 0])


def _clause(label: str, region: Region, polys: list[tuple[QPoly, bool]], pieces: list[str], prep: _Prepared,
            dec: Decision, removed: tuple[tuple[QPoly, bool], ...] = ()) -> str:
    names = prep.names
    mins: list[Minimum] = []
    for q, s in polys:
        if q.degree > 2:
            raise Unsupported(f"degree {q.degree} > 2 on a piece")
        mn = minimise(q, region)
        if mn is None:
            return "proved"  # empty piece
        if mn.value > 0 or (mn.value == 0 and not s):
            _record(dec, label, pieces, "proved", mn, names, q, prep.syms)
            return "proved"
        mins.append(mn)
    for idx, (q, _s) in enumerate(polys):
        if q.is_linear() and len(polys) > 1:
            neg = _sub(QPoly(q.n, {}), q).as_linear(f"{_fmt(q, prep.names)} <= 0")
            sub_region = prep.add(region, neg)
            if sub_region.is_empty():
                return "proved"
            rest = [p for k, p in enumerate(polys) if k != idx]
            return _clause(label, sub_region, rest, [*pieces, neg.label], prep, dec,
                           (*removed, polys[idx]))
    candidates = [mn.point for mn in mins]
    if len(polys) > 1:
        total = QPoly(region.n, {})
        for q, _ in polys:
            total = _sub(total, _sub(QPoly(q.n, {}), q))
        msum = minimise(total, region)
        if msum is not None:
            candidates.append(msum.point)
        candidates += [vt.point for vt in region.vertices()]
    for point in candidates:
        x = _violating(point, region, polys, removed)
        mn = mins[0]
        if x is not None:
            worst = max(q.value(x) for q, _ in polys)
            rec = Minimum(worst, x, mn.candidates)
            _record(dec, label, pieces, "violated", rec, names, polys[0][0], prep.syms)
            if dec.point is None:
                dec.point = dict(zip(names, x, strict=True))
                dec.margin_label = label
                dec.margin_value = worst
            return "violated"
    _record(dec, label, pieces, "unknown", mins[0], names, polys[0][0], prep.syms)
    return "unknown"


def _fmt(q: QPoly, names: tuple[str, ...]) -> str:
    """A readable form of a polynomial, without sympy (fast)."""
    parts = []
    for mono, c in sorted(q.qterms().items(), reverse=True):
        if c == 0:
            continue
        var = "*".join(f"{n}^{e}" if e > 1 else n for n, e in zip(names, mono, strict=True) if e)
        text = str(c.p) if c.q == 1 else f"{c.p}/{c.q}"
        parts.append(f"{text}{'*' + var if var else ''}")
    return " + ".join(parts) or "0"


def _bad(q: QPoly, s: bool, x: tuple[Fraction, ...]) -> bool:
    val = q.value(x)
    return val < 0 or (s and val <= 0)


def _violating(x: tuple[Fraction, ...], region: Region, polys: list[tuple[QPoly, bool]],
               removed: tuple[tuple[QPoly, bool], ...]) -> tuple[Fraction, ...] | None:
    """x if every disjunct fails there; if only removed linear disjuncts hold (= 0 on the boundary of
    their split), a point nudged exactly toward the piece's vertex centroid where all fail."""
    if not all(_bad(q, s, x) for q, s in polys):
        return None
    if all(_bad(q, s, x) for q, s in removed):
        return x
    verts = region.vertices()
    c = tuple(sum((vt.point[i] for vt in verts), Fraction(0)) / len(verts) for i in range(region.n))
    t = Fraction(1)
    for _ in range(80):
        y = tuple(xi + t * (ci - xi) for xi, ci in zip(x, c, strict=True))
        if all(_bad(q, s, y) for q, s in (*polys, *removed)):
            return y
        t /= 2
    return None


def _record(dec: Decision, label: str, pieces: list[str], status: str, mn: Minimum, names: tuple[str, ...],
            q: QPoly, syms: tuple[sp.Symbol, ...]) -> None:
    where = dict(zip(names, mn.point, strict=True))
    if status == "proved" and (dec.min_value is None or mn.value < dec.min_value):
        dec.min_value = mn.value
        dec.min_where = where
    if len(dec.leaves) < 400 or status != "proved":
        dec.leaves.append(Leaf(label, list(pieces), status, mn.value, where, _fmt(q, names)))


def evaluate_claim(claim: Claim, point: dict[str, Fraction]) -> dict[str, Any]:
    """Evaluate every constraint and margin of *claim* exactly at *point* (names -> Fractions)."""
    names = [str(s) for s in claim.variables]
    args = [point[n] for n in names]
    cons = {}
    for b in claim.constraints:
        val = exact_function(b.expr, names)(*args)
        cons[b.label] = (val, val > 0 if b.strict else val >= 0)
    margins = {lab: exact_function(m, names)(*args) for lab, m in claim.margins.items()}
    return {"constraints": cons, "margins": margins}


def gap_for(claim: Claim, point: dict[str, Fraction], *, strict: bool = False) -> tuple[Fraction, str] | None:
    """The worst admissible gap at *point* (the largest lower bound), nudged past a strict bound.

    Returns (gap, violated margin label) when some margin fails there, else None.
    """
    names = [str(s) for s in claim.variables if s != GAP]
    args = [point[n] for n in names]
    bounds = []
    for b in claim.constraints:
        if b.expr.has(GAP):
            L = exact_function(-(b.expr - GAP), names)(*args)
            bounds.append((Fraction(L), b.strict))
    if not bounds:
        return None
    G = max(L for L, _ in bounds)
    binding_strict = any(s for L, s in bounds if L == G)
    full = [*names, "gap"]
    best: tuple[Fraction, str] | None = None
    for lab, m in claim.margins.items():
        val = Fraction(exact_function(m, full)(*args, G))
        bad = val < 0 or (strict and val <= 0)
        if not bad:
            continue
        if binding_strict:
            if val >= 0:
                continue
            g = G - val / 2
        else:
            g = G
        if best is None:
            best = (g, lab)
    return best
