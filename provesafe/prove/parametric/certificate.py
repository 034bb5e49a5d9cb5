"""Positivity certificates: ``target = sum_j c_j prod_i g_i^e_ij`` with rational c_j >= 0.

Given polynomial conditions g_i >= 0 (some strict, g_i > 0) on a set S, an identity

    target == sum_j c_j * prod_i g_i^(e_ij),   every c_j a rational >= 0,

proves target >= 0 on S (each product is >= 0 there). If some c_j > 0 multiplies a product of
strict conditions only, it also proves target > 0. This is a Handelman-style representation
(products of the constraint polynomials, no squares needed beyond products of a condition with
itself). The identity is checked by exact polynomial expansion (``Certificate.holds``): that
check *is* the proof, and anyone can redo it with sympy from the printed terms. How the
coefficients were found does not matter: a linear program (HiGHS through scipy) searches the
non-negative combinations of candidate products, and the exact rational coefficients are then
recovered from the LP's support by exact linear algebra (python-flint) and verified.

Candidate products are restricted to the target's SI dimension (every monomial of a
dimensionally consistent claim has the same dimension, so products of another dimension would
have to cancel among themselves and can be dropped). ``empty`` searches the same way for a
certificate that a set of conditions is empty: sum_j c_j prod_j == 0 with some all-strict product
having c_j > 0 (a sum of non-negative terms, one of them positive, cannot vanish).
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp
from flint import fmpq, fmpq_mat, fmpq_mpoly_ctx

from .polys import KR, Cond, Dim2, NotPolynomial, poly_dim, polynomial, reduced

Exps = tuple[tuple[int, int], ...]


@dataclass
class Term:
    """c * prod (conds[i].expr)^e for (i, e) in factors."""

    coef: Fraction
    factors: Exps


@dataclass
class Certificate:
    """An exact identity ``target == sum of terms`` proving target >= 0 (> 0 when strict) on the conds."""

    target: sp.Expr
    conds: list[Cond]
    terms: list[Term]
    strict: bool = False
    note: str = ""

    def product(self, t: Term) -> sp.Expr:
        return sp.Rational(t.coef.numerator, t.coef.denominator) * sp.Mul(
            *[self.conds[i].expr ** e for i, e in t.factors])

    def holds(self) -> bool:
        """Re-check the identity by exact sympy expansion and the signs of the coefficients."""
        if any(t.coef < 0 for t in self.terms):
            return False
        if self.strict and not any(t.coef > 0 and (not t.factors or all(self.conds[i].strict for i, _ in t.factors))
                                   for t in self.terms):
            return False
        total = sp.Add(*[self.product(t) for t in self.terms])
        return bool(sp.expand(self.target - total) == 0)

    def used(self) -> list[Cond]:
        idx = sorted({i for t in self.terms for i, _ in t.factors})
        return [self.conds[i] for i in idx]

    def text(self) -> str:
        """``target = c1 * [g] * [h] + ...`` with the conditions named by their labels."""
        parts = []
        for t in self.terms:
            fac = " * ".join(f"[{self.conds[i].label}]" + (f"^{e}" if e > 1 else "") for i, e in t.factors)
            parts.append(f"{_fs(t.coef)}" + (f" * {fac}" if fac else ""))
        return " + ".join(parts) or "0"

    def to_dict(self) -> dict[str, Any]:
        used = sorted({i for t in self.terms for i, _ in t.factors})
        pos = {i: k for k, i in enumerate(used)}
        return {"target": sp.sstr(self.target), "strict": self.strict,
                "conditions": [{"label": self.conds[i].label, "expr": sp.sstr(self.conds[i].expr),
                                "strict": self.conds[i].strict} for i in used],
                "terms": [{"coef": _fs(t.coef), "factors": [[pos[i], e] for i, e in t.factors]} for t in self.terms],
                "note": self.note}


def _fs(x: Fraction) -> str:
    return str(x.numerator) if x.denominator == 1 else f"{x.numerator}/{x.denominator}"


def symbols() -> dict[str, sp.Symbol]:
    """Every symbol a certificate may use, by name (the vocabulary, u, w and the slot index K)."""
    from ...claims import u, w
    from ...vocabulary import SYM
    return {**SYM, "u": u, "w": w, "K": KR}


def from_dict(d: dict[str, Any]) -> Certificate:
    """Rebuild a certificate from its JSON (for an independent re-check); the expressions are read by the
    whitelist parser (``provesafe.expr``), never by eval or sympify."""
    from ...expr import parse_expression
    names = symbols()

    def parse(text: str, field: str) -> sp.Expr:
        return parse_expression(text, field=field, allowed=names)
    conds = [Cond(parse(c["expr"], "certificate condition"), bool(c["strict"]), c["label"]) for c in d["conditions"]]
    terms = [Term(Fraction(t["coef"]), tuple((int(i), int(e)) for i, e in t["factors"])) for t in d["terms"]]
    return Certificate(parse(d["target"], "certificate target"), conds, terms, bool(d["strict"]), d.get("note", ""))


# -- search ---------------------------------------------------------------------------------------------

@dataclass
class _Prepared:
    gens: tuple[sp.Symbol, ...]
    ctx: Any
    polys: list[Any]
    dims: list[Dim2 | None]
    degs: list[int]
    conds: list[Cond]
    cache: dict[Exps, Any] = field(default_factory=dict)

    def product(self, exps: Exps) -> Any:
        got = self.cache.get(exps)
        if got is None:
            if not exps:
                got = self.ctx.from_dict({(0,) * len(self.gens): 1})
            else:
                i, e = exps[-1]
                rest = exps[:-1] + (((i, e - 1),) if e > 1 else ())
                got = self.product(rest) * self.polys[i]
            self.cache[exps] = got
        return got


def _to_flint(ctx: Any, gens: tuple[sp.Symbol, ...], p: sp.Expr) -> Any:
    return ctx.from_dict(_flint_dict(gens, p)) if _flint_dict(gens, p) else ctx.from_dict({(0,) * len(gens): 0})


@functools.lru_cache(maxsize=50000)
def _degree(p: sp.Expr, gens: tuple[sp.Symbol, ...]) -> int:
    return int(sp.Poly(p, *gens).total_degree())


@functools.lru_cache(maxsize=50000)
def _flint_dict(gens: tuple[sp.Symbol, ...], p: sp.Expr) -> dict[tuple[int, ...], Any]:
    poly = sp.Poly(p, *gens)
    d = {}
    for mono, c in poly.terms():
        if not c.is_Rational:
            raise NotPolynomial(f"non-rational coefficient {c}")
        d[tuple(int(m) for m in mono)] = fmpq(int(c.p), int(c.q))
    return d


@functools.lru_cache(maxsize=256)
def _ctx(names: tuple[str, ...]) -> Any:
    return fmpq_mpoly_ctx.get(names, "lex")


def _prepare(conds: list[Cond], extra: list[sp.Expr]) -> _Prepared:
    polys_s = []
    for c in conds:
        p, _ = polynomial(c.expr)
        polys_s.append(reduced(p))
    syms: set[sp.Symbol] = set()
    for p in [*polys_s, *extra]:
        syms |= p.free_symbols  # type: ignore[arg-type]
    gens = tuple(sorted(syms, key=lambda s: s.name))  # type: ignore[attr-defined]
    if not gens:
        gens = (sp.Symbol("_c"),)
    ctx = _ctx(tuple(s.name for s in gens))  # type: ignore[attr-defined]
    fl = [_to_flint(ctx, gens, p) for p in polys_s]
    dims = [poly_dim(p) for p in polys_s]
    degs = [_degree(p, gens) for p in polys_s]
    reduced_conds = [Cond(p, c.strict, c.label) for p, c in zip(polys_s, conds, strict=True)]
    return _Prepared(gens, ctx, fl, dims, degs, reduced_conds)


def _candidates(prep: _Prepared, dim: Dim2 | None, max_factors: int, max_degree: int) -> list[Exps]:
    """Multisets of conditions (as (index, exponent) tuples) with the given dimension."""
    n = len(prep.polys)
    out: list[Exps] = []
    usable = [i for i in range(n) if prep.dims[i] is not None or dim is None]

    def rec(start: int, cur: list[int], L: Fraction, T: Fraction, deg: int) -> None:
        if (dim is None or dim == (L, T)) and cur:
            out.append(tuple((i, cur.count(i)) for i in sorted(set(cur))))
        if len(cur) >= max_factors:
            return
        for k in range(start, len(usable)):
            i = usable[k]
            d = prep.dims[i]
            nd = deg + prep.degs[i]
            if nd > max_degree:
                continue
            if dim is not None and d is not None:
                nL = L + d[0]
                if nL > dim[0] or (nL == dim[0] and d[0] > 0 and False):
                    continue
                rec(k, [*cur, i], nL, T + d[1], nd)
            else:
                rec(k, [*cur, i], L, T, nd)
    rec(0, [], Fraction(0), Fraction(0), 0)
    return out


def _lp(columns: list[Any], target: Any | None, nvars: int, strict_cols: list[int], want_strict: bool,
        objective: np.ndarray | None = None, eps: float = 1e-3) -> np.ndarray | None:
    """Solve sum c_j col_j = target (or = 0 with sum_strict c = 1 when target is None), c >= 0."""
    from scipy.optimize import linprog
    from scipy.sparse import csr_matrix

    rows: dict[tuple[int, ...], int] = {}
    data, ri, ci = [], [], []
    for j, col in enumerate(columns):
        for mono, c in col.terms():
            r = rows.setdefault(tuple(mono), len(rows))
            data.append(float(c))
            ri.append(r)
            ci.append(j)
    b = np.zeros(len(rows) + 1)
    if target is not None:
        for mono, c in target.terms():
            if tuple(mono) not in rows:
                return None  # a monomial no product reaches
            b[rows[tuple(mono)]] = float(c)
    m = len(rows)
    A_ub = b_ub = None
    if target is None:
        for j in strict_cols:
            data.append(1.0)
            ri.append(m)
            ci.append(j)
        b[m] = 1.0
        m += 1
    elif want_strict:
        A_ub = csr_matrix(([-1.0] * len(strict_cols), ([0] * len(strict_cols), strict_cols)), shape=(1, len(columns)))
        b_ub = np.array([-eps])
    A = csr_matrix((data, (ri, ci)), shape=(m, len(columns)))
    cost = objective if objective is not None else np.ones(len(columns))
    res = linprog(cost, A_ub=A_ub, b_ub=b_ub, A_eq=A, b_eq=b[:m], bounds=(0, None), method="highs")
    if res.status != 0:
        return None
    return np.asarray(res.x)


def _exact(columns: list[Any], target: Any | None, x: np.ndarray, strict_cols: set[int],
           tol: float) -> dict[int, Fraction] | None:
    """Exact non-negative coefficients on the LP's support (unique solution of the support system)."""
    support = [j for j in range(len(columns)) if x[j] > tol]
    if not support:
        return None
    rows: dict[tuple[int, ...], int] = {}
    for j in support:
        for mono, _ in columns[j].terms():
            rows.setdefault(tuple(mono), len(rows))
    if target is not None:
        for mono, _ in target.terms():
            if tuple(mono) not in rows:
                return None
    extra = 1 if target is None else 0
    M = fmpq_mat(len(rows) + extra, len(support) + 1)
    for k, j in enumerate(support):
        for mono, c in columns[j].terms():
            M[rows[tuple(mono)], k] = c
        if target is None and j in strict_cols:
            M[len(rows), k] = 1
    if target is not None:
        for mono, c in target.terms():
            M[rows[tuple(mono)], len(support)] = c
    else:
        M[len(rows), len(support)] = 1
    R, rank = M.rref()
    ncol = len(support)
    pivots: list[int] = []
    for r in range(rank):
        c = next((k for k in range(ncol + 1) if R[r, k] != 0), None)
        if c is None or c == ncol:
            return None  # inconsistent: 0 = nonzero
        pivots.append(c)
    free = [k for k in range(ncol) if k not in pivots]
    # free variables at (rationalised) LP values, pivots solved exactly
    fval = {k: Fraction(float(x[support[k]])).limit_denominator(10 ** 6) for k in free}
    sol: dict[int, Fraction] = {support[k]: fval[k] for k in free}
    for r, c in enumerate(pivots):
        val = R[r, ncol]
        acc = Fraction(int(val.p), int(val.q))
        for k in free:
            coef = R[r, k]
            if coef != 0:
                acc -= Fraction(int(coef.p), int(coef.q)) * fval[k]
        sol[support[c]] = acc
    if any(v < 0 for v in sol.values()):
        return None
    return {j: v for j, v in sol.items() if v != 0}


