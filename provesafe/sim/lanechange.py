"""Multi-lane pieces (Section III): safety-related sets (eqs. (9)-(13)) and the lane-change conditions.

Vehicles are seen through a ``LaneView`` (positions x [m], current lanes beta, target lanes alpha
(alpha = beta for a vehicle without a request), states s(t-h) in free / wait / processing, classes).
For HVs ahead, IVs read a turn light that is on as state ``processing`` (Section III): the caller puts
``processing`` in ``state`` for such HVs.

* ``safety_sets(view, i)``: C+_I1, C+_I2, C+_H, C-_I, C-_H and C^Yield of vehicle i, literally as
  printed (C+_H and C-_H contain every HV ahead / behind, in any lane, as eq. (11) and (13) say).
* ``lane_change_conditions(...)``: the lane-change protocol (i)-(iv) for an IV in state wait, with the
  right-hand sides from ``Protocol.condition_rhs`` (never re-typed).

The multi-lane stepping loop (MPC (15) with a fixed steering profile) is NOT implemented yet:
``run_multilane`` raises a ProvesafeError saying so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import sympy as sp

from ..compile import exact_function
from ..errors import ProvesafeError
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from .api import Scenario, Trace

STATES = ("free", "wait", "processing")


@dataclass(frozen=True)
class LaneView:
    """The multi-lane world at time t (one entry per vehicle)."""

    x: Sequence[Any]
    beta: Sequence[int]
    alpha: Sequence[int]
    state: Sequence[str]
    cls: Sequence[str]


@dataclass(frozen=True)
class SafetySets:
    """The safety-related sets of one vehicle (vehicle indices), eqs. (9)-(13)."""

    plus_i1: frozenset[int]
    plus_i2: frozenset[int]
    plus_h: frozenset[int]
    minus_i: frozenset[int]
    minus_h: frozenset[int]
    yield_: frozenset[int]


def safety_sets(view: LaneView, i: int) -> SafetySets:
    """C+_I1 (9), C+_I2 (10), C+_H (11), C-_I (12), C-_H (13) and C^Yield (14) of vehicle *i*."""
    beta = np.array(view.beta)
    alpha = np.array(view.alpha)
    state = np.array(view.state)
    iv = np.array([c == "iv" for c in view.cls])
    others = np.arange(len(beta)) != i
    ahead = np.array([view.x[i] <= xj for xj in view.x])
    behind = np.array([view.x[i] >= xk for xk in view.x])
    own = {beta[i], alpha[i]}
    in_own = np.isin(beta, list(own))
    plans_own = np.isin(alpha, list(own)) | in_own
    plus_i1 = iv & others & ahead & in_own & (state == "free")
    plus_i2 = iv & others & ahead & plans_own & np.isin(state, ["wait", "processing"])
    plus_h = ~iv & ahead & others
    minus_i = iv & others & behind & (in_own | (np.isin(alpha, list(own)) & (state == "processing")))
    minus_h = ~iv & behind & others
    yield_ = others & ahead & ((beta == beta[i]) | (alpha == beta[i])) & (state == "processing")

    def s(mask: np.ndarray) -> frozenset[int]:
        return frozenset(int(k) for k in np.nonzero(mask)[0])

    return SafetySets(s(plus_i1), s(plus_i2), s(plus_h), s(minus_i), s(minus_h), s(yield_))


@dataclass(frozen=True)
class ConditionResult:
    """One lane-change condition: holds, and its worst signed margin gap - rhs [m] (None: vacuous)."""

    id: str
    holds: bool
    margin: Any


def lane_change_conditions(protocol: Protocol, interp: Interpretation | None, params: Params, view: LaneView,
                           v: Sequence[Any], i: int, *, T: Any) -> list[ConditionResult]:
    """The lane-change protocol (i)-(iv) for IV *i* in state wait (Section III.B).

    c^j: the vehicle of C+_I1 minimising x(c) - x(c^i) + d_s(v(c), a) (MPC (15)); c^l: the vehicle of
    C*_I2 u C+_H with the smallest x (``cstar`` literal: C*_I2 = C+_I2); (iii) over C-_I, (iv) over C-_H
    with the time T [s]. v: speeds over the previous slot [m/s]. Exact for Fraction inputs.
    """
    interp = interp or Interpretation()
    sets = safety_sets(view, i)
    values = params.subs("iv")

    def rhs(cid: str) -> Any:
        expr = protocol.condition_rhs(cid, interp).xreplace(values)
        t_exact = sp.Rational(T.numerator, T.denominator) if hasattr(T, "denominator") else sp.nsimplify(T)
        expr = expr.xreplace({s: t_exact for s in expr.free_symbols if s.name == "T"})  # type: ignore
        names = sorted(s.name for s in expr.free_symbols)  # type: ignore[attr-defined]
        fn = exact_function(expr, names)
        return fn, names

    out: list[ConditionResult] = []
    xi = view.x[i]
    ds_fn, ds_names = rhs("iv.ii")
    # (i) to c^j in C+_I1
    if sets.plus_i1:
        def key(c: int) -> Any:
            return view.x[c] - xi + _call(ds_fn, ds_names, v=v[c])

        j = min(sets.plus_i1, key=key)
        fn, names = rhs("iv.i")
        m = view.x[j] - xi - _call(fn, names, v=v[i], vL=v[j])
        out.append(ConditionResult("iv.i", m >= 0, m))
    else:
        out.append(ConditionResult("iv.i", True, None))
    # (ii) to c^l
    cand = sets.plus_i2 | sets.plus_h
    if cand:
        l_ = min(cand, key=lambda c: view.x[c])
        m = view.x[l_] - xi - _call(ds_fn, ds_names, v=v[i])
        out.append(ConditionResult("iv.ii", m >= 0, m))
    else:
        out.append(ConditionResult("iv.ii", True, None))
    # (iii) every c^k in C-_I
    fn, names = rhs("iv.iii")
    ms = [xi - view.x[k] - _call(fn, names, vF=v[k]) for k in sets.minus_i]
    out.append(ConditionResult("iv.iii", all(m >= 0 for m in ms), min(ms) if ms else None))
    fn, names = rhs("iv.iv")
    ms = [xi - view.x[k] - _call(fn, names) for k in sets.minus_h]
    out.append(ConditionResult("iv.iv", all(m >= 0 for m in ms), min(ms) if ms else None))
    return out


def _call(fn: Any, names: list[str], **args: Any) -> Any:
    return fn(*[args[n] for n in names])


def run_multilane(scenario: Scenario, protocol: Protocol, params: Params, interpretation: Interpretation | None,
                  **options: Any) -> Trace:
    """Not implemented yet: the multi-lane stepping loop (FSM, MPC (15), HV lane changes)."""
    raise ProvesafeError("the multi-lane simulator (lane changes, MPC (15)) is not implemented yet; only "
                         "single-lane scenarios can be simulated", field="scenario", value=scenario.name,
                         hint="Use one lane and no target_lane.")
