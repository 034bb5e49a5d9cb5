"""Single-lane safety claims of the paper (Section II) as margins built from the protocol's own definitions.

Every function here asks a ``Protocol`` for its expressions (distances, rule table, leader
prediction) and composes them with the kinematics of Section II.A; none re-types a formula.
A *margin* is an expression [m] that the claim says is >= 0. The engines decide margins:
``prove`` symbolically / exactly, ``certify`` by interval bounds over boxes, ``hunt`` by search.

State symbols: ``v`` (own speed over the previous slot), ``vL`` (leader's), ``gap`` (x_lead - x
at time t); ``u`` the own speed chosen for slot [t, t+h), ``w`` the leader's actual speed over it.
Parameters stay symbolic (``a_i``, ``h``, ...) until ``Params.subs`` is applied.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp

from ..interpretations import Interpretation
from ..protocol import K, Protocol
from ..vocabulary import SYM
from .kinematic import braking_speeds
from .rules import rule_braking

v, vL, gap, h, a_max, v_max = (SYM[n] for n in ("v", "vL", "gap", "h", "a_max", "v_max"))
u = sp.Symbol("u", real=True, nonnegative=True)
"""The own speed chosen for the slot [t, t+h) [m/s] (the MPC's first move)."""
w = sp.Symbol("w", real=True, nonnegative=True)
"""The leader's actual speed over the slot [t, t+h) [m/s]."""


@dataclass(frozen=True)
class Bound:
    """A linear-or-not constraint ``expr >= 0`` (``strict``: ``> 0``) on the claim's variables."""

    expr: sp.Expr
    label: str
    strict: bool = False


@dataclass(frozen=True)
class Claim:
    """``for all variables satisfying the constraints: every margin >= 0``.

    variables: the symbols quantified over; constraints: their admissible set (speed bounds,
    admissible actions, hypotheses); margins: label -> expression [m]; gap_hypothesis: the lower
    bound the hypothesis puts on ``gap`` (each margin is increasing in gap, see ``gap_monotone``).
    """

    id: str
    statement: str
    variables: tuple[sp.Symbol, ...]
    constraints: tuple[Bound, ...]
    margins: dict[str, sp.Expr]
    gap_hypothesis: sp.Expr | None = None
    source: str = ""
    depends_on: tuple[str, ...] = ()
    notes: list[str] = field(default_factory=list)

    def substituted(self, values: dict[sp.Symbol, sp.Expr]) -> Claim:
        """The claim with parameter symbols replaced (e.g. ``Params.subs()``)."""
        return Claim(self.id, self.statement, self.variables,
                     tuple(Bound(b.expr.xreplace(values), b.label, b.strict) for b in self.constraints),
                     {k: m.xreplace(values) for k, m in self.margins.items()},
                     None if self.gap_hypothesis is None else self.gap_hypothesis.xreplace(values),
                     self.source, self.depends_on, list(self.notes))


def _a(name: str) -> sp.Symbol:
    return SYM[name]


def initial_distance(protocol: Protocol, rule_key: str, interp: Interpretation, *,
                     speed: sp.Expr = v, lead_speed: sp.Expr = vL) -> sp.Expr:
    """The distance the rule asks for, D(speed, lead_speed) [m] (Theorem 1 / 2 initial condition)."""
    return protocol.rule_distance(rule_key, interp, v=speed, vL=lead_speed, initial=True)


def constraint_distance(protocol: Protocol, rule_key: str, interp: Interpretation, *,
                        speed: sp.Expr = v, lead_speed: sp.Expr = vL) -> sp.Expr:
    """The distance in MPC (5)'s constraints, D(speed, lead_speed) [m]: the rule's distance as MPC (5) prints it
    (it differs from ``initial_distance`` only under ``d0.initial=floored``, the minimal repair of Theorem 1)."""
    return protocol.rule_distance(rule_key, interp, v=speed, vL=lead_speed)


def braking_plan(protocol: Protocol, rule_key: str, horizon: int, *, start: sp.Expr = v) -> list[sp.Expr]:
    """The constant maximal-braking plan u_k = max(0, start + (k+1) a h), k = 0..N-1 [m/s]."""
    return braking_speeds(start, rule_braking(protocol, rule_key), horizon)


def leader_prediction(protocol: Protocol, rule_key: str, interp: Interpretation, horizon: int, *,
                      lead_speed: sp.Expr = vL) -> list[tuple[sp.Expr, sp.Expr]]:
    """(speed_k, advance_k) of MPC (5)'s leader prediction for k = 0..N-1, with the prediction's
    deceleration per ``lead.accel`` [m/s]."""
    speed, advance = protocol.leader_prediction(interp)
    a_name = protocol.prediction_accel(protocol.rule(rule_key).a, interp)
    sub = {SYM["a"]: _a(a_name), SYM["vL"]: lead_speed}
    return [(speed.xreplace(sub).xreplace({K: k}), advance.xreplace(sub).xreplace({K: k}))
            for k in range(horizon)]


def horizon_margins(protocol: Protocol, rule_key: str, interp: Interpretation, horizon: int, *,
                    plan: list[sp.Expr] | None = None, start: sp.Expr = v, lead_speed: sp.Expr = vL,
                    gap0: sp.Expr = gap) -> dict[str, sp.Expr]:
    """The N safety constraints of MPC (5) for a plan (default: maximal braking), as margins:

    x^Lead_{t+(k+1)h} - x_{t+(k+1)h} - D(v_{t+kh}, v^Lead_{t+kh}) for k = 0..N-1 [m].
    """
    plan = plan if plan is not None else braking_plan(protocol, rule_key, horizon, start=start)
    pred = leader_prediction(protocol, rule_key, interp, horizon, lead_speed=lead_speed)
    out: dict[str, sp.Expr] = {}
    lead_travel: sp.Expr = sp.Integer(0)
    own_travel: sp.Expr = sp.Integer(0)
    for k in range(horizon):
        lead_travel += pred[k][1] * h
        own_travel += plan[k] * h
        dist = constraint_distance(protocol, rule_key, interp, speed=plan[k], lead_speed=pred[k][0])
        out[f"k={k}"] = gap0 + lead_travel - own_travel - dist
    return out


def speed_box(cls_vmax: sp.Expr = v_max) -> list[Bound]:
    """0 <= v, vL <= v_max (eq. (3)-(4) physical constraints)."""
    return [Bound(v, "v >= 0"), Bound(cls_vmax - v, "v <= v_max"),
            Bound(vL, "vL >= 0"), Bound(cls_vmax - vL, "vL <= v_max")]


def braking_feasible(protocol: Protocol, rule_key: str, interp: Interpretation, horizon: int) -> Claim:
    """Theorem 1's proof idea: under the initial condition, maximal braking satisfies all N
    horizon constraints of MPC (5)."""
    hyp = initial_distance(protocol, rule_key, interp)
    return Claim(
        id="braking-feasible",
        statement=(f"gap >= {protocol.rule(rule_key).distance}(v, vL) implies the maximal-braking plan satisfies "
                   f"all {horizon} horizon constraints of MPC (5) ({rule_key})"),
        variables=(v, vL, gap),
        constraints=(*speed_box(), Bound(gap - hyp, "initial condition")),
        margins=horizon_margins(protocol, rule_key, interp, horizon),
        gap_hypothesis=hyp,
        source="Theorem 1; MPC (5)",
        depends_on=("d0.sign", "ds.dmin", *protocol.prediction_dependencies()),
    )


def step_invariance(protocol: Protocol, rule_key: str, interp: Interpretation, *, leader_brake: str,
                    any_first_move: bool = True) -> Claim:
    """One step of Theorem 1/2's induction: if the first move u satisfies MPC (5)'s k = 0 constraint
    (or is maximal braking), then after any admissible leader speed w the initial condition holds
    again at t+h: gap + (w - u) h >= D(u, w).

    leader_brake: the leader's most rapid deceleration (``a_i`` or ``a_h``).
    """
    a = rule_braking(protocol, rule_key)
    aL = _a(leader_brake)
    hyp = initial_distance(protocol, rule_key, interp)
    constraints = [*speed_box(),
                   Bound(w, "w >= 0"), Bound(w - (vL + aL * h), "w >= vL + a_L h"),
                   Bound(v_max - w, "w <= v_max"), Bound(vL + a_max * h - w, "w <= vL + a_max h"),
                   Bound(gap - hyp, "initial condition")]
    if any_first_move:
        speed0, adv0 = leader_prediction(protocol, rule_key, interp, 1)[0]
        k0 = gap + adv0 * h - u * h - constraint_distance(protocol, rule_key, interp, speed=u, lead_speed=speed0)
        constraints += [Bound(u, "u >= 0"), Bound(u - (v + a * h), "u >= v + a h"),
                        Bound(v_max - u, "u <= v_max"), Bound(v + a_max * h - u, "u <= v + a_max h"),
                        Bound(k0, "MPC (5) k=0 constraint")]
        first = u
        variables: tuple[sp.Symbol, ...] = (v, vL, gap, u, w)
    else:
        first = sp.Max(0, v + a * h)
        variables = (v, vL, gap, w)
    g1 = gap + (w - first) * h
    margin = g1 - initial_distance(protocol, rule_key, interp, speed=first, lead_speed=w)
    return Claim(
        id="step-invariance",
        statement=(f"gap >= D(v, vL) and an admissible first move ({'any feasible' if any_first_move else 'braking'}) "
                   f"give gap' >= D(u, w) after any leader speed w (leader brakes at most with {leader_brake}; "
                   f"{rule_key})"),
        variables=variables,
        constraints=tuple(constraints),
        margins={"t+h": margin},
        gap_hypothesis=hyp,
        source="Theorems 1-2 (induction step)",
        depends_on=("d0.sign", "ds.dmin", *protocol.prediction_dependencies()),
    )


def prediction_soundness(protocol: Protocol, rule_key: str, interp: Interpretation, horizon: int, *,
                         leader_brake: str) -> Claim:
    """The leader prediction of MPC (5) never puts the leader further ahead than it can really be:
    predicted travel after k+1 slots <= the least travel of a leader braking with ``leader_brake``."""
    aL = _a(leader_brake)
    pred = leader_prediction(protocol, rule_key, interp, horizon)
    margins: dict[str, sp.Expr] = {}
    pred_travel: sp.Expr = sp.Integer(0)
    real_travel: sp.Expr = sp.Integer(0)
    for k in range(horizon):
        pred_travel += pred[k][1] * h
        real_travel += sp.Max(0, vL + (k + 1) * aL * h) * h
        margins[f"k={k}"] = real_travel - pred_travel
    return Claim(
        id="prediction-sound",
        statement=f"the leader prediction is a lower bound of the leader's reachable positions ({leader_brake} leader)",
        variables=(vL,),
        constraints=(Bound(vL, "vL >= 0"), Bound(v_max - vL, "vL <= v_max")),
        margins=margins,
        source="MPC (5)",
        depends_on=protocol.prediction_dependencies(),
    )


def prediction_breakpoints(protocol: Protocol, rule_key: str, interp: Interpretation, horizon: int,
                           values: dict[sp.Symbol, sp.Expr]) -> list[sp.Rational]:
    """The leader speeds vL [m/s] at which MPC (5)'s leader prediction changes piece, for slots k = 0..N+1
    (the horizon of t and of t+h): the roots in vL of every clipped term (both sides of each ``Max``/``Min``)
    of the predicted speeds and advances, with the parameters *values* substituted. Only roots of terms linear
    in vL are returned (rational); the exact searches of the engines take them as search points, so a
    variant's prediction is searched where its own pieces meet, not where the paper's do."""
    out: set[sp.Rational] = set()
    for speed_k, adv_k in leader_prediction(protocol, rule_key, interp, horizon + 2):
        for e in (speed_k, adv_k):
            e = e.xreplace(values)
            terms = [e]
            for m in e.atoms(sp.Max, sp.Min):
                terms += [x - y for x in m.args for y in m.args if x is not y]
            for t in terms:
                if t.has(sp.Max, sp.Min):
                    continue
                poly = sp.Poly(sp.expand(t), vL) if t.free_symbols <= {vL} else None
                if poly is None or poly.degree() != 1:
                    continue
                c1, c0 = poly.all_coeffs()
                root = -c0 / c1
                if root.is_Rational:
                    out.add(root)
    return sorted(out)
