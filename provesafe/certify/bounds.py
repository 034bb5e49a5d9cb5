"""Margins as vectorised interval evaluators, sharpened by per-cell case splitting of the clips.

The margins hold ``Max``/``Min``/``Abs`` nodes (speeds clipped at 0, clipped distances). On a cell
where the sign of a node's decision expression (``arg0 - arg1``) is fixed, the node is replaced by
its branch; the remaining expression is expanded, so terms that cancel on the cell cancel exactly
(the unclipped braking margins become exact constants). Cells are grouped by their case pattern,
and each group is bounded at once with outward-rounded interval arithmetic (``interval``).
The decision of a case is itself rigorous: it uses the interval enclosure of the cell.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import sympy as sp

from .interval import Interval, Unsupported, evaluate
from .margins import Problem

CASE_NODES = (sp.Max, sp.Min, sp.Abs)
UNDECIDED = 2


@functools.lru_cache(maxsize=2048)
def case_nodes(expr: sp.Expr) -> tuple[sp.Expr, ...]:
    """The two-argument Max/Min and the Abs nodes of *expr*, innermost first."""
    nodes: list[sp.Expr] = []
    for node in sp.postorder_traversal(expr):
        if isinstance(node, CASE_NODES) and node not in nodes and (isinstance(node, sp.Abs) or len(node.args) == 2):
            nodes.append(node)
    return tuple(nodes)


@functools.lru_cache(maxsize=4096)
def decision_expr(node: sp.Expr) -> sp.Expr:
    """The expression whose sign decides the node: arg0 - arg1 (Max/Min), the argument (Abs)."""
    if isinstance(node, sp.Abs):
        return node.args[0]
    return sp.expand(node.args[0] - node.args[1])


def branch(node: sp.Expr, decision: int) -> sp.Expr:
    """The node's value under a decision (0: decision expr >= 0, 1: <= 0)."""
    if isinstance(node, sp.Abs):
        return node.args[0] if decision == 0 else -node.args[0]
    a0, a1 = node.args
    if isinstance(node, sp.Max):
        return a0 if decision == 0 else a1
    return a1 if decision == 0 else a0


@functools.lru_cache(maxsize=65536)
def case_expr(expr: sp.Expr, pattern: tuple[int, ...]) -> sp.Expr:
    """*expr* with every decided node replaced by its branch, expanded.

    The undecided nodes stand in as dummy symbols while the rest is rebuilt and expanded, then are put back
    unevaluated (``evaluate=False``): the same value, without sympy's costly re-simplification of every
    Max/Min it rebuilds."""
    nodes = case_nodes(expr)
    mapping = {n: branch(n, d) for n, d in zip(nodes, pattern, strict=True) if d != UNDECIDED}
    undecided = [n for n, d in zip(nodes, pattern, strict=True) if d == UNDECIDED]
    if not undecided:
        out = expr
        for _ in range(len(nodes) + 1):
            nxt = out.xreplace(mapping)
            if nxt == out:
                break
            out = nxt
        return sp.expand(out)
    dummies: dict[sp.Expr, sp.Dummy] = {}
    back: dict[sp.Dummy, sp.Expr] = {}

    def rewrite(e: sp.Expr) -> sp.Expr:
        if e in mapping:
            return rewrite(mapping[e])
        if not e.args:
            return e
        args = [rewrite(a) for a in e.args]
        if isinstance(e, CASE_NODES):
            if e not in dummies:
                inner = [_put_back(a, back) for a in args]
                node = e if inner == list(e.args) else e.func(*inner, evaluate=False)
                dummies[e] = sp.Dummy("case")
                back[dummies[e]] = node
            return dummies[e]
        return e if args == list(e.args) else e.func(*args)

    return _put_back(sp.expand(rewrite(expr)), back)


def _put_back(e: sp.Expr, back: dict[sp.Dummy, sp.Expr]) -> sp.Expr:
    return e.xreplace(back) if back and e.has(*back) else e


@functools.lru_cache(maxsize=16384)
def horner_form(expr: sp.Expr) -> sp.Expr:
    """A nested (Horner) form of a polynomial piece: its natural interval extension is usually much
    tighter than that of the expanded sum (the same polynomial, so bounds of either are valid)."""
    syms = sorted(expr.free_symbols, key=lambda x: x.name)  # type: ignore[attr-defined]
    if not syms or expr.has(*CASE_NODES) or not expr.is_polynomial(*syms):
        return expr
    try:
        return sp.horner(expr, *syms)
    except Exception:  # sympy could not nest it: the expanded form is as valid
        return expr


