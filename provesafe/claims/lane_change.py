"""The lane-change half of the paper (Section III.B) as claims: the conditions (i)-(iv) and the HV rule's
(i)-(ii), MPC (15)'s rows for c^j and c^l, the choice of c^j, and Lemma 2's time bound.

Everything is composed here from the protocol's data (its distances, conditions and the reading ``lane.a``,
"assume all vehicles have the same parameter a_min"); the simulator, the lane-change audit and the prove
obligations evaluate these expressions and never compose them.

Which vehicle each condition is checked against is data too (``GAP_ROLES``, keyed by ``Condition.gap``):
``ahead_j`` the c^j of MPC (15) (chosen from C+_I1 by ``cj_choice_key``), ``ahead_l`` the c^l (smallest x in
C+_I2 u C+_H), ``behind_iv`` every vehicle of C-_I, ``behind_hv`` every vehicle of C-_H, ``target_ahead`` the
HV rule's c^j1 and ``target_behind`` its c^i. ``gating_conditions`` lists the conditions a class must meet to
move from wait to processing (``Condition.who``); ``condition_check`` is one condition's margin with its
strictness, and ``satisfied`` the one place that says whether a margin meets it.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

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


@dataclass(frozen=True)
class GapRole:
    """Which vehicle a lane-change condition is checked against (the condition's ``gap`` name).

    select: ``cj`` (MPC (15)'s choice over the sets), ``min-x`` (the smallest x over the sets), ``each`` (every
    vehicle of the sets), ``nearest-ahead`` / ``nearest-behind`` (the HV rule's c^j1 / c^i in the target lane);
    sets: the safety-related sets drawn from (``SafetySets`` field names; empty for the HV rule's target lane);
    behind: the other vehicle is behind (gap = x(own) - x(other), its speed fills ``vF``) or ahead (gap =
    x(other) - x(own), its speed fills ``vL``)."""

    name: str
    select: str
    sets: tuple[str, ...]
    behind: bool
    meaning: str

    @property
    def other_slot(self) -> str:
        """The vocabulary slot the other vehicle's speed fills: ``vF`` behind, ``vL`` ahead."""
        return "vF" if self.behind else "vL"


GAP_ROLES: dict[str, GapRole] = {r.name: r for r in (
    GapRole("ahead_j", "cj", ("plus_i1",), False, "c^j: the vehicle of C+_I1 chosen by MPC (15)"),
    GapRole("ahead_l", "min-x", ("plus_i2", "plus_h"), False, "c^l: the vehicle of C*_I2 u C+_H with the smallest x"),
    GapRole("behind_iv", "each", ("minus_i",), True, "every vehicle of C-_I"),
    GapRole("behind_hv", "each", ("minus_h",), True, "every vehicle of C-_H"),
    GapRole("target_ahead", "nearest-ahead", (), False,
            "c^j1: the nearest vehicle with x >= x(c^h) in the HV's target lane"),
    GapRole("target_behind", "nearest-behind", (), True,
            "c^i: the nearest vehicle with x <= x(c^h) in the HV's target lane"),
)}


def gating_conditions(protocol: Protocol, cls: str) -> tuple[str, ...]:
    """The conditions a vehicle of class *cls* must meet to move from wait to processing (the lane change
    protocol (i)-(iv) for an IV, the HV rule's (i)-(ii) for an HV): the protocol's conditions with ``who == cls``,
    in id order. The FSM transition wait -> processing of Fig. 3 is exactly "all of these are satisfied"."""
    return tuple(sorted(cid for cid, c in protocol.conditions.items() if c.who == cls))


def light_gate(protocol: Protocol) -> tuple[str, ...]:
    """The conditions an HV must meet before its turn light may go on (Fig. 3 free -> wait; ``Protocol.light_gate``):
    none in the paper. An HV whose request is pending stays free (light off) until all of them hold; the simulator
    and the claim ``lane_pairs.yield_entry_light`` read this one list."""
    return tuple(protocol.light_gate)


def yielding(protocol: Protocol, *, any_yield: bool, nearest_in_yield: bool) -> bool:
    """Whether an IV keeps the yield row ``multi.iv.yield`` to the leader it follows (following protocol (ii);
    ``Protocol.yield_to``): the paper (``all``) whenever C^Yield(t) is non-empty (*any_yield*); ``nearest`` only when
    the leader it follows, the nearest of its lane's leaders and C^Yield, is itself in C^Yield (*nearest_in_yield*)."""
    return any_yield if protocol.yield_to == "all" else nearest_in_yield


def yield_gap_gated(protocol: Protocol) -> bool:
    """Whether an IV yields to a vehicle of C^Yield only while its gap to it is at least the yield row's distance
    (``Protocol.yield_gap``, ``[gates] iv_yield_gap``; the paper: at any gap). The simulator filters C^Yield with
    ``yields_at``; the claims of ``lanechange.yield-entry`` then take the yield row at entry as a hypothesis and add
    the obligation that a vehicle starting its lane change ahead of an IV is yielded to (``lane_pairs``)."""
    return protocol.yield_gap


def hv_target_member(protocol: Protocol, target: int, lane: int, alpha: int, state: str) -> bool:
    """Whether a vehicle in lane *lane* (beta_t(c)) with target lane *alpha* (alpha_t(c)) and FSM state *state*
    (s(t-h)) is counted in the target lane *target* of an HV's multi-lane rule (its c^j1 and c^i; Section III.A,
    rule for HVs): the paper (``Protocol.hv_target_set == "lane"``) when beta_t(c) = target; with
    ``lane-or-merging`` also when the vehicle is changing into that lane (wait or processing, alpha_t(c) =
    target), as C^Yield (eq. (13)) counts vehicles changing into an IV's lane."""
    if lane == target:
        return True
    return protocol.hv_target_set == "lane-or-merging" and state in ("wait", "processing") and alpha == target


def yields_at(protocol: Protocol, yield_margin: Any) -> bool:
    """Whether an IV yields to a vehicle of C^Yield whose yield-row margin is *yield_margin* = gap - D(v, vL) [m]
    (row ``multi.iv.yield``, v the IV's speed, vL the other's): always in the paper; with the gate
    (``yield_gap_gated``) only when ``yield_margin >= 0`` (any number kind; a ``ball.Ball`` comparison is decided
    for the whole ball or raises)."""
    return bool(yield_margin >= 0) if yield_gap_gated(protocol) else True


@dataclass(frozen=True)
class ConditionCheck:
    """One condition as the engines evaluate it: margin = gap - rhs [m] in ``gap``, ``v`` (own speed), the other
    vehicle's speed (``vL`` or ``vF``, per ``role``) and ``T``; it holds when ``satisfied(margin, strict)``."""

    id: str
    role: GapRole
    margin: sp.Expr
    strict: bool


def condition_check(protocol: Protocol, cid: str, interp: Interpretation) -> ConditionCheck:
    """Condition *cid* of the protocol as a ``ConditionCheck`` (``condition_margin`` and the condition's role)."""
    cond = protocol.condition(cid)
    return ConditionCheck(cid, GAP_ROLES[cond.gap], condition_margin(protocol, cid, interp), cond.strict)


def satisfied(margin: Any, strict: bool) -> Any:
    """Whether a condition margin [m] meets its condition: ``> 0`` when strict, ``>= 0`` otherwise (any number kind,
    ``ball.Ball`` included: a comparison there is decided for every point of the ball or raises)."""
    return margin > 0 if strict else margin >= 0


def seen_state(cls: str, state: str) -> str:
    """The state s(t-h) of a vehicle as IVs read it: "for HVs ahead of them, IVs conservatively consider an 'on'
    turn light as an indication of a state being equal to processing" (Section III); an HV's light is on in wait
    and processing (Fig. 3)."""
    return "processing" if cls == "hv" and state in ("wait", "processing") else state


HV_ROWS_BY_STATE = {"free": "multi.hv", "wait": "multi.hv", "processing": "multi.hv.processing"}
"""The rule-table row an HV keeps in each FSM state (Rule for HVs in multi-lane traffic)."""


def hv_followed(state: str) -> tuple[str, ...]:
    """Whom an HV follows with its row in *state*: c^j2 (its leader in the current lane) in free and wait, c^j2 and
    c^j1 (the nearest vehicle with x >= x(c^h) in the target lane) in processing (Rule for HVs in multi-lane
    traffic)."""
    return ("j2", "j1") if state == "processing" else ("j2",)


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
