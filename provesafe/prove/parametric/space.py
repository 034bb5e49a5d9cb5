"""The admissible parameter space of the paper's model and its cells.

Parameters (Section II, params file): h > 0 [s], d_min >= 0 [m], a_i < a_h < 0 [m/s^2] (IVs
brake harder, the class ordering of the params file), a_max > 0 [m/s^2], v_max > 0 [m/s], and
the horizon N >= 1 [slots]. A claim's a_max / v_max are those of its vehicle class; the symbolic
claims have one a_max and one v_max symbol, so the space has six real parameters (plus the lane
width W > 0 for Lemma 2).

A ``Cell`` is the admissible space intersected with extra polynomial conditions on the
parameters (the pieces of a "holds exactly when" split). ``sample`` draws exact rational
parameter sets inside a cell from a spread of regimes: the dimensionless ratios that decide
the claims (v_max / (|a_i| h), d_min / (|a_i| h^2), a_h / a_i, a_max / |a_i|) range over many
orders of magnitude, with d_min = 0 and near-boundary values drawn on purpose.
"""

from __future__ import annotations

import random
from collections.abc import Iterable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy as sp

from ...errors import InvalidParams
from ...params import Params, VehicleClass, validate
from ...vocabulary import SYM
from .polys import Cond, xrep

h, d_min, a_i, a_h, a_max, v_max, W = (SYM[n] for n in ("h", "d_min", "a_i", "a_h", "a_max", "v_max", "W"))
PARAMS: tuple[sp.Symbol, ...] = (h, d_min, a_i, a_h, a_max, v_max)

#: the admissible set (the params file's validation), as conditions
BASE: tuple[Cond, ...] = (
    Cond(h, True, "h > 0"),
    Cond(d_min, False, "d_min >= 0"),
    Cond(-a_h, True, "a_h < 0"),
    Cond(a_h - a_i, True, "a_i < a_h"),
    Cond(-a_i, True, "a_i < 0"),
    Cond(a_max, True, "a_max > 0"),
    Cond(v_max, True, "v_max > 0"),
)
LANE: Cond = Cond(W, True, "W > 0")


@dataclass(frozen=True)
class Cell:
    """The admissible parameters satisfying every condition of ``conds`` (and ``d_min = 0`` when ``dmin_zero``)."""

    conds: tuple[Cond, ...] = ()
    dmin_zero: bool = False
    horizon: str = ""  # "" every N >= 1, "N = 1", or "N >= 2"

    def all_conds(self) -> list[Cond]:
        base = [c for c in BASE if not (self.dmin_zero and c.expr == d_min)]
        return [*base, *self.conds]

    def subs(self) -> dict[sp.Symbol, sp.Expr]:
        return {d_min: sp.Integer(0)} if self.dmin_zero else {}

    def with_(self, c: Cond) -> Cell:
        return Cell((*self.conds, c), self.dmin_zero, self.horizon)

    def with_horizon(self, horizon: str) -> Cell:
        return Cell(self.conds, self.dmin_zero, horizon)

    def with_dmin_zero(self) -> Cell:
        return Cell(self.conds, True, self.horizon)

    def shown(self) -> list[Cond]:
        """The cell's conditions as displayed: with d_min = 0 substituted when the cell fixes it."""
        if not self.dmin_zero:
            return list(self.conds)
        out = []
        for c in self.conds:
            e = sp.expand(xrep(c.expr, {d_min: sp.Integer(0)}))
            if e.is_number and ((c.strict and e > 0) or (not c.strict and e >= 0)):
                continue
            out.append(Cond(e, c.strict, c.label))
        return out

    def label(self) -> str:
        from .polys import pretty
        parts = ([self.horizon] if self.horizon else []) + (["d_min = 0"] if self.dmin_zero else []) + \
            [pretty(c) for c in self.shown()]
        return " and ".join(parts) or "every admissible parameter set"

    def is_whole(self) -> bool:
        return not self.conds and not self.dmin_zero and not self.horizon

    def min_horizon(self) -> int:
        return 2 if self.horizon == "N >= 2" else 1

    def contains(self, values: dict[sp.Symbol, sp.Rational]) -> bool:
        """Whether the exact parameter values lie in the cell (conditions compiled once, evaluated exactly)."""
        if self.dmin_zero and values.get(d_min, 0) != 0:
            return False
        checks = _checks(self)
        args = [Fraction(int(values[s].p), int(values[s].q)) if s in values else Fraction(0) for s in _ARGS]
        for f, strict in checks:
            x = f(*args)
            if (strict and not x > 0) or (not strict and not x >= 0):
                return False
        return True

    def to_dict(self) -> dict[str, object]:
        from .polys import pretty
        return {"d_min_zero": self.dmin_zero, "horizon": self.horizon or "N >= 1",
                "conditions": [pretty(c) for c in self.shown()],
                "exprs": [[sp.sstr(c.expr), c.strict] for c in self.shown()], "text": self.label()}


