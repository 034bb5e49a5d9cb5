"""Invariants of a follower-leader pair whose IV may fall back when MPC (5) is infeasible (issue #13).

``thm1.no-collision`` and ``thm2.d1-no-collision`` assume MPC (5) feasible at every step; the claims here drop that
assumption. An invariant is a tuple of ``GapBound``s, "gap >= expr(v, vL)" (">" when strict), each expr built from
the protocol (the rule's distance) or from the kinematics (the braking envelope). The builders give the claims of an
induction over the slots: the base (Theorems 1-2's hypothesis implies the invariant), the step under any first move
meeting MPC (5)'s k = 0 constraint, the step under the IV's fallback move of the ``infeasible`` reading, and "the
invariant keeps MPC (5) feasible" (then the fallback never applies). Each is a Claim the engines decide; none is
decided here.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..interpretations import Interpretation
from ..protocol import Protocol
from ..vocabulary import SYM
from .kinematic import fallback_speed as _kin_fallback
from .rules import rule_braking
from .single_lane import (
    Bound,
    Claim,
    constraint_distance,
    horizon_margins,
    initial_distance,
    leader_prediction,
    speed_box,
    u,
    w,
)

v, vL, gap, h, a_max, v_max = (SYM[n] for n in ("v", "vL", "gap", "h", "a_max", "v_max"))


def _a(name: str) -> sp.Symbol:
    return SYM[name]

@dataclass(frozen=True)
class GapBound:
    """One conjunct of an invariant: gap >= expr (strict: gap > expr), expr in the symbols v, vL [m]."""

    label: str
    expr: sp.Expr
    strict: bool = False


def fallback_speed(protocol: Protocol, rule_key: str, interp: Interpretation, *, speed: sp.Expr = v) -> sp.Expr:
    """The speed an IV holds over the slot when MPC (5) is infeasible, per the ``infeasible`` reading [m/s]
    (``kinematic.fallback_speed`` with the class's a^i_min and the rule's a)."""
    return _kin_fallback(interp, speed, class_a=_a("a_i"), rule_a=rule_braking(protocol, rule_key))


def fallback_braking(protocol: Protocol, rule_key: str, interp: Interpretation) -> sp.Symbol | None:
    """The deceleration of the fallback move (None for ``hold``, which does not brake)."""
    action = interp.get("infeasible")
    if action == "hold":
        return None
    return _a("a_i") if action == "brake" else rule_braking(protocol, rule_key)


def braking_envelope(follow_brake: sp.Expr, lead_brake: sp.Expr, *, speed: sp.Expr = v,
                     lead_speed: sp.Expr = vL) -> sp.Expr:
    """A gap [m] above which follower and leader can both brake to rest without meeting (kinematics of
    Section II.A with slots of length h):

        E(v, vL) = v^2/(-2 a_F) - (vL^2/(-2 a_L) - vL h/2),

    a_F: the follower's braking, a_L: the leader's hardest braking (both negative). Derivation: braking
    every slot from a previous-slot speed x, a vehicle travels S(x) = h sum_k max(0, x + k a h) more; with
    b = -a h and x = (m + t) b (m integer, 0 <= t < 1), S(x) = x^2/(-2a) - x h/2 + h b t (1 - t)/2, so
    x^2/(-2a) - x h/2 <= S(x) <= x^2/(-2a) (the follower's bound, since t(1-t)/2 <= 1/8 <= (m+t)/2 when
    m >= 1, and = x h/2 (1 - t) <= x h/2 when m = 0). The lower bound G(x) = x^2/(-2a) - x h/2 satisfies
    G(w) + w h >= G(x) for every next speed w >= max(0, x + a h), and the upper bound F(x) = x^2/(-2a)
    satisfies F(x) >= F(u) + u h for u = max(0, x + a h): so gap > E is a candidate invariant of braking
    (the engine decides whether it is one)."""
    return (speed ** 2 / (-2 * follow_brake)
            - (lead_speed ** 2 / (-2 * lead_brake) - lead_speed * h / 2))


def rule_invariant(protocol: Protocol, rule_key: str, interp: Interpretation, *,
                   floor: sp.Expr | None = None, strict_floor: bool = True) -> tuple[GapBound, ...]:
    """The rule's initial condition gap >= D(v, vL) and a floor (default gap > 0; or e.g. gap >= d_min)."""
    return (GapBound("rule distance", initial_distance(protocol, rule_key, interp)),
            GapBound("gap floor", sp.Integer(0) if floor is None else floor, strict_floor))


def envelope_invariant(follow_brake: sp.Expr, lead_brake: sp.Expr, *, floor: sp.Expr | None = None,
                       strict_floor: bool = True) -> tuple[GapBound, ...]:
    """gap > E(v, vL) + floor (``braking_envelope``; >= when the floor is not strict) and gap > floor
    (default floor 0)."""
    floor = sp.Integer(0) if floor is None else floor
    return (GapBound("braking envelope", braking_envelope(follow_brake, lead_brake) + floor, strict_floor),
            GapBound("gap floor", floor, strict_floor))


