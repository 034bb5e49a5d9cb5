"""Every expression of a protocol is real and finite on the admissible domain: decided before any engine runs.

The whitelist parser (``provesafe.expr``) rejects a division by the constant 0 or the root of a constant
that is always negative; but ``sqrt(v - vL)`` or ``1/(v - vL)`` is real only on part of the domain, and an
engine that meets the other part crashes (or, worse, computes with ``nan``). ``check_domain(protocol, params)``
decides, for the concrete params, that every such node is defined on the whole domain the engines evaluate:

* distances: ``v``, ``vF`` in [0, v_max], ``vL`` in [min(0, lowest predicted leader speed), v_max] (MPC (5)
  evaluates the distance at predicted leader speeds, which may be negative unclipped), ``a`` in {a_i, a_h},
  the params of either vehicle class;
* the leader prediction (``speed``, ``advance``): ``vL`` in [0, v_max], ``k`` in [0, N - 1], ``a`` in {a_i, a_h};
* lane-change conditions (their right-hand sides, for both ``lane.a`` readings): speeds as above and the
  time ``T`` of Lemma 2 in [-v_max/|a_h|, v_max/|a_h|] (T = +-v/a_min).

A node ``b**e`` with a negative integer exponent needs ``b != 0`` on the domain, a fractional exponent ``b >= 0``
(``> 0`` if negative). Each is decided soundly: sympy's sign assumptions first (a ``True`` holds for every value
of the signed symbols), else exact rational interval arithmetic over the domain box, bisected up to
``MAX_BOXES`` sub-boxes; a point where the node is undefined (checked exactly) rejects the expression with that
witness, and a node neither shown defined nor refuted is rejected too, with that reason. Values are bounded by
``MAX_MAGNITUDE`` in magnitude (else floats would overflow). A float sample decides nothing here.
"""

from __future__ import annotations

import itertools
import json
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy as sp
from flint import fmpq

from .errors import InvalidVariant
from .interpretations import AMBIGUITIES, Interpretation
from .params import Params, fstr
from .protocol import K, Protocol

MAX_BOXES = 256
"""Sub-boxes the bisection may use per expression before the question counts as undecided."""
MAX_MAGNITUDE = Fraction(10) ** 100
"""Largest |value| [SI units] an expression may take on the domain (floats overflow near 1e308)."""
_SCALE_BITS = 64
_ZERO, _ONE = fmpq(0), fmpq(1)


def _q(x: Any) -> Any:
    x = Fraction(x)
    return fmpq(x.numerator, x.denominator)
HINT = ("An expression must be real and finite wherever the engines evaluate it (docs/formats.md#variant): e.g. "
        "write sqrt(Max(0, v - vL)) or divide by a quantity that is never 0.")


class _Undefined(Exception):
    """A node is (or may be) undefined on a box (the reason is worded only when it is shown)."""

    def __init__(self, node: sp.Expr, why: str) -> None:
        super().__init__(why)
        self.node = node
        self.why = why

    @property
    def reason(self) -> str:
        base = sp.sstr(self.node.base) if isinstance(self.node, sp.Pow) else sp.sstr(self.node)
        return self.why.replace("{base}", base)


class _Unbounded(Exception):
    """An expression uses a symbol without a bounded range (e.g. gap) where it matters."""


@dataclass(frozen=True)
class _Iv:
    """A closed interval with exact rational ends (python-flint ``fmpq``: exact like Fraction, faster)."""

    lo: Any
    hi: Any

    def __add__(self, o: _Iv) -> _Iv:
        return _Iv(self.lo + o.lo, self.hi + o.hi)

    def __mul__(self, o: _Iv) -> _Iv:
        p = (self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi)
        return _Iv(min(p), max(p))

    def power(self, n: int) -> _Iv:
        if n == 0:
            return _Iv(_ONE, _ONE)
        if n % 2 == 1:
            return _Iv(self.lo ** n, self.hi ** n)
        a, b = abs(self.lo), abs(self.hi)
        lo = _ZERO if self.lo <= 0 <= self.hi else min(a, b)
        return _Iv(lo ** n, max(a, b) ** n)

    def contains_zero(self) -> bool:
        return self.lo <= 0 <= self.hi