@functools.lru_cache(maxsize=16384)
def factor_form(expr: sp.Expr) -> sp.Expr:
    """The factored form of a polynomial piece (e.g. c (v - vL)^2, whose bound is tight at 0)."""
    syms = sorted(expr.free_symbols, key=lambda x: x.name)  # type: ignore[attr-defined]
    if not syms or expr.has(*CASE_NODES) or not expr.is_polynomial(*syms) or len(expr.args) > 40:
        return expr
    try:
        return sp.factor(expr)
    except Exception:  # sympy could not factor it: the expanded form is as valid
        return expr


def decide_cases(expr: sp.Expr, env: dict[str, Interval]) -> np.ndarray:
    """Decisions (cells x nodes): 0 / 1 for a fixed sign of the decision expression, 2 undecided."""
    nodes = case_nodes(expr)
    n = next(iter(env.values())).lo.shape[0]
    out = np.full((n, len(nodes)), UNDECIDED, dtype=np.int8)
    for j, node in enumerate(nodes):
        d = evaluate(decision_expr(node), env)
        out[:, j] = np.where(d.lo >= 0, 0, np.where(d.hi <= 0, 1, UNDECIDED))
    return out


@dataclass
class MarginBounds:
    """Lower / upper bounds of one margin over a batch of cells, and each cell's case expression."""

    lo: np.ndarray
    hi: np.ndarray
    pattern_of: np.ndarray
    patterns: list[tuple[int, ...]]
    exprs: list[sp.Expr]


