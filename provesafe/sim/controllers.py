"""IV controllers: which first move an IV applies (MPC (5) with the rule table's distance and braking).

The theorems claim safety for *any* feasible solution of MPC (5), so the simulator can apply, instead
of the optimum, another feasible first move (``Scenario.iv_choice``):

* ``optimal``: the MPC optimum of the Table I objective (``mpc.FastMPC``: warm active set, batched
  interior point, Clarabel fallback; every answer KKT-checked);
* ``brake`` / ``min-feasible``: the maximal-braking plan's first move max(0, v + a h), a the rule's
  braking (it is the smallest admissible speed, so both choices coincide);
* ``max-feasible``: the largest feasible first move u* (no solver: the feasible first moves form the
  interval [lower, u*] because every horizon margin is non-increasing in each planned speed);
* a callback ``iv_move(ctx)`` (adversary): any value, clamped into [lower, u*].

MPC (5) is feasible iff the maximal-braking plan is. When it is infeasible, the interpretation
``infeasible`` decides: ``brake`` (a^i_min), ``rule-brake`` (the rule's a) or ``hold`` (previous speed).
In exact mode every decision is exact: u* by exact bisection (``largest_first_move_exact``), and an
``optimal`` float first move is converted with Fraction(float) and re-checked exactly; if the check
fails (an optimum on the boundary, off by rounding) the status is ``inexact:nearest-feasible`` and the IV
applies min(first move, u*) with the exact u* (exactly feasible, monotone models; MPC (5) is feasible there,
so the ``infeasible`` reading does not apply), else ``inexact:<infeasible reading>``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..mpc import HorizonModel

INFEASIBLE_ACTIONS = ("brake", "rule-brake", "hold")


@dataclass(frozen=True)
class MoveContext:
    """What an ``iv_move`` callback sees: the state (v, vL [m/s], gap [m]), the rule key, and the feasible
    first moves [lower, upper] of MPC (5) (upper = u*, the largest feasible one) [m/s]."""

    step: int
    vehicle: int
    rule_key: str
    v: Any
    vL: Any
    gap: Any
    lower: Any
    upper: Any
    exact: bool


IVMove = Callable[[MoveContext], Any]


def fallback_speed(action: str, v: Any, model: HorizonModel, a_class: Any) -> Any:
    """The speed an IV applies when its MPC is infeasible, per the ``infeasible`` reading [m/s]: the numeric
    form of ``claims.kinematic.fallback_speed`` (``brake``: max(0, v + a_class h); ``rule-brake``: with the
    rule's braking; ``hold``: v), for a Fraction, a float or a numpy array of speeds (tests compare the two)."""
    if action == "hold":
        return v if isinstance(v, Fraction | np.ndarray) else float(v)
    a = a_class if action == "brake" else model.a_plan
    if isinstance(v, Fraction):
        return max(Fraction(0), v + Fraction(a) * model.h)
    if isinstance(v, np.ndarray):
        return np.maximum(0.0, v + float(a) * float(model.h))
    return max(0.0, float(v) + float(a) * float(model.h))


def clamp(value: Any, lower: Any, upper: Any) -> Any:
    return max(lower, min(upper, value))
