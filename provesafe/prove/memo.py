"""Memoised parameter substitution and claim keys for ``provesafe prove`` (speed only).

Substituting the paper's parameters (``Params.subs``) into the claims rebuilds every ``Max`` /
``Min`` node, and sympy's ``Max`` constructor compares its arguments pairwise: that dominated the
run. The claims of different obligations and readings share most of their subtrees (D0_s at the
same speeds, the same braking plan), so ``xreplace`` here remembers the result for every subtree
and rule. It follows ``sympy.Basic._xreplace`` node for node (same ``changed`` flag, same
``func(*args)`` rebuild), so the expressions are identical to ``expr.xreplace(rule)``.
``cached`` remembers the pure claim/expression builders by content (``provesafe.buildcache``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import sympy as sp
from sympy.core.basic import Basic
from sympy.printing.str import StrPrinter

from .. import buildcache
from ..claims import Bound, Claim
from ..interpretations import AMBIGUITIES, Interpretation
from ..protocol import Protocol

T = TypeVar("T")
_BASIC_XREPLACE = Basic._xreplace
_MEMO: dict[frozenset[tuple[Any, Any]], dict[Basic, tuple[Basic, bool]]] = {}
_LIMIT = 200000


def _rule_key(rule: dict[sp.Basic, sp.Basic]) -> frozenset[tuple[Any, Any]]:
    """The rule's content (sympy objects hash and compare structurally)."""
    return frozenset(rule.items())


def _xr(e: Basic, rule: dict[sp.Basic, sp.Basic], memo: dict[Basic, tuple[Basic, bool]]) -> tuple[Basic, bool]:
    got = memo.get(e)
    if got is not None:
        return got
    if type(e)._xreplace is not _BASIC_XREPLACE:  # a class with its own rule: defer to sympy
        out = e._xreplace(rule)
    elif e in rule:
        out = (rule[e], True)
    else:
        args = []
        changed = False
        for a in e.args:
            if isinstance(a, Basic):
                na, ch = _xr(a, rule, memo)
                args.append(na)
                changed |= ch
            elif getattr(a, "_xreplace", None) is not None:
                na, ch = a._xreplace(rule)
                args.append(na)
                changed |= ch
            else:
                args.append(a)
        out = (e.func(*args), True) if changed else (e, False)
    memo[e] = out
    return out


def xreplace(expr: sp.Basic, rule: dict[sp.Basic, sp.Basic]) -> sp.Basic:
    """``expr.xreplace(rule)`` with every subtree's result remembered (identical output)."""
    if not rule:
        return expr
    key = _rule_key(rule)
    memo = _MEMO.get(key)
    if memo is None or len(memo) > _LIMIT:
        memo = _MEMO[key] = {}
    return _xr(expr, rule, memo)[0]


def substituted(claim: Claim, values: dict[sp.Basic, sp.Basic]) -> Claim:
    """``claim.substituted(values)`` through the memoised ``xreplace`` (identical claim)."""
    return Claim(claim.id, claim.statement, claim.variables,
                 tuple(Bound(xreplace(b.expr, values), b.label, b.strict) for b in claim.constraints),
                 {k: xreplace(m, values) for k, m in claim.margins.items()},
                 None if claim.gap_hypothesis is None else xreplace(claim.gap_hypothesis, values),
                 claim.source, claim.depends_on, list(claim.notes))


def claim_key(claim: Claim, *, labels: bool = False) -> tuple[Any, ...]:
    """A structural key of a claim: variables, constraints (expr, strict[, label]), margins (label, expr).

    With ``labels`` it covers everything ``decide`` reads (the constraint labels name the pieces and
    the worst-gap bounds), so equal keys give identical decisions whatever was decided before.
    sympy expressions hash and compare structurally, so equal keys mean identical claims.
    """
    cons = tuple((b.expr, b.strict, b.label) if labels else (b.expr, b.strict) for b in claim.constraints)
    return (claim.variables, cons, tuple(sorted(claim.margins.items(), key=lambda kv: kv[0])))


def interp_key(interp: Interpretation | None) -> tuple[str, ...]:
    """The full reading (every ambiguity, defaults filled in): the protocol and the claim builders read an
    interpretation only through ``Interpretation.get``, so equal keys give identical expressions."""
    interp = interp or Interpretation()
    return tuple(interp.get(a) for a in sorted(AMBIGUITIES))


def cached(fn: Callable[..., T], protocol: Protocol, key: str, interp: Interpretation | None, *args: Any,
           **kw: Any) -> T:
    """``fn(protocol, key, interp, *args, **kw)`` remembered by content (``provesafe.buildcache``: the
    protocol's definition hash and the options of the ambiguities the builder read). The result is
    shared: callers must not mutate it."""
    return buildcache.cached(fn, protocol, key, interp, *args, **kw)


_STR: dict[Basic, str] = {}


class _MemoStrPrinter(StrPrinter):
    """sympy's ``StrPrinter`` (default settings) remembering the text of every subexpression.

    The text of a node does not depend on where it is printed, except for a ``Float`` (``full_prec``
    'auto' strips zeros below the top level), so Floats are never remembered; equal expressions get
    the text ``sympy.sstr`` gives them."""

    def _print(self, expr: Any, **kwargs: Any) -> str:
        if kwargs or not isinstance(expr, Basic) or isinstance(expr, sp.Float):
            return str(super()._print(expr, **kwargs))
        got = _STR.get(expr)
        if got is None:
            got = str(super()._print(expr))
            if len(_STR) > _LIMIT:
                _STR.clear()
            _STR[expr] = got
        return got


def sstr(expr: sp.Basic) -> str:
    """``sympy.sstr(expr)``, with the text of shared subexpressions remembered (identical output)."""
    return str(_MemoStrPrinter().doprint(expr))