_FIND: dict[tuple[Any, ...], Certificate | None] = {}


def find(target: sp.Expr, conds: list[Cond], *, strict: bool = False, max_factors: int = 4,
         note: str = "") -> Certificate | None:
    """A certificate that *target* >= 0 (> 0 when strict) wherever every cond holds, or None.

    *target* and the conds are polynomials (rational functions with sign-fixed denominators are
    cleared first). Remembered per (target, conds, strict, max_factors)."""
    key = (target, tuple((c.expr, c.strict, c.label) for c in conds), strict, max_factors)
    if key not in _FIND:
        if len(_FIND) > 100000:
            _FIND.clear()
        _FIND[key] = _find(target, conds, strict=strict, max_factors=max_factors, note="")
    got = _FIND[key]
    return None if got is None else dataclasses.replace(got, note=note)


def _find(target: sp.Expr, conds: list[Cond], *, strict: bool, max_factors: int, note: str) -> Certificate | None:
    try:
        tp, _ = polynomial(target)
    except NotPolynomial:
        return None
    if tp == 0 and not strict:
        return Certificate(target, list(conds), [], False, note)
    try:
        prep = _prepare(conds, [tp])
        tflint = _to_flint(prep.ctx, prep.gens, tp)
    except NotPolynomial:
        return None
    tdim = poly_dim(tp)
    tdeg = _degree(tp, prep.gens)
    if tdim is None and tp.is_number:
        if tp > 0 or (tp == 0 and not strict):
            return Certificate(tp, list(conds), [Term(Fraction(int(tp.p), int(tp.q)), ())] if tp else [],
                               strict, note)  # tp, not target: the term is the cleared constant (9/2 -> 9)
        return None
    cands = _candidates(prep, tdim, max_factors, tdeg + 1)
    if not cands:
        return None
    cols = [prep.product(e) for e in cands]
    strict_cols = [j for j, e in enumerate(cands) if all(prep.conds[i].strict for i, _ in e)]
    for want, eps in ((False, 0.0), (True, 1e-3), (True, 1e-5)) if strict else ((False, 0.0),):
        x = _lp(cols, tflint, len(prep.gens), strict_cols, want, eps=eps)
        if x is None:
            if not want and strict:
                continue
            if want and eps > 1e-5:
                continue
            return None
        for tol in (1e-9, 1e-7, 1e-11, 1e-5):
            sol = _exact(cols, tflint, x, set(strict_cols), tol)
            if sol is None:
                continue
            cert = Certificate(tp, prep.conds, [Term(c, cands[j]) for j, c in sorted(sol.items())], strict, note)
            if strict and not any(j in strict_cols for j in sol):
                break
            if _flint_holds(prep, cert, tflint, cands, sol):
                return cert
    return None


