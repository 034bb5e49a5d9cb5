"""Exact replay of counterexamples by simulation, independent of the derivation.

A counterexample found by ``decide`` is a point of a claim's variables. The replay does not
evaluate the claim's margin expression: it steps the vehicles with ``kinematics.step_1d`` and
``kinematics.speed_bounds`` in ``Fraction`` arithmetic (positions in m, speeds in m/s), predicts
the leader with the protocol's own prediction (MPC (5)), and evaluates the protocol's distances
(the protocol *is* its distance definitions) compiled with ``compile.exact_function``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import sympy as sp

from ..buildcache import protocol_key
from ..compile import exact_function
from ..interpretations import AMBIGUITIES, Interpretation
from ..kinematics import speed_bounds, step_1d
from ..params import Params, fstr
from ..protocol import K, Protocol
from ..vocabulary import SYM


@dataclass
class ReplayResult:
    """violated: the replay confirms the claim fails; margin: the exact failing margin [m]."""

    violated: bool
    margin: Fraction
    detail: str
    admissible: bool = True
    steps: list[dict[str, str]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"violated": self.violated, "margin": fstr(self.margin), "detail": self.detail,
                "admissible": self.admissible, "steps": self.steps}


@functools.lru_cache(maxsize=4096)
def _compiled(expr: sp.Expr, params: Params, cls: str, names: tuple[str, ...]) -> Any:
    return exact_function(expr.xreplace(params.subs(cls)), list(names))


def _value(expr: sp.Expr, params: Params, cls: str, **slots: Fraction) -> Fraction:
    names = tuple(sorted(slots))
    out = _compiled(expr, params, cls, names)(*(slots[n] for n in names))
    if not isinstance(out, Fraction):
        raise ValueError(f"not rational: {out}")
    return out


_EXPRS: dict[tuple[Any, ...], Any] = {}


def _remember(protocol: Protocol, key: tuple[Any, ...], make: Any) -> Any:
    """The protocol's expression for *key*, built once per protocol definition (its content hash)."""
    full = (protocol_key(protocol), *key)
    got = _EXPRS.get(full)
    if got is None:
        if len(_EXPRS) > 20000:
            _EXPRS.clear()
        got = _EXPRS[full] = make()
    return got


def _reading(interp: Interpretation) -> tuple[str, ...]:
    return tuple(interp.get(a) for a in sorted(AMBIGUITIES))


def _rule_expr(protocol: Protocol, interp: Interpretation, rule_key: str, mpc: bool = False) -> sp.Expr:
    return _remember(protocol, ("rule", rule_key, _reading(interp), mpc),
                     lambda: protocol.rule_distance(rule_key, interp, initial=not mpc))


def _distance_expr(protocol: Protocol, interp: Interpretation, name: str) -> sp.Expr:
    return _remember(protocol, ("distance", name, _reading(interp)),
                     lambda: protocol.distance(name, interp).expr)


def _prediction_exprs(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str,
                      k: int) -> tuple[sp.Expr, sp.Expr]:
    def make() -> tuple[sp.Expr, sp.Expr]:
        speed, advance = protocol.leader_prediction(interp)
        a = _accel(params, protocol.prediction_accel(protocol.rule(rule_key).a, interp))
        sub = {SYM["a"]: sp.Rational(a.numerator, a.denominator), K: sp.Integer(k)}
        return speed.xreplace(sub), advance.xreplace(sub)
    return _remember(protocol, ("prediction", rule_key, _reading(interp), params, k), make)


def rule_distance(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str, v: Fraction,
                  vL: Fraction, *, mpc: bool = False) -> Fraction:
    """D(v, vL) [m] of the rule *rule_key* (the protocol's definition, evaluated exactly) as an initial condition;
    mpc: as in MPC (5)'s constraints (they differ only under ``d0.initial=floored``, ``Protocol.distance``)."""
    cls = "hv" if rule_key.endswith(".hv") else "iv"
    return _value(_rule_expr(protocol, interp, rule_key, mpc), params, cls, v=v, vL=vL)


def distance(protocol: Protocol, interp: Interpretation, params: Params, name: str, **slots: Fraction) -> Fraction:
    """The protocol's distance *name* [m] with its slots given (``a`` a value in m/s^2)."""
    return _value(_distance_expr(protocol, interp, name), params, "iv", **slots)