WHOLE = Cell()
_ARGS = (*PARAMS, W)
_CHECKS: dict[Cell, list[tuple[object, bool]]] = {}


def _checks(cell: Cell) -> list[tuple[Any, bool]]:
    got = _CHECKS.get(cell)
    if got is None:
        from ...compile import exact_function
        names = [s.name for s in _ARGS]  # type: ignore[attr-defined]
        got = [(exact_function(c.expr, names), c.strict) for c in cell.all_conds()]
        if len(_CHECKS) > 5000:
            _CHECKS.clear()
        _CHECKS[cell] = got  # type: ignore[assignment]
    return got  # type: ignore[return-value]


def values(p: Params, cls: str = "iv") -> dict[sp.Symbol, sp.Rational]:
    """The parameter symbols' exact values in *p* (class *cls* for a_max, v_max)."""
    return dict(p.subs(cls))


def _rat(x: float, digits: int = 3) -> Fraction:
    """A short exact rational near x (x > 0)."""
    if x == 0:
        return Fraction(0)
    import math
    e = math.floor(math.log10(abs(x)))
    scale = Fraction(10) ** (digits - 1 - e)
    return Fraction(round(x * float(scale))) / scale if round(x * float(scale)) else Fraction(1) / scale


def _draw(rng: random.Random, horizon: int) -> Params | None:
    """One parameter set of a spread of regimes, or None when it falls outside the params file's sane ranges
    (``params.RANGES``; the sampling only searches, the proofs cover every admissible value)."""
    hh = _rat(10 ** rng.uniform(-3, 0))
    ai = -_rat(10 ** rng.uniform(-0.5, 1.5))
    ratio = rng.choice([rng.uniform(0.05, 0.95), rng.uniform(0.9, 0.999), rng.uniform(0.01, 0.1)])
    ah = ai * _rat(ratio)
    if not ai < ah < 0:
        ah = ai / 2
    scale_v = -ai * hh
    mode = rng.random()
    if mode < 0.5:
        vm = _rat(float(scale_v) * 10 ** rng.uniform(0.5, 4))
    elif mode < 0.8:
        vm = _rat(float(scale_v) * 10 ** rng.uniform(-2, 0.5))
    else:
        vm = _rat(float(scale_v) * rng.choice([0.1, 0.3, 0.5, 1, 1.5, 2, 3, 5]))
    dm_mode = rng.random()
    dm = Fraction(0) if dm_mode < 0.25 else _rat(float(-ai * hh * hh) * 10 ** rng.uniform(-2, 4))
    am = _rat(float(-ai) * 10 ** rng.uniform(-2, 1))
    iv = VehicleClass(ai, am, vm)
    hv = VehicleClass(ah, am, vm)
    p = Params(name="sample", h=hh, d_min=dm, horizon=horizon, lane_width=Fraction(37, 10), iv=iv, hv=hv,
               vehicle_length=Fraction(9, 2))
    try:
        validate(p)
    except InvalidParams:
        return None
    return p


_SAMPLES: dict[tuple[Any, ...], list[Params]] = {}


def sample(cell: Cell, n: int, *, seed: int = 0, horizon: int = 1, tries: int = 4000,
           include: Iterable[Params] = ()) -> list[Params]:
    """Up to *n* exact admissible parameter sets in *cell* (deterministic for a seed); *include* first.
    Remembered per arguments."""
    include = tuple(include)
    key = (cell, n, seed, horizon, tries, include)
    if key not in _SAMPLES:
        if len(_SAMPLES) > 5000:
            _SAMPLES.clear()
        _SAMPLES[key] = _sample(cell, n, seed=seed, horizon=horizon, tries=tries, include=include)
    return list(_SAMPLES[key])


def _sample(cell: Cell, n: int, *, seed: int, horizon: int, tries: int, include: tuple[Params, ...]) -> list[Params]:
    rng = random.Random(seed)
    horizon = max(horizon, cell.min_horizon())
    if cell.horizon == "N = 1":
        horizon = 1
    out: list[Params] = []
    for p in include:
        p2 = p.with_(horizon=horizon, d_min=Fraction(0)) if cell.dmin_zero else p.with_(horizon=horizon)
        if cell.contains(values(p2)) and p2 not in out:
            out.append(p2)
    k = 0
    while len(out) < n and k < tries:
        k += 1
        drawn = _draw(rng, horizon)
        if drawn is None:
            continue
        p = drawn
        if cell.dmin_zero:
            p = p.with_(d_min=Fraction(0))
        if cell.contains(values(p)):
            out.append(p)
    return out
