"""The kinematic pieces every claim is built from: the speed range of eqs. (3)-(4), the braking plan, and
the move an IV makes when its MPC is infeasible (the ``infeasible`` reading).

Expressions over the vocabulary (parameters symbolic); ``kinematics.speed_bounds`` evaluates the same
range on numbers (floats, arrays, Fractions).
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..interpretations import Interpretation
from ..vocabulary import SYM

h, v_max, a_max = SYM["h"], SYM["v_max"], SYM["a_max"]


@dataclass(frozen=True)
class SpeedRange:
    """The speeds reachable in the next slot, eqs. (3)-(4): lower <= u <= upper [m/s] (expressions)."""

    lower: sp.Expr
    upper: sp.Expr


def speed_range(v: sp.Expr, a: sp.Expr, *, top: sp.Expr = v_max, accel: sp.Expr = a_max) -> SpeedRange:
    """Eqs. (3)-(4): max(0, v + a h) <= u <= min(v_max, v + a_max h) [m/s]; *a* the braking in use."""
    return SpeedRange(sp.Max(0, v + a * h), sp.Min(top, v + accel * h))


def braking_speeds(start: sp.Expr, a: sp.Expr, horizon: int) -> list[sp.Expr]:
    """The constant maximal-braking plan from speed *start*: u_k = max(0, start + (k+1) a h), k = 0..N-1 [m/s]."""
    return [sp.Max(0, start + (k + 1) * a * h) for k in range(horizon)]


FALLBACK_ACTIONS = ("brake", "rule-brake", "hold")


def fallback_speed(interp: Interpretation, v: sp.Expr, *, class_a: sp.Expr, rule_a: sp.Expr) -> sp.Expr:
    """The speed [m/s] an IV holds over the next slot when its MPC is infeasible (reading ``infeasible``):
    ``brake``: max(0, v + a^i_min h) (its class's hardest braking, *class_a*); ``rule-brake``: with the rule's
    braking *rule_a*; ``hold``: v (keeps its speed). The paper says nothing (MPC (5), Theorems 1-2)."""
    action = interp.get("infeasible")
    if action == "hold":
        return v
    a = class_a if action == "brake" else rule_a
    return sp.Max(0, v + a * h)
