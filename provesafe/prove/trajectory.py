"""Exact multi-slot runs of one follower-leader pair, for counterexamples that need more than one slot.

The follower is an IV under MPC (5) with one row of the rule table: while MPC (5) is feasible (iff its
maximal-braking plan is, the extremality lemma) it applies a feasible first move -- maximal braking, or a
feasible move close to the largest one (``follower='max'``: exact bisection, every applied move is
checked feasible) --, and when it is infeasible the move of the ``infeasible`` reading. The leader
applies the speeds of a policy, clipped into its admissible range (braking at most with its bound).
Everything is ``Fraction`` arithmetic with the protocol's own distances and prediction (``replay``), the
kinematics of Section II.A (``kinematics.step_1d``, ``speed_bounds``) and nothing from the claims, so a
violation found here is a concrete trajectory, replayed exactly.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from ..interpretations import Interpretation
from ..kinematics import speed_bounds, step_1d
from ..params import Params, fstr
from ..protocol import Protocol

LeaderPolicy = Callable[[int, Fraction], Fraction]
"""(step, leader's previous speed) -> the speed it asks for (clipped into its admissible range) [m/s]."""


def brake_hardest(step: int, vL: Fraction) -> Fraction:
    """The leader brakes as hard as it may from the first slot on (asks for speed 0)."""
    return Fraction(0)


def hold_then_brake(slots: int) -> LeaderPolicy:
    """The leader keeps its speed for *slots* slots, then brakes as hard as it may."""
    def policy(step: int, vL: Fraction) -> Fraction:
        return vL if step < slots else Fraction(0)
    return policy


@dataclass
class Run:
    """A pair run: the states (v, vL, gap at each step; step 0 is the initial state), the moves, what
    happened, and the first violation (property, step, margin) if any."""

    rule_key: str
    leader_brake: str
    fallback: str
    follower: str
    states: list[tuple[Fraction, Fraction, Fraction]] = field(default_factory=list)
    moves: list[tuple[Fraction, Fraction, bool]] = field(default_factory=list)
    violation: tuple[str, int, Fraction] | None = None
    infeasible_steps: int = 0
    fast_forward: dict[str, Any] | None = None
    step_of: list[int] = field(default_factory=list)
    """The slot number of each entry of ``states`` (consecutive, except after a fast-forward)."""

    def to_dict(self, *, keep: int = 4) -> dict[str, Any]:
        """The run as JSON: the first and last *keep* steps in full, counts for the rest."""
        def state(i: int) -> dict[str, Any]:
            v, vL, g = self.states[i]
            out: dict[str, Any] = {"step": self.step_of[i], "v": fstr(v), "vL": fstr(vL), "gap": fstr(g)}
            if i < len(self.moves):
                u, w, feas = self.moves[i]
                out.update({"mpc_feasible": feas, "u": fstr(u), "w": fstr(w)})
            return out
        n = len(self.states)
        idx = sorted(set(range(min(keep, n))) | set(range(max(0, n - keep), n)))
        return {"rule_key": self.rule_key, "leader_brakes_at_most": self.leader_brake,
                "infeasible_reading": self.fallback, "follower_when_feasible": self.follower,
                "steps": self.violation[1] if self.violation else n - 1,
                "slots_with_mpc_infeasible": self.infeasible_steps, "fast_forward": self.fast_forward,
                "violation": None if self.violation is None else
                {"property": self.violation[0], "step": self.violation[1], "margin": fstr(self.violation[2])},
                "states": [state(i) for i in idx]}


def _accel(params: Params, name: str) -> Fraction:
    return params.a_i if name == "a_i" else params.a_h


class Horizon:
    """MPC (5)'s N constraints of one rule and reading, compiled once for exact evaluation: the same
    computation as ``replay.horizon`` (the protocol's distance as in MPC (5) and its leader prediction,
    positions by ``step_1d``), without its per-call lookups."""

    def __init__(self, protocol: Protocol, interp: Interpretation, params: Params, rule_key: str) -> None:
        import sympy as sp

        from ..compile import exact_function
        from ..protocol import K
        from ..vocabulary import SYM

        cls = "hv" if rule_key.endswith(".hv") else "iv"
        values = params.subs(cls)
        self.params, self.cls = params, cls
        self.a = _accel(params, protocol.rule(rule_key).a)
        self.dist = exact_function(protocol.rule_distance(rule_key, interp).xreplace(values), ["v", "vL"])
        speed, advance = protocol.leader_prediction(interp)
        a_pred = _accel(params, protocol.prediction_accel(protocol.rule(rule_key).a, interp))
        sub = {SYM["a"]: sp.Rational(a_pred.numerator, a_pred.denominator)}
        self.pred = [(exact_function(speed.xreplace(sub).xreplace({K: k}).xreplace(values), ["vL"]),
                      exact_function(advance.xreplace(sub).xreplace({K: k}).xreplace(values), ["vL"]))
                     for k in range(params.horizon)]
        self._lead: dict[Fraction, list[tuple[Fraction, Fraction]]] = {}
        self._program = self._compile(protocol, interp, rule_key, speed, advance, sub, values)

    def _compile(self, protocol: Protocol, interp: Interpretation, rule_key: str, speed: Any, advance: Any,
                 sub: dict[Any, Any], values: dict[Any, Any]) -> Any:
        """The N margins of the plan (u0, then maximal braking) as one straight-line exact program in
        (u0, vL, gap), built from the same kinematics (``speed_bounds``, ``step_1d`` on sympy inputs) and the
        same protocol expressions as the loop of ``_worst_loop``; None when the program cannot express them
        (the loop is then used). Speed only: both compute the same exact rationals."""
        import sympy as sp

        from ..exacteval import Batch
        from ..protocol import K
        from ..vocabulary import SYM

        u0, gap = sp.Symbol("u0"), SYM["gap"]
        vc = self.params.vehicle(self.cls)

        def q(x: Fraction) -> sp.Rational:
            return sp.Rational(x.numerator, x.denominator)

        h, a, a_max, v_max = q(self.params.h), q(self.a), q(vc.a_max), q(vc.v_max)
        dist = protocol.rule_distance(rule_key, interp).xreplace(values)
        cur: sp.Expr = u0
        x, xL = sp.Integer(0), gap
        margins = []
        for k in range(self.params.horizon):
            if k:
                cur = speed_bounds(cur, a, a_max, v_max, h).lower
            s_k = speed.xreplace(sub).xreplace({K: k}).xreplace(values)
            adv_k = advance.xreplace(sub).xreplace({K: k}).xreplace(values)
            x = step_1d(x, cur, h)
            xL = step_1d(xL, adv_k, h)
            margins.append(xL - x - dist.xreplace({SYM["v"]: cur, SYM["vL"]: s_k}))
        try:
            return Batch.compile(margins, ["u0", "vL", "gap"])
        except ValueError:
            return None

    def lead(self, vL: Fraction) -> list[tuple[Fraction, Fraction]]:
        got = self._lead.get(vL)
        if got is None:
            if len(self._lead) > 10000:
                self._lead.clear()
            got = self._lead[vL] = [(Fraction(s(vL)), Fraction(a(vL))) for s, a in self.pred]
        return got

    def worst(self, v: Fraction, vL: Fraction, gap: Fraction, first: Fraction | None = None) -> Fraction:
        """The smallest of the N margins of the maximal-braking plan (after *first*, if given) [m]."""
        vc = self.params.vehicle(self.cls)
        cur = speed_bounds(v, self.a, vc.a_max, vc.v_max, self.params.h).lower if first is None else first
        if self._program is not None:
            return self._program.minimum(cur, vL, gap)  # type: ignore[no-any-return]
        return self._worst_loop(cur, vL, gap)

    def _worst_loop(self, cur: Fraction, vL: Fraction, gap: Fraction) -> Fraction:
        """``worst`` step by step (closures over ``Fraction``): the plan starts with the move *cur*."""
        vc = self.params.vehicle(self.cls)
        h = self.params.h
        x, xL = Fraction(0), gap
        worst: Fraction | None = None
        for k, (s_k, adv_k) in enumerate(self.lead(vL)):
            if k:
                cur = speed_bounds(cur, self.a, vc.a_max, vc.v_max, h).lower
            x = step_1d(x, cur, h)
            xL = step_1d(xL, adv_k, h)
            m = xL - x - Fraction(self.dist(cur, s_k))
            if worst is None or m < worst:
                worst = m
        assert worst is not None
        return worst


_HORIZONS: dict[tuple[Any, ...], Horizon] = {}
"""Compiled horizons keyed by content (the protocol's hash, the reading, the parameters, the row)."""


def horizon_of(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str) -> Horizon:
    """The compiled MPC (5) horizon of *rule_key* under *interp* (remembered by content)."""
    from .memo import interp_key

    key = (protocol.hash(), interp_key(interp), params, rule_key)
    got = _HORIZONS.get(key)
    if got is None:
        if len(_HORIZONS) > 256:
            _HORIZONS.clear()
        got = _HORIZONS[key] = Horizon(protocol, interp, params, rule_key)
    return got


def feasible(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str, v: Fraction, vL: Fraction,
             gap: Fraction, first: Fraction | None = None) -> bool:
    """MPC (5) is feasible at (v, vL, gap) (with *first* as the first move: that move is feasible)."""
    return horizon_of(protocol, interp, params, rule_key).worst(v, vL, gap, first) >= 0


def fallback_move(interp: Interpretation, params: Params, rule_key: str, protocol: Protocol,
                  v: Fraction) -> Fraction:
    """The ``infeasible`` reading's move [m/s] (as the simulator's ``controllers.fallback_speed``)."""
    action = interp.get("infeasible")
    if action == "hold":
        return v
    a = params.a_i if action == "brake" else _accel(params, protocol.rule(rule_key).a)
    return max(Fraction(0), v + a * params.h)


def largest_feasible(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str, v: Fraction,
                     vL: Fraction, gap: Fraction, iterations: int = 12, hz: Horizon | None = None) -> Fraction:
    """A feasible first move at most 2^-iterations of the admissible range below the largest one [m/s]
    (MPC (5) must be feasible; the feasible first moves are an interval [lower, u*])."""
    vc = params.iv
    b = speed_bounds(v, _accel(params, protocol.rule(rule_key).a), vc.a_max, vc.v_max, params.h)
    lo, hi = b.lower, b.upper
    hz = hz or horizon_of(protocol, interp, params, rule_key)
    if hz.worst(v, vL, gap, hi) >= 0:
        return hi
    for _ in range(iterations):
        mid = (lo + hi) / 2
        if hz.worst(v, vL, gap, mid) >= 0:
            lo = mid
        else:
            hi = mid
    return lo


def run_pair(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str, leader_brake: str,
             v: Fraction, vL: Fraction, gap: Fraction, *, leader: LeaderPolicy = brake_hardest,
             follower: str = "brake", steps: int = 4000, floor: Fraction = Fraction(0), strict: bool = True) -> Run:
    """Run the pair from (v, vL, gap) until the gap falls below *floor* (collision: gap <= 0 with the
    defaults; min-gap: floor d_min, strict False: gap < d_min), both vehicles are at rest for good
    (nothing changes any more), or *steps* slots have passed."""
    run = Run(rule_key, leader_brake, interp.get("infeasible"), follower)
    h = params.h
    a_rule = _accel(params, protocol.rule(rule_key).a)
    aL = _accel(params, leader_brake)
    vc = params.iv
    run.states.append((v, vL, gap))
    run.step_of.append(0)

    def bad(g: Fraction) -> bool:
        return g <= floor if strict else g < floor

    if bad(gap):
        run.violation = ("collision" if floor == 0 else "min-gap", 0, gap - floor)
        return run
    hz = horizon_of(protocol, interp, params, rule_key)
    for step in range(steps):
        ok = hz.worst(v, vL, gap) >= 0
        if ok:
            if follower == "max":
                u = largest_feasible(protocol, interp, params, rule_key, v, vL, gap, hz=hz)
            else:
                u = speed_bounds(v, a_rule, vc.a_max, vc.v_max, h).lower
        else:
            run.infeasible_steps += 1
            u = fallback_move(interp, params, rule_key, protocol, v)
        lb = speed_bounds(vL, aL, vc.a_max, vc.v_max, h)
        w = min(max(leader(step, vL), lb.lower), lb.upper)
        gap = step_1d(gap, w, h) - u * h
        run.moves.append((u, w, ok))
        v, vL = u, w
        run.states.append((v, vL, gap))
        run.step_of.append(step + 1)
        if bad(gap):
            run.violation = ("collision" if floor == 0 else "min-gap", step + 1, gap - floor)
            return run
        if (not ok and u == v and vL == 0 and lb.lower == 0 and leader(step + 1, vL) == 0 and v > 0
                and interp.get("infeasible") == "hold"):
            # fast-forward: the leader is at rest and stays so, the follower holds v > 0 while MPC (5) is
            # infeasible, and every horizon margin is gap + terms in (v, vL) only: with v, vL fixed and the gap
            # shrinking by v h per slot, MPC (5) stays infeasible, so the gap after n more slots is gap - n v h
            ratio = (gap - floor) / (v * h)
            n = max(1, -(-ratio.numerator // ratio.denominator) if strict else ratio.numerator // ratio.denominator + 1)
            if step + 1 + n > steps:
                continue  # the collision lies beyond the slots asked for: keep stepping
            run.fast_forward = {"from_step": step + 1, "slots": n, "reason": "leader at rest, MPC (5) infeasible "
                                "and the follower holding: only the gap changes, by -v h per slot, and every "
                                "horizon margin is increasing in the gap"}
            run.infeasible_steps += n
            gap = gap - n * v * h
            run.moves.append((v, Fraction(0), False))
            run.states.append((v, vL, gap))
            run.step_of.append(step + 1 + n)
            run.violation = ("collision" if floor == 0 else "min-gap", step + 1 + n, gap - floor)
            return run
        if run.states[-1] == run.states[-2] and ok:
            return run  # a fixed point (both at rest, MPC (5) feasible): nothing changes any more
    return run


__all__ = ["Run", "brake_hardest", "fallback_move", "feasible", "hold_then_brake", "largest_feasible", "run_pair"]
