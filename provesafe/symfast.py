"""Faster construction of sympy ``Max`` / ``Min`` with identical results (speed only).

Building ``Max(x, y, ...)`` sympy compares every pair of arguments (``MinMaxBase._find_localzeros``,
``_is_connected``): it asks whether ``x >= y`` or ``x <= y`` can be *proved* from the symbols'
assumptions, and once more after ``factor_terms(x - y)``. For the margins of this project (distances
with clipped speeds inside) these questions are large assumption queries, almost always without an
answer, and they dominated ``provesafe prove`` and certify's problem building.

The shortcut here answers "no proof exists" quickly and exactly: if two points are found at which
every symbol satisfies all of its sympy assumptions (the value is checked against each assumption of
the symbol) and ``x - y`` is > 0 at one and < 0 at the other -- both evaluated in exact rational
arithmetic -- then neither ``x >= y`` nor ``x <= y`` holds for all admissible values, so sympy (which
only answers what it can prove) cannot connect them either, and ``_find_localzeros`` would keep both.
When every pair of arguments is shown unconnected that way, the argument set is returned at once;
otherwise (a pair with no such witnesses, an expression the small evaluator does not know) sympy's
own ``_find_localzeros`` runs. The expression built is therefore the same expression sympy builds.
The patch is installed only inside ``fast_minmax()`` (a context manager; re-entrant).

A second, independent speed-up in the same context: the result of ``Max(*args)`` / ``Min(*args)`` is
remembered per argument tuple (the arguments' types are part of the key, so ``1`` and ``1.0`` never
share an entry): sympy expressions are immutable and equal arguments give an equal result.
"""

from __future__ import annotations

import contextlib
import random
import threading
from collections.abc import Iterator
from fractions import Fraction
from typing import Any

import sympy as sp
from sympy.core.parameters import global_parameters
from sympy.functions.elementary.miscellaneous import MinMaxBase

_ORIGINAL_FIND = MinMaxBase.__dict__["_find_localzeros"]
_ORIGINAL_NEW = MinMaxBase.__new__
_POOL = [Fraction(x) for x in ("0", "1", "1/3", "2", "5", "1/50", "17", "40", "123", "7/1000", "3/2", "9")]
_POOL = _POOL + [-x for x in _POOL if x]
_TRIALS = 24
_LOCK = threading.RLock()
_DEPTH = 0
_VALUES: dict[sp.Symbol, list[Fraction]] = {}
_RESULTS: dict[tuple[Any, ...], sp.Expr] = {}
_LIMIT = 100_000
stats = {"fast": 0, "fallback": 0, "memo": 0}


class _Unknown(Exception):
    """The evaluator does not handle this node (or it is undefined at the point)."""


def _admissible_values(sym: sp.Symbol) -> list[Fraction]:
    """The pool values that satisfy every assumption sympy holds about *sym* (checked one by one)."""
    got = _VALUES.get(sym)
    if got is None:
        facts = sym.assumptions0
        got = []
        for x in _POOL:
            r = sp.Rational(x.numerator, x.denominator)
            if all(getattr(r, f"is_{k}", None) == val for k, val in facts.items()):
                got.append(x)
        _VALUES[sym] = got
    return got


def _value(e: sp.Basic, point: dict[sp.Basic, Fraction], memo: dict[int, Fraction]) -> Fraction:
    key = id(e)
    got = memo.get(key)
    if got is not None:
        return got
    if e.is_Symbol:
        out = point[e]
    elif e.is_Rational:
        out = Fraction(int(e.p), int(e.q))  # type: ignore[attr-defined]
    elif e.is_Add:
        out = Fraction(0)
        for a in e.args:
            out += _value(a, point, memo)
    elif e.is_Mul:
        out = Fraction(1)
        for a in e.args:
            out *= _value(a, point, memo)
    elif e.is_Pow and e.exp.is_Integer:  # type: ignore[attr-defined]
        base = _value(e.base, point, memo)  # type: ignore[attr-defined]
        n = int(e.exp)  # type: ignore[attr-defined]
        if base == 0 and n < 0:
            raise _Unknown("division by zero")
        out = base ** n
    elif isinstance(e, (sp.Max, sp.Min)):
        vals = [_value(a, point, memo) for a in e.args]
        out = max(vals) if isinstance(e, sp.Max) else min(vals)
    elif isinstance(e, sp.Abs):
        out = abs(_value(e.args[0], point, memo))
    else:
        raise _Unknown(type(e).__name__)
    memo[key] = out
    return out


def unconnected(values: list[sp.Expr], trials: int = _TRIALS) -> bool:
    """True when every pair of *values* is shown sign-indefinite by exact witnesses (see the module
    docstring); False means "not shown" (not that a pair is connected)."""
    pairs = {(i, j) for i in range(len(values)) for j in range(i + 1, len(values))}
    if not pairs:
        return True
    syms: set[sp.Basic] = set()
    for v in values:
        syms |= v.free_symbols
    pools = {}
    for s in syms:
        if not isinstance(s, sp.Symbol):
            return False
        pool = _admissible_values(s)
        if not pool:
            return False
        pools[s] = pool
    order = sorted(pools, key=str)
    rng = random.Random(len(values) * 7919 + len(order))
    pos: set[tuple[int, int]] = set()
    neg: set[tuple[int, int]] = set()
    for _ in range(trials):
        point = {s: rng.choice(pools[s]) for s in order}
        memo: dict[int, Fraction] = {}
        try:
            vals = [_value(v, point, memo) for v in values]
        except _Unknown:
            continue
        except (KeyError, TypeError, ValueError, ZeroDivisionError, OverflowError):
            return False
        for i, j in pairs:
            d = vals[i] - vals[j]
            if d > 0:
                pos.add((i, j))
            elif d < 0:
                neg.add((i, j))
        if all(p in pos and p in neg for p in pairs):
            return True
    return False


def _find_localzeros(cls: type, values: Any, **options: Any) -> Any:
    vals = list(values)
    if len(vals) > 1 and unconnected(vals):
        stats["fast"] += 1
        return set(vals)
    stats["fallback"] += 1
    return _ORIGINAL_FIND.__func__(cls, values, **options)


def _new(cls: type, *args: Any, **assumptions: Any) -> Any:
    if assumptions or not global_parameters.evaluate:
        return _ORIGINAL_NEW(cls, *args, **assumptions)
    try:
        key = (cls, *((type(a), a) for a in args))
        got = _RESULTS.get(key)
    except TypeError:  # an unhashable argument: let sympy report it
        return _ORIGINAL_NEW(cls, *args)
    if got is not None:
        stats["memo"] += 1
        return got
    out = _ORIGINAL_NEW(cls, *args)
    if len(_RESULTS) > _LIMIT:
        _RESULTS.clear()
    _RESULTS[key] = out
    return out


@contextlib.contextmanager
def fast_minmax() -> Iterator[None]:
    """Within the block, ``Max``/``Min`` are built through the shortcuts above (identical results)."""
    global _DEPTH
    with _LOCK:
        if _DEPTH == 0:
            MinMaxBase._find_localzeros = classmethod(_find_localzeros)  # type: ignore[method-assign,assignment]
            MinMaxBase.__new__ = _new  # type: ignore[method-assign,assignment]
        _DEPTH += 1
    try:
        yield
    finally:
        with _LOCK:
            _DEPTH -= 1
            if _DEPTH == 0:
                MinMaxBase._find_localzeros = _ORIGINAL_FIND  # type: ignore[method-assign]
                MinMaxBase.__new__ = _ORIGINAL_NEW  # type: ignore[method-assign]
