"""Lattice normal form of a max/min expression: ``e == min over clauses of max over each clause``.

Both deciders need it: the per-set decider (prove/decide.py), which keeps a max/min of linear arguments as an
atom of its polytope, and the parametric decider (prove/parametric/pieces.py), whose constant factors are
symbolic parameters with a known sign. The two differ only in what counts as an atom and as a constant factor,
so they pass those two tests in.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import sympy as sp

from .polytope import Unsupported


def cnf(e: sp.Expr, *, is_atom: Callable[[sp.Basic], bool],
        is_constant: Callable[[sp.Basic], bool], sign: Callable[[sp.Expr], int]) -> list[list[sp.Expr]]:
    """Clauses ``[[x11, x12, ...], [x21, ...], ...]`` with ``e == min_i max_j x_ij``.

    *is_atom(m)* says a Max/Min node is kept whole; *is_constant(f)* says a factor of a product is a constant
    whose *sign(k)* (+1, -1, or 0 when unknown) decides how the product distributes. Raises ``Unsupported`` for
    a max/min in a non-linear position (a product of two lattice terms, or a factor of unknown sign).
    """

    def has_lattice(x: sp.Basic) -> bool:
        if isinstance(x, (sp.Max, sp.Min)):
            return not is_atom(x)
        return any(has_lattice(a) for a in x.args)

    def go(x: sp.Expr) -> list[list[sp.Expr]]:
        if not has_lattice(x):
            return [[x]]
        if isinstance(x, sp.Add):
            out: list[list[sp.Expr]] = [[sp.Integer(0)]]
            for arg in x.args:
                c = go(arg)
                out = [[p + q for p in c1 for q in c2] for c1 in out for c2 in c]
            return out
        if isinstance(x, sp.Max):
            out = [[]]
            for arg in x.args:
                c = go(arg)
                out = [c1 + c2 for c1 in out for c2 in c]
            return out
        if isinstance(x, sp.Min):
            return [cl for arg in x.args for cl in go(arg)]
        if isinstance(x, sp.Mul):
            const = [a for a in x.args if is_constant(a)]
            rest = [a for a in x.args if not is_constant(a)]
            k = sp.Mul(*const)
            s = sign(k)
            if len(rest) == 1 and s != 0:
                inner = [[k * p for p in cl] for cl in go(rest[0])]
                if s > 0:
                    return inner
                # k < 0: k * min_i max_j x_ij = max_i min_j k x_ij, distributed back into clauses
                return [list(choice) for choice in itertools.product(*inner)]
        raise Unsupported(f"a max/min in a non-linear position: {sp.sstr(x)[:200]}")

    return go(e)