def _iroot(n: int, q: int) -> int:
    """floor(n ** (1/q)) for an integer n >= 0."""
    if n < 2:
        return n
    x = 1 << ((n.bit_length() + q - 1) // q)
    while True:
        y = ((q - 1) * x + n // x ** (q - 1)) // q
        if y >= x:
            break
        x = y
    while x ** q > n:
        x -= 1
    while (x + 1) ** q <= n:
        x += 1
    return x


def _root_bounds(x: Any, q: int) -> tuple[Any, Any]:
    """Rational lo <= x ** (1/q) <= hi (x >= 0), within 2**-64."""
    s = 1 << _SCALE_BITS
    scaled = fmpq(x) * s ** q
    num, den = int(scaled.p), int(scaled.q)
    lo_n = _iroot(num // den, q)
    hi_n = _iroot(-(-num // den), q) + 1
    return fmpq(lo_n, s), fmpq(hi_n, s)


def _eval(e: sp.Expr, env: Mapping[str, _Iv], proven: set[sp.Expr]) -> _Iv:
    """An exact interval enclosing *e* on the box *env*; raises _Undefined at a node not shown defined there."""
    if isinstance(e, sp.Symbol):
        if e.name not in env:
            raise _Unbounded(e.name)
        return env[e.name]
    if isinstance(e, sp.Rational):
        c = fmpq(int(e.p), int(e.q))
        return _Iv(c, c)
    if isinstance(e, sp.Add):
        out = _eval(e.args[0], env, proven)
        for a in e.args[1:]:
            out = out + _eval(a, env, proven)
        return out
    if isinstance(e, sp.Mul):
        out = _eval(e.args[0], env, proven)
        for a in e.args[1:]:
            out = out * _eval(a, env, proven)
        return out
    if isinstance(e, sp.Pow) and isinstance(e.exp, sp.Rational):
        base = _eval(e.base, env, proven)
        p, q = int(e.exp.p), int(e.exp.q)
        if q == 1 and p >= 0:
            return base.power(p)
        if q > 1 and not (base.lo > 0 or (base.lo >= 0 and p > 0) or e in proven):
            raise _Undefined(e, "the root of {base} needs it >= 0" + (" (> 0: negative power)" if p < 0 else ""))
        if p < 0 and base.contains_zero() and e not in proven:
            raise _Undefined(e, "the division by {base} needs it != 0")
        if q > 1:
            lo = _root_bounds(max(base.lo, _ZERO), q)[0]
            hi = _root_bounds(max(base.hi, _ZERO), q)[1]
            base = _Iv(lo, hi)
        if p < 0:
            if base.contains_zero():  # proven != 0 symbolically, but the enclosure is too wide to invert
                raise _Undefined(e, "the division by {base} cannot be bounded on this box")
            base = _Iv(1 / base.hi, 1 / base.lo)
        return base.power(abs(p))
    if isinstance(e, (sp.Max, sp.Min)):
        parts = [_eval(a, env, proven) for a in e.args]
        if isinstance(e, sp.Max):
            return _Iv(max(x.lo for x in parts), max(x.hi for x in parts))
        return _Iv(min(x.lo for x in parts), min(x.hi for x in parts))
    if isinstance(e, sp.Abs):
        x = _eval(e.args[0], env, proven)
        a, b = abs(x.lo), abs(x.hi)
        return _Iv(_ZERO if x.contains_zero() else min(a, b), max(a, b))
    raise _Undefined(e, f"no exact interval rule for {type(e).__name__} ({{base}})")


_RISKY: dict[sp.Expr, tuple[list[sp.Pow], set[sp.Expr]]] = {}


def _risky(expr: sp.Expr) -> tuple[list[sp.Pow], set[sp.Expr]]:
    """The nodes that may be undefined (negative or fractional powers) and those sympy shows defined (memo)."""
    if expr not in _RISKY:
        nodes = [n for n in sp.preorder_traversal(expr) if isinstance(n, sp.Pow)
                 and not (isinstance(n.exp, sp.Integer) and int(n.exp) >= 0)]
        if len(_RISKY) > 4096:
            _RISKY.clear()
        _RISKY[expr] = (nodes, {n for n in nodes if _symbolically_defined(n)})
    return _RISKY[expr]


def _symbolically_defined(node: sp.Pow) -> bool:
    """sympy's assumptions (the signed symbols of the vocabulary) show the node defined for all values."""
    b, ex = node.base, node.exp
    try:
        if isinstance(ex, sp.Integer):
            return bool(b.is_zero is False)
        return bool(b.is_positive) or (bool(b.is_nonnegative) and bool(ex.is_positive))
    except (TypeError, ValueError, RecursionError):
        return False


def _witness(node: sp.Expr, env: Mapping[str, _Iv]) -> dict[str, Fraction] | None:
    """A corner or the centre of the box where the node is undefined (checked exactly), if one is."""
    names = sorted(env)
    corners = itertools.islice(itertools.product(*((env[n].lo, env[n].hi) for n in names)), 32)
    base, ex = node.base, node.exp  # type: ignore[attr-defined]
    for pt in [tuple((env[n].lo + env[n].hi) / 2 for n in names), *corners]:
        at = {n: Fraction(int(x.p), int(x.q)) for n, x in zip(names, pt, strict=True)}
        sub = {s: sp.Rational(at[s.name].numerator, at[s.name].denominator) for s in base.free_symbols
               if s.name in at}
        try:
            val = base.xreplace(sub)
            if val.free_symbols or not val.is_number:
                continue
            if (ex.is_negative and val == 0) or (not isinstance(ex, sp.Integer) and bool(val.is_negative)):
                used = {s.name for s in base.free_symbols}
                return {n: x for n, x in at.items() if n in used}
        except (TypeError, ValueError, ZeroDivisionError):
            continue
    return None


INTEGER_SYMBOLS = frozenset({"k"})
"""Symbols that take whole values only (the horizon index k): split at integers, so a pole at k = 3 is found."""


def _split(env: Mapping[str, _Iv]) -> tuple[dict[str, _Iv], ...]:
    def width(n: str) -> Any:
        return env[n].hi - env[n].lo

    name = max(env, key=width)
    iv = env[name]
    if name in INTEGER_SYMBOLS:
        lo, hi = int(iv.lo.ceil()), int(iv.hi.floor())  # the integers in the interval
        if lo > hi:
            return ()
        if lo == hi:
            return ({**env, name: _Iv(fmpq(lo), fmpq(lo))},)
        mid = (lo + hi) // 2
        return ({**env, name: _Iv(fmpq(lo), fmpq(mid))}, {**env, name: _Iv(fmpq(mid + 1), fmpq(hi))})
    mid = (iv.lo + iv.hi) / 2
    return {**env, name: _Iv(iv.lo, mid)}, {**env, name: _Iv(mid, iv.hi)}


def require_real(expr: sp.Expr, box: Mapping[str, tuple[Fraction, Fraction]], *, field: str,
                 source: str | None, context: str) -> _Iv | None:
    """Raise InvalidVariant naming *field* unless *expr* is real and finite on the whole *box*; its enclosure
    (None when the expression holds a symbol without a bounded range, which is then allowed only outside every
    root and denominator)."""
    nodes, proven = _risky(expr)
    work = [{n: _Iv(_q(lo), _q(hi)) for n, (lo, hi) in box.items()}]
    hull: _Iv | None = None
    boxes = 0
    while work:
        env = work.pop()
        try:
            iv = _eval(expr, env, proven)
        except _Unbounded as exc:
            open_nodes = [n for n in nodes if n not in proven and any(s.name == str(exc) for s in n.free_symbols)]
            if open_nodes:
                raise InvalidVariant(f"cannot be shown real: {sp.sstr(open_nodes[0])} depends on {exc}, which has no "
                                     f"bounded range ({context})", source=source, field=field, value=str(expr),
                                     hint=HINT) from None
            return None
        except _Undefined as exc:
            w = _witness(exc.node, env) if boxes < 16 or all(iv.lo == iv.hi for iv in env.values()) else None
            if w is not None:
                at = ", ".join(f"{n}={fstr(x)}" for n, x in w.items())
                raise InvalidVariant(f"is not real on the whole admissible domain: {exc.reason}, but at {at} it is not "
                                     f"({context})", source=source, field=field, value=str(expr), hint=HINT) from None
            boxes += 1
            if boxes > MAX_BOXES:
                raise InvalidVariant(f"cannot be shown real on the whole admissible domain: {exc.reason}, and exact "
                                     f"interval arithmetic over {MAX_BOXES} sub-boxes neither proves nor refutes it "
                                     f"({context})", source=source, field=field, value=str(expr),
                                     hint=HINT) from None
            work.extend(_split(env))
            continue
        hull = iv if hull is None else _Iv(min(hull.lo, iv.lo), max(hull.hi, iv.hi))
    if hull is not None and max(abs(hull.lo), abs(hull.hi)) > _q(MAX_MAGNITUDE):
        raise InvalidVariant(f"takes values beyond 1e100 in magnitude on the admissible domain ({context}); floats "
                             "would overflow", source=source, field=field, value=str(expr), hint=HINT)
    return hull


def _readings(ambiguity: str) -> Iterator[Interpretation]:
    for option in AMBIGUITIES[ambiguity].options:
        yield Interpretation({ambiguity: option})


@dataclass(frozen=True)
class _Item:
    field: str
    expr: sp.Expr
    kind: str  # "prediction-speed", "prediction", "distance", "condition"
    uses_a: bool
    note: str


_ITEMS: dict[str, list[_Item]] = {}


def _items(protocol: Protocol) -> list[_Item]:
    """Every expression to check, parameters still symbols (built once per protocol definition)."""
    key = protocol.hash()
    if key in _ITEMS:
        return _ITEMS[key]
    out: list[_Item] = []
    k = sp.Symbol("k")
    for reading in _readings("lead.index"):
        speed, advance = protocol.leader_prediction(Interpretation({**reading.choices, "lead.clip": "none"}))
        out.append(_Item("prediction.speed", speed.xreplace({K: k}), "prediction-speed", True, reading.label()))
        out.append(_Item("prediction.advance", advance.xreplace({K: k}), "prediction", True, reading.label()))
    for name, d in protocol.distances.items():
        out.append(_Item(f"distances.{name}", d.expr, "distance", "a" in d.args, ""))
    for cid in protocol.conditions:
        for reading in _readings("lane.a"):
            out.append(_Item(f"conditions.{cid}", protocol.condition_rhs(cid, reading), "condition", False,
                             reading.label()))
    if len(_ITEMS) > 32:
        _ITEMS.pop(next(iter(_ITEMS)))
    _ITEMS[key] = out
    return out


def check_domain(protocol: Protocol, params: Params) -> None:
    """Raise InvalidVariant (naming the key) unless every expression of *protocol* is real and finite wherever the
    engines evaluate it with *params* (see the module docstring). Memoised per definition and params values."""
    key = (protocol.hash(), json.dumps(params.to_dict() | {"name": ""}, sort_keys=True))
    if key in _DONE:
        return
    src = protocol.origin
    vmax = max(params.iv.v_max, params.hv.v_max)
    n = params.horizon
    ctx = f"with params {params.name!r}"
    items = _items(protocol)

    def point(x: Fraction) -> tuple[Fraction, Fraction]:
        return (x, x)

    def fixed(cls: str, a: str | None) -> dict[str, tuple[Fraction, Fraction]]:
        vals = params.values(cls)
        out = {name: point(v) for name, v in vals.items()}
        if a is not None:
            out["a"] = point(vals[a])
        return out

    vl_low = Fraction(0)
    for it in items:
        if not it.kind.startswith("prediction"):
            continue
        for a in ("a_i", "a_h"):
            box = {**fixed("iv", a), "vL": (Fraction(0), vmax), "k": (Fraction(0), Fraction(n - 1))}
            hull = require_real(it.expr, box, field=it.field, source=src,
                                context=f"{ctx}, {it.note}, a = {a}, k in [0, {n - 1}]")
            if it.kind == "prediction-speed" and hull is not None:
                vl_low = min(vl_low, Fraction(int(hull.lo.p), int(hull.lo.q)))
    speeds = {"v": (Fraction(0), vmax), "vF": (Fraction(0), vmax), "vL": (vl_low, vmax)}
    t_max = vmax / abs(params.a_h)
    for it in items:
        if it.kind == "distance":
            slots: tuple[str | None, ...] = ("a_i", "a_h") if it.uses_a else (None,)
            for cls in ("iv", "hv"):
                for slot in slots:
                    require_real(it.expr, {**fixed(cls, slot), **speeds}, field=it.field, source=src,
                                 context=f"{ctx}, {cls.upper()} class" + (f", a = {slot}" if slot else "")
                                 + ", speeds in [0, v_max], vL down to the lowest predicted leader speed "
                                 + fstr(vl_low))
        elif it.kind == "condition":
            for cls in ("iv", "hv"):
                require_real(it.expr, {**fixed(cls, None), **speeds, "T": (-t_max, t_max)}, field=it.field,
                             source=src, context=f"{ctx}, {it.note}, {cls.upper()} class, T in "
                             f"[-{fstr(t_max)}, {fstr(t_max)}] s")
    _DONE.add(key)


_DONE: set[tuple[str, str]] = set()


__all__ = ["MAX_BOXES", "MAX_MAGNITUDE", "check_domain", "require_real"]
