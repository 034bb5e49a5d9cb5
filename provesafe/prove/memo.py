"""Memoised parameter substitution and claim keys for ``provesafe prove`` (speed only).

Substituting the paper's parameters (``Params.subs``) into the claims rebuilds every ``Max`` /
``Min`` node, and sympy's ``Max`` constructor compares its arguments pairwise: that dominated the
run. The claims of different obligations and readings share most of their subtrees (D0_s at the
same speeds, the same braking plan), so ``xreplace`` here remembers the result for every subtree
and rule. It follows ``sympy.Basic._xreplace`` node for node (same ``changed`` flag, same
``func(*args)`` rebuild), so the expressions are identical to ``expr.xreplace(rule)``.
``cached`` remembers the pure claim/expression builders per (protocol, rule, full reading).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import sympy as sp
from sympy.core.basic import Basic

from ..claims import Bound, Claim
from ..interpretations import AMBIGUITIES, Interpretation
from ..protocol import Protocol

_BASIC_XREPLACE = Basic._xreplace
_MEMO: dict[tuple[tuple[Any, Any], ...], dict[Basic, tuple[Basic, bool]]] = {}
_LIMIT = 200000


def _rule_key(rule: dict[sp.Basic, sp.Basic]) -> tuple[tuple[Any, Any], ...]:
    return tuple(sorted(rule.items(), key=lambda kv: sp.srepr(kv[0])))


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


def _freeze(x: Any) -> Any:
    if isinstance(x, list):
        return ("list", tuple(_freeze(y) for y in x))
    if isinstance(x, dict):
        return ("dict", tuple(sorted((k, _freeze(v)) for k, v in x.items())))
    return x


_CALLS: dict[tuple[Any, ...], tuple[object, Any]] = {}

T = TypeVar("T")


def cached(fn: Callable[..., T], protocol: Protocol, key: str, interp: Interpretation | None, *args: Any,
           **kw: Any) -> T:
    """``fn(protocol, key, interp, *args, **kw)`` remembered (a pure builder of sympy expressions/claims
    from ``provesafe.claims`` or the protocol). The result is shared: callers must not mutate it."""
    k = (fn.__module__, fn.__qualname__, id(protocol), key, interp_key(interp), _freeze(args), _freeze(kw))
    got = _CALLS.get(k)
    if got is None or got[0] is not protocol:
        if len(_CALLS) > 20000:
            _CALLS.clear()
        got = (protocol, fn(protocol, key, interp, *args, **kw))
        _CALLS[k] = got
    return got[1]  # type: ignore[return-value]