def _accel(params: Params, name: str) -> Fraction:
    return params.a_i if name == "a_i" else params.a_h


def predicted_leader(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str, vL: Fraction,
                     k: int) -> tuple[Fraction, Fraction]:
    """(speed_k, advance_k) of MPC (5)'s leader prediction [m/s], from the protocol's prediction."""
    speed, advance = _prediction_exprs(protocol, interp, params, rule_key, k)
    return (_value(speed, params, "iv", vL=vL), _value(advance, params, "iv", vL=vL))


def braking_speeds(v: Fraction, a: Fraction, params: Params, cls: str, n: int) -> list[Fraction]:
    """Speeds of maximal braking for n slots: each the lower end of eqs. (3)-(4) [m/s]."""
    vc = params.vehicle(cls)
    out = []
    cur = v
    for _ in range(n):
        cur = speed_bounds(cur, a, vc.a_max, vc.v_max, params.h).lower
        out.append(cur)
    return out


def horizon(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str, v: Fraction, vL: Fraction,
            gap: Fraction, first: Fraction | None = None) -> ReplayResult:
    """MPC (5)'s N constraints for the maximal-braking plan (after an optional first move) [m]."""
    cls = "hv" if rule_key.endswith(".hv") else "iv"
    a = _accel(params, protocol.rule(rule_key).a)
    N = params.horizon
    if first is None:
        plan = braking_speeds(v, a, params, cls, N)
    else:
        plan = [first, *braking_speeds(first, a, params, cls, N - 1)]
    x, xL = Fraction(0), gap
    steps = []
    worst: tuple[Fraction, int] | None = None
    for k in range(N):
        s_k, adv_k = predicted_leader(protocol, interp, params, rule_key, vL, k)
        x = step_1d(x, plan[k], params.h)
        xL = step_1d(xL, adv_k, params.h)
        m = xL - x - rule_distance(protocol, interp, params, rule_key, plan[k], s_k, mpc=True)
        steps.append({"k": str(k), "v_k": fstr(plan[k]), "x": fstr(x), "x_lead_pred": fstr(xL), "margin": fstr(m)})
        if worst is None or m < worst[0]:
            worst = (m, k)
    assert worst is not None
    return ReplayResult(worst[0] < 0, worst[0], f"smallest horizon margin at k={worst[1]}", True, steps)


def one_step(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str, leader_a: str,
             v: Fraction, vL: Fraction, gap: Fraction, u: Fraction, w: Fraction,
             own_a: Fraction | None = None) -> dict[str, Any]:
    """Simulate one slot: follower speed u, leader speed w; report admissibility and distances.

    own_a: the follower's most rapid deceleration [m/s^2] (default: the rule's braking)."""
    cls = "hv" if rule_key.endswith(".hv") else "iv"
    a = own_a if own_a is not None else _accel(params, protocol.rule(rule_key).a)
    own = speed_bounds(v, a, params.vehicle(cls).a_max, params.vehicle(cls).v_max, params.h)
    lead = speed_bounds(vL, _accel(params, leader_a), params.iv.a_max, params.iv.v_max, params.h)
    x1 = step_1d(Fraction(0), u, params.h)
    xL1 = step_1d(gap, w, params.h)
    s0, adv0 = predicted_leader(protocol, interp, params, rule_key, vL, 0)
    xL1_pred = step_1d(gap, adv0, params.h)
    return {
        "u_admissible": own.lower <= u <= own.upper,
        "w_admissible": lead.lower <= w <= lead.upper,
        "gap1": xL1 - x1,
        "hypothesis": gap - rule_distance(protocol, interp, params, rule_key, v, vL),
        "k0": xL1_pred - x1 - rule_distance(protocol, interp, params, rule_key, u, s0, mpc=True),
        "target": xL1 - x1 - rule_distance(protocol, interp, params, rule_key, u, w),
    }


def step_report(r: dict[str, Any]) -> list[dict[str, str]]:
    return [{k: (fstr(v) if isinstance(v, Fraction) else str(v)) for k, v in r.items()}]