def _at(expr: sp.Expr, speed: sp.Expr, lead_speed: sp.Expr) -> sp.Expr:
    return expr.xreplace({v: speed, vL: lead_speed})


def leader_box(leader_brake: str) -> list[Bound]:
    aL = _a(leader_brake)
    return [Bound(w, "w >= 0"), Bound(w - (vL + aL * h), "w >= vL + a_L h"),
            Bound(v_max - w, "w <= v_max"), Bound(vL + a_max * h - w, "w <= vL + a_max h")]


def _split_by_strictness(cid: str, statement: str, variables: tuple[sp.Symbol, ...], cons: list[Bound],
                         margins: list[tuple[str, sp.Expr, bool]], source: str,
                         deps: tuple[str, ...]) -> list[tuple[Claim, bool]]:
    out = []
    for strict in (False, True):
        ms = {lab: m for lab, m, s in margins if s == strict}
        if ms:
            out.append((Claim(cid, statement, variables, tuple(cons), ms, source=source, depends_on=deps), strict))
    return out


def invariant_base(protocol: Protocol, rule_key: str, interp: Interpretation,
                   invariant: tuple[GapBound, ...]) -> list[tuple[Claim, bool]]:
    """Theorems 1-2's hypothesis (gap > 0, gap >= D(v, vL)) implies every conjunct of *invariant*.
    Returns (claim, strict) pairs: a strict claim's margins must be > 0."""
    hyp = initial_distance(protocol, rule_key, interp)
    cons = [*speed_box(), Bound(gap - hyp, "initial condition"), Bound(gap, "gap > 0 (leader ahead)", True)]
    margins = [(f"t: {b.label}", gap - b.expr, b.strict) for b in invariant]
    return _split_by_strictness("invariant-base", "the hypothesis implies the invariant", (v, vL, gap), cons,
                                margins, "Theorems 1-2 (hypothesis)", ("d0.sign", "ds.dmin"))


def invariant_step(protocol: Protocol, rule_key: str, interp: Interpretation, invariant: tuple[GapBound, ...], *,
                   leader_brake: str, move: str) -> list[tuple[Claim, bool]]:
    """One slot keeps *invariant*: it holds at t, the leader's speed w is admissible (braking at most with
    *leader_brake*), and the IV's move is ``mpc`` (any first move u meeting MPC (5)'s k = 0 constraint, which
    every feasible solution does) or ``fallback`` (u = ``fallback_speed``, the ``infeasible`` reading); then
    it holds at t+h, gap' = gap + (w - u) h, for (u, w)."""
    a = rule_braking(protocol, rule_key)
    cons = [*speed_box(), *leader_box(leader_brake)]
    cons += [Bound(gap - b.expr, f"invariant at t: {b.label}", b.strict) for b in invariant]
    if move == "mpc":
        speed0, adv0 = leader_prediction(protocol, rule_key, interp, 1)[0]
        k0 = gap + adv0 * h - u * h - constraint_distance(protocol, rule_key, interp, speed=u, lead_speed=speed0)
        cons += [Bound(u, "u >= 0"), Bound(u - (v + a * h), "u >= v + a h"),
                 Bound(v_max - u, "u <= v_max"), Bound(v + a_max * h - u, "u <= v + a_max h"),
                 Bound(k0, "MPC (5) k=0 constraint")]
        first: sp.Expr = u
        variables: tuple[sp.Symbol, ...] = (v, vL, gap, u, w)
    elif move == "fallback":
        first = fallback_speed(protocol, rule_key, interp)
        variables = (v, vL, gap, w)
    else:
        raise ValueError(f"unknown move {move!r}")
    g1 = gap + (w - first) * h
    margins = [(f"t+h: {b.label}", g1 - _at(b.expr, first, w), b.strict) for b in invariant]
    return _split_by_strictness(f"invariant-step-{move}", f"one slot ({move} move, leader braking >= {leader_brake}) "
                                "keeps the invariant", variables, cons, margins, "Theorems 1-2 (induction step)",
                                ("d0.sign", "ds.dmin", "infeasible", *protocol.prediction_dependencies()))


def invariant_keeps_feasible(protocol: Protocol, rule_key: str, interp: Interpretation,
                             invariant: tuple[GapBound, ...], horizon: int) -> Claim:
    """The invariant implies that the maximal-braking plan meets all N constraints of MPC (5), so MPC (5)
    is feasible and the fallback never applies."""
    cons = [*speed_box(), *(Bound(gap - b.expr, f"invariant: {b.label}", b.strict) for b in invariant)]
    return Claim("invariant-feasible", "the invariant keeps MPC (5) feasible", (v, vL, gap), tuple(cons),
                 horizon_margins(protocol, rule_key, interp, horizon), source="MPC (5)",
                 depends_on=("d0.sign", "ds.dmin", *protocol.prediction_dependencies()))


