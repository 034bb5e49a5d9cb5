"""The lane-change half of the paper (Section III.B) as claims: the conditions (i)-(iv) and the HV rule's
(i)-(ii), MPC (15)'s rows for c^j and c^l, the choice of c^j, and Lemma 2's time bound.

Everything is composed here from the protocol's data (its distances, conditions and the reading ``lane.a``,
"assume all vehicles have the same parameter a_min"); the simulator, the lane-change audit and the prove
obligations evaluate these expressions and never compose them.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import sympy as sp

from ..interpretations import Interpretation
from ..protocol import Protocol, Rule
from ..vocabulary import SYM
from .kinematic import braking_speeds
from .single_lane import u

v, vL, gap, h, W = SYM["v"], SYM["vL"], SYM["gap"], SYM["h"], SYM["W"]
CJ_ROW = "lane.cj"
"""The rule-table row of MPC (15)'s constraint to c^j: condition (i)'s distance with the lane-change a_min."""


def lane_a_name(interp: Interpretation) -> str:
    """The a_min of the lane-change protocol, MPC (15) and Lemma 2 per ``lane.a``: ``a_i`` or ``a_h``."""
    return "a_i" if interp.get("lane.a") == "iv" else "a_h"


def lane_a(interp: Interpretation) -> sp.Symbol:
    return SYM[lane_a_name(interp)]


def condition_margin(protocol: Protocol, cid: str, interp: Interpretation) -> sp.Expr:
    """gap - rhs of condition *cid* [m] (``gap`` the separation the condition names; >= 0, or > 0 when the
    condition is strict, means it holds). Slots as in ``Protocol.condition_rhs``: v own, vL ahead, vF behind."""
    return gap - protocol.condition_rhs(cid, interp)


def cj_protocol(protocol: Protocol, interp: Interpretation) -> tuple[Protocol, str]:
    """(protocol with the row ``lane.cj``, ``lane.cj``): MPC (15)'s c^j constraint is MPC (5)'s constraint with
    condition (i)'s distance (D0) and the lane-change a_min. The row is always its own (never borrowed from a
    row of the rule table that happens to look the same), so a variant that edits a rule row does not change
    MPC (15), and one that edits condition (i)'s distance does."""
    cond = protocol.condition("iv.i")
    rules = dict(protocol.rules)
    rules[CJ_ROW] = Rule(cond.distance, lane_a_name(interp),
                         "MPC (15): following c^j in C+_I1 during a lane change (condition (i)'s distance, lane a_min)")
    return replace(protocol, rules=rules), CJ_ROW


def ds_lane(protocol: Protocol, interp: Interpretation, speed: sp.Expr = v) -> sp.Expr:
    """d_s(speed, a_min) with the lane-change a_min: MPC (15)'s distance to c^l and its choice of c^j [m]."""
    return protocol.call("ds", interp, v=speed, a=lane_a(interp))


def cj_choice_key(protocol: Protocol, interp: Interpretation) -> sp.Expr:
    """MPC (15): c^j = argmin over C+_I1 of x(c) - x(c^i) + d_s(v(c), a_min); the key in ``gap`` = x(c) - x(c^i)
    and ``vL`` = v(c) [m]."""
    return gap + ds_lane(protocol, interp, vL)


def continuation_plan(start: sp.Expr, a: sp.Expr, horizon: int) -> list[sp.Expr]:
    """"First move *start*, then maximal braking": p_0 = start, p_k = max(0, start + k a h) [m/s]."""
    return [start, *braking_speeds(start, a, horizon - 1)]


def cl_margins(protocol: Protocol, interp: Interpretation, horizon: int, plan: list[sp.Expr]) -> dict[str, sp.Expr]:
    """MPC (15)'s constraints to c^l with x_t(c^l) held fixed, as printed: x_t(c^l) - x_{t+(k+1)h} -
    d_s(v_{t+kh}, a_min) for the plan's speeds v_{t+kh} = plan[k], with ``gap`` = x_t(c^l) - x_t [m]."""
    out: dict[str, sp.Expr] = {}
    travel: sp.Expr = sp.Integer(0)
    for k in range(horizon):
        travel += plan[k] * h
        out[f"k={k}"] = gap - travel - ds_lane(protocol, interp, plan[k])
    return out


def cl_first_move_margins(protocol: Protocol, interp: Interpretation, horizon: int) -> dict[str, sp.Expr]:
    """``cl_margins`` for "first move u, then maximal braking" (the most feasible continuation), in ``u`` and
    ``gap`` [m]: the first move u is feasible for c^l iff every one is >= 0 (d_s is non-decreasing in v)."""
    return cl_margins(protocol, interp, horizon, continuation_plan(u, lane_a(interp), horizon))


@dataclass(frozen=True)
class Lemma2:
    """Lemma 2 as expressions in the own speed v [m/s] (parameters symbolic).

    T: the printed bound of T_min, v/a_min (``lemma2.sign=literal``) or -v/a_min (``magnitude``) [s];
    ds: d_s(v, a_min) [m]; width: d_s - 3 W_l / sqrt(2) (> 0 is the first hypothesis) [m]; eq16:
    d_s^2 [1 - cos(arg)] - 3 W_l^2 (> 0 is eq. (16)) with arg = d_s / h as printed (``lemma2.cos=literal``,
    a speed, not an angle) or d_s / rho, rho = d_s^2 / (3 W_l) (``arc``); rho: the turning radius [m]."""

    T: sp.Expr
    ds: sp.Expr
    width: sp.Expr
    eq16: sp.Expr
    arg: sp.Expr
    rho: sp.Expr


def lemma2(protocol: Protocol, interp: Interpretation) -> Lemma2:
    """Lemma 2's quantities (``Lemma2``), with the protocol's d_s and the lane-change a_min."""
    a = lane_a(interp)
    ds = ds_lane(protocol, interp)
    rho = ds ** 2 / (3 * W)
    arg = ds / h if interp.get("lemma2.cos") == "literal" else ds / rho
    T = v / a if interp.get("lemma2.sign") == "literal" else -v / a
    return Lemma2(T, ds, ds - 3 * W / sp.sqrt(2), ds ** 2 * (1 - sp.cos(arg)) - 3 * W ** 2, arg, rho)