def margin_bounds(expr: sp.Expr, env: dict[str, Interval]) -> MarginBounds:
    """Rigorous bounds of *expr* over every cell of *env* (case-split, then interval arithmetic)."""
    n = next(iter(env.values())).lo.shape[0]
    lo = np.full(n, -np.inf)
    hi = np.full(n, np.inf)
    nodes = case_nodes(expr)
    if not nodes:
        try:
            b = evaluate(expr, env)
            lo, hi = b.lo.copy(), b.hi.copy()
        except Unsupported:
            pass
        return MarginBounds(lo, hi, np.zeros(n, dtype=np.int64), [()], [expr])
    decisions = decide_cases(expr, env)
    if len(nodes) <= 39:
        weights = 3 ** np.arange(len(nodes), dtype=np.int64)
        keys = decisions.astype(np.int64) @ weights
        _, first, inverse = np.unique(keys, return_index=True, return_inverse=True)
        rows = decisions[first]
    else:
        rows, inverse = np.unique(decisions, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    patterns: list[tuple[int, ...]] = []
    exprs: list[sp.Expr] = []
    for k, row in enumerate(rows):
        pattern = tuple(int(x) for x in row)
        e = case_expr(expr, pattern)
        patterns.append(pattern)
        exprs.append(e)
        idx = np.nonzero(inverse == k)[0]
        sub = {name: Interval(iv.lo[idx], iv.hi[idx]) for name, iv in env.items()}
        try:
            b = evaluate(e, sub)
        except Unsupported:
            continue
        lo[idx] = b.lo
        hi[idx] = b.hi
        weak = np.nonzero(b.lo < 0)[0]  # sharpen only where the plain bound does not decide
        if weak.size:
            cells = idx[weak]
            sub = {name: Interval(iv.lo[cells], iv.hi[cells]) for name, iv in env.items()}
            lo[cells] = np.maximum(np.maximum(b.lo[weak], monotone_lower(e, sub)),
                                   np.maximum(evaluate(horner_form(e), sub).lo, evaluate(factor_form(e), sub).lo))
    return MarginBounds(lo, hi, inverse, patterns, exprs)


@functools.lru_cache(maxsize=8192)
def gradient(expr: sp.Expr) -> tuple[tuple[str, sp.Expr], ...] | None:
    """(name, d expr / d name) for a polynomial piece without case nodes; None otherwise."""
    syms = sorted(expr.free_symbols, key=lambda x: x.name)  # type: ignore[attr-defined]
    if expr.has(*CASE_NODES) or not syms or not expr.is_polynomial(*syms):
        return None
    return tuple((x.name, sp.expand(sp.diff(expr, x))) for x in syms)  # type: ignore[attr-defined]


@functools.lru_cache(maxsize=8192)
def curvature(expr: sp.Expr) -> tuple[tuple[str, sp.Expr], ...] | None:
    """(name, second partial derivative) for a polynomial piece; None otherwise."""
    syms = sorted(expr.free_symbols, key=lambda x: x.name)  # type: ignore[attr-defined]
    if gradient(expr) is None:
        return None
    return tuple((x.name, sp.expand(sp.diff(expr, x, 2))) for x in syms)  # type: ignore[attr-defined]


def _monotone_env(expr: sp.Expr, env: dict[str, Interval]) -> dict[str, Interval]:
    """Move, one variable after the other, each variable whose partial derivative has a fixed sign
    on the (partly fixed) cell to the end where the polynomial is smallest."""
    grad = gradient(expr)
    moved = dict(env)
    if grad is None:
        return moved
    for _ in range(len(grad)):
        for name, g in grad:
            iv = moved[name]
            gb = evaluate(horner_form(g), moved)
            inc, dec = gb.lo >= 0, gb.hi <= 0
            lo = np.where(dec, iv.hi, iv.lo)
            hi = np.where(inc, iv.lo, iv.hi)
            moved[name] = Interval(lo, hi)
    return moved


def monotone_lower(expr: sp.Expr, env: dict[str, Interval]) -> np.ndarray:
    """A lower bound of a polynomial piece from monotonicity (``_monotone_env``) and concavity: a
    variable in which the piece is concave on the cell takes its minimum at one of its two ends."""
    n = next(iter(env.values())).lo.shape[0]
    if gradient(expr) is None:
        return np.full(n, -np.inf)
    moved = _monotone_env(expr, env)
    best = np.maximum(evaluate(expr, moved).lo, evaluate(horner_form(expr), moved).lo)
    for name, c in curvature(expr) or ():
        iv = moved[name]
        concave = (evaluate(c, moved).hi <= 0) & (iv.lo < iv.hi)
        if not concave.any():
            continue
        ends = []
        for end in (iv.lo, iv.hi):
            sub = dict(moved)
            sub[name] = Interval(end, end)
            ends.append(evaluate(expr, _monotone_env(expr, sub)).lo)
        best = np.where(concave, np.maximum(best, np.minimum(ends[0], ends[1])), best)
    return best


def constraint_upper(exprs: tuple[sp.Expr, ...], env: dict[str, Interval]) -> np.ndarray:
    """Per cell: True when some constraint ``expr >= 0`` fails everywhere on the cell (vacuous cell)."""
    n = next(iter(env.values())).lo.shape[0]
    out = np.zeros(n, dtype=bool)
    for e in exprs:
        try:
            b = evaluate(e, env)
        except Unsupported:
            continue
        out |= b.hi < 0
    return out


# --- one-variable clips (the root-grid cuts of ``cells`` and the region cuts of ``grid``) ---------
def linear_clip(d: sp.Expr, names: Sequence[str]) -> tuple[int, Fraction, bool] | None:
    """(dimension, t, increasing) when *d* is c (x - t) in one cell variable x with rational c, t."""
    free = list(d.free_symbols)
    if len(free) != 1 or free[0].name not in names:  # type: ignore[attr-defined]
        return None
    x = free[0]
    if not d.is_polynomial(x):
        return None
    poly = sp.Poly(d, x)
    if poly.degree() != 1:
        return None
    c1, c0 = poly.all_coeffs()
    if not (c1.is_Rational and c0.is_Rational):
        return None
    t = -c0 / c1
    return list(names).index(x.name), Fraction(int(t.p), int(t.q)), bool(c1 > 0)  # type: ignore[attr-defined]


def linear_threshold(d: sp.Expr, names: Sequence[str]) -> tuple[int, Fraction] | None:
    """(dimension, t) when the decision expression is c (x - t) in one cell variable x, rational c, t."""
    lin = linear_clip(d, names)
    return None if lin is None else (lin[0], lin[1])


def clip_thresholds(problem: Problem) -> list[set[Fraction]]:
    """Per cell variable, the points where a one-variable clip of some margin changes branch."""
    out: list[set[Fraction]] = [set() for _ in problem.names]
    for m in problem.margins.values():
        for node in case_nodes(m):
            found = linear_threshold(decision_expr(node), problem.names)
            if found is not None:
                out[found[0]].add(found[1])
    return out