def _flint_holds(prep: _Prepared, cert: Certificate, tflint: Any, cands: list[Exps], sol: dict[int, Fraction]) -> bool:
    total = prep.ctx.from_dict({(0,) * len(prep.gens): 0})
    for j, c in sol.items():
        total = total + prep.product(cands[j]) * fmpq(c.numerator, c.denominator)
    return bool((total - tflint).is_zero())


_EMPTY: dict[tuple[Any, ...], Certificate | None] = {}


def empty(conds: list[Cond], *, max_factors: int = 3, dims: list[Dim2] | None = None,
          note: str = "") -> Certificate | None:
    """A certificate that no point satisfies every cond: sum_j c_j prod_j == 0 with an all-strict product
    having c_j > 0. Returned as a Certificate of target 0 (strict): 0 > 0 is the contradiction."""
    key = (tuple((c.expr, c.strict, c.label) for c in conds), max_factors, tuple(dims or ()))
    if key not in _EMPTY:
        if len(_EMPTY) > 50000:
            _EMPTY.clear()
        _EMPTY[key] = _empty(conds, max_factors=max_factors, dims=dims, note=note)
    return _EMPTY[key]


def _empty(conds: list[Cond], *, max_factors: int, dims: list[Dim2] | None, note: str) -> Certificate | None:
    try:
        prep = _prepare(conds, [])
    except NotPolynomial:
        return None
    cand_dims = dims or sorted({d for d in prep.dims if d is not None})
    for dim in cand_dims:
        cands = _candidates(prep, dim, max_factors, 8)
        if not cands:
            continue
        cols = [prep.product(e) for e in cands]
        strict_cols = [j for j, e in enumerate(cands) if all(prep.conds[i].strict for i, _ in e)]
        if not strict_cols:
            continue
        x = _lp(cols, None, len(prep.gens), strict_cols, True)
        if x is None:
            continue
        for tol in (1e-9, 1e-7, 1e-11):
            sol = _exact(cols, None, x, set(strict_cols), tol)
            if sol is None:
                continue
            cert = Certificate(sp.Integer(0), prep.conds, [Term(c, cands[j]) for j, c in sorted(sol.items())], True,
                               note or "the conditions are contradictory")
            zero = prep.ctx.from_dict({(0,) * len(prep.gens): 0})
            if _flint_holds(prep, cert, zero, cands, sol) and any(j in strict_cols for j in sol):
                return cert
    return None


def pairs(seq: list[Any]) -> list[tuple[Any, Any]]:
    return list(itertools.combinations(seq, 2))
