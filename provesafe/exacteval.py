"""Exact evaluation of several expressions at many points, in python-flint rationals (speed only).

``compile.exact_function`` evaluates one expression tree with ``Fraction`` closures, re-evaluating
every repeated subexpression. ``Batch`` compiles a list of expressions once into one straight-line
program over their shared subexpressions (equal subtrees are computed once per point) and runs it in
``fmpq`` (exact, like ``Fraction``, but implemented in C). Results are returned as ``Fraction``: the
same exact values ``exact_function`` gives. Supported nodes: symbols, rationals, ``+``, ``*``, integer
powers, ``Max``, ``Min``, ``Abs``; ``Batch.compile`` returns None for anything else (the caller then
uses ``exact_function``).
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from typing import Any

import sympy as sp
from flint import fmpq

_ADD, _MUL, _POW, _MAX, _MIN, _ABS = range(6)


class _NotSupported(Exception):
    pass


class Batch:
    """A straight-line exact program computing several expressions of the named variables."""

    def __init__(self, exprs: Sequence[sp.Expr], names: Sequence[str]) -> None:
        self.names = list(names)
        self._slots: dict[sp.Basic, int] = {}
        self._template: list[fmpq | None] = [None] * len(self.names)
        self._code: list[tuple[int, int, tuple[int, ...], int]] = []
        self._by_name = {n: i for i, n in enumerate(self.names)}
        self.outputs = [self._slot(e) for e in exprs]

    @classmethod
    def compile(cls, exprs: Sequence[sp.Expr], names: Sequence[str]) -> Batch | None:
        """The program, or None when an expression uses a node it does not handle."""
        free = {s.name for e in exprs for s in e.free_symbols}  # type: ignore[attr-defined]
        if free - set(names):
            raise ValueError(f"expression still has symbols {sorted(free - set(names))}; substitute parameters first")
        try:
            return cls(exprs, names)
        except _NotSupported:
            return None

    def _new(self, value: fmpq | None = None) -> int:
        self._template.append(value)
        return len(self._template) - 1

    def _slot(self, e: sp.Basic) -> int:
        got = self._slots.get(e)
        if got is not None:
            return got
        if isinstance(e, sp.Symbol):
            out = self._by_name[e.name]
        elif isinstance(e, sp.Rational):
            out = self._new(fmpq(int(e.p), int(e.q)))
        elif isinstance(e, (sp.Add, sp.Mul, sp.Max, sp.Min)):
            args = tuple(self._slot(a) for a in e.args)
            op = _ADD if isinstance(e, sp.Add) else _MUL if isinstance(e, sp.Mul) else \
                _MAX if isinstance(e, sp.Max) else _MIN
            out = self._new()
            self._code.append((op, out, args, 0))
        elif isinstance(e, sp.Pow) and isinstance(e.exp, sp.Integer):
            base = self._slot(e.base)
            out = self._new()
            self._code.append((_POW, out, (base,), int(e.exp)))
        elif isinstance(e, sp.Abs):
            inner = self._slot(e.args[0])
            out = self._new()
            self._code.append((_ABS, out, (inner,), 0))
        else:
            raise _NotSupported(type(e).__name__)
        self._slots[e] = out
        return out

    def values(self, *args: Fraction | int) -> list[Fraction]:
        """Every expression at the point *args* (in the order of ``names``), exactly."""
        vals = self._run(args)
        return [Fraction(int(v.p), int(v.q)) for v in (vals[o] for o in self.outputs)]

    def minimum(self, *args: Fraction | int) -> Fraction:
        """The smallest of the expressions at the point *args*, exactly (one conversion to ``Fraction``)."""
        vals = self._run(args)
        m = min(vals[o] for o in self.outputs)
        return Fraction(int(m.p), int(m.q))

    def _run(self, args: Sequence[Fraction | int]) -> list[Any]:
        vals: list[Any] = list(self._template)
        for i, a in enumerate(args):
            x = Fraction(a)
            vals[i] = fmpq(x.numerator, x.denominator)
        for op, dest, src, k in self._code:
            if op == _ADD:
                acc = vals[src[0]]
                for s in src[1:]:
                    acc = acc + vals[s]
            elif op == _MUL:
                acc = vals[src[0]]
                for s in src[1:]:
                    acc = acc * vals[s]
            elif op == _POW:
                acc = vals[src[0]] ** k
            elif op == _MAX:
                acc = max(vals[s] for s in src)
            elif op == _MIN:
                acc = min(vals[s] for s in src)
            else:
                acc = abs(vals[src[0]])
            vals[dest] = acc
        return vals
