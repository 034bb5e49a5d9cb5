"""Recursive feasibility of MPC (5), one horizon constraint at a time (``thm1.recursive-feasibility``, issue #13).

With the extremality lemma (``prove.obligations.monotone_claim``: feasibility of MPC (5) is feasibility of its
maximal-braking plan), MPC (5) feasible at t gives it feasible at t+h when: constraint j at t+h minus constraint
j+1 at t is (an identity, ``feasibility_shift_identities``) a sum of prediction-shift terms and
D(p, speed_{j+1}(vL)) - D(p, speed_j(w)), each >= 0 (``prediction_shift``, ``leader_speed_monotone``), and the last
constraint at t gives the new last one at t+h (``last_constraint_step``). Each is a Claim the engines decide.
"""

from __future__ import annotations

import sympy as sp

from ..interpretations import Interpretation
from ..protocol import Protocol
from ..vocabulary import SYM
from .fallback import leader_box as _leader_box
from .rules import rule_braking
from .single_lane import Bound, Claim, constraint_distance, horizon_margins, leader_prediction, u, w

v, vL, gap, h, v_max = (SYM[n] for n in ("v", "vL", "gap", "h", "v_max"))


def leader_speed_monotone(protocol: Protocol, rule_key: str, interp: Interpretation) -> Claim:
    """MPC (5)'s distance is non-increasing in the leader speed: D(u, vL) >= D(u, w) for vL <= w [m]."""
    d = constraint_distance
    cons = (Bound(u, "u >= 0"), Bound(v_max - u, "u <= v_max"), Bound(vL, "vL >= 0"),
            Bound(w - vL, "w >= vL"), Bound(v_max - w, "w <= v_max"))
    return Claim("leader-monotone", "D(u, vL) >= D(u, w) whenever vL <= w", (u, vL, w), cons,
                 {"D(u, vL) - D(u, w)": d(protocol, rule_key, interp, speed=u, lead_speed=vL)
                  - d(protocol, rule_key, interp, speed=u, lead_speed=w)},
                 source="eq. (6) / the rule's distance", depends_on=("d0.sign", "ds.dmin"))


def prediction_shift(protocol: Protocol, rule_key: str, interp: Interpretation, horizon: int, *,
                     leader_brake: str) -> Claim:
    """Re-predicting the leader from its actual speed w one slot later never predicts it slower or behind:
    w >= advance_0(vL), advance_i(w) >= advance_{i+1}(vL) and speed_i(w) >= speed_{i+1}(vL) for
    i = 0..N-2, for every admissible w (leader braking at most with *leader_brake*). Margins times h [m]."""
    at_vl = leader_prediction(protocol, rule_key, interp, horizon)
    at_w = leader_prediction(protocol, rule_key, interp, horizon, lead_speed=w)
    margins = {"(w - advance_0(vL)) h": (w - at_vl[0][1]) * h}
    for i in range(horizon - 1):
        margins[f"(advance_{i}(w) - advance_{i + 1}(vL)) h"] = (at_w[i][1] - at_vl[i + 1][1]) * h
        margins[f"(speed_{i}(w) - speed_{i + 1}(vL)) h"] = (at_w[i][0] - at_vl[i + 1][0]) * h
    cons = (Bound(vL, "vL >= 0"), Bound(v_max - vL, "vL <= v_max"), *_leader_box(leader_brake))
    return Claim("prediction-shift", f"the prediction from w dominates the prediction from vL shifted by one slot "
                 f"(leader braking >= {leader_brake})", (vL, w), cons, margins, source="MPC (5) leader prediction",
                 depends_on=protocol.prediction_dependencies())


def last_constraint_step(protocol: Protocol, rule_key: str, interp: Interpretation, horizon: int, *,
                         leader_brake: str) -> Claim:
    """The constraint MPC (5) adds at t+h (k = N-1) from its last one at t: with the follower's planned speed
    u over slot N-1, the predicted gap after N slots gap >= D(u, speed_{N-1}(vL)), one more slot of braking
    (max(0, u + a h)) against the re-predicted leader keeps it:
    gap + [w - advance_0(vL) + sum_{i<N-1} (advance_i(w) - advance_{i+1}(vL)) + advance_{N-1}(w)] h
        - max(0, u + a h) h >= D(max(0, u + a h), speed_{N-1}(w)).
    Variables u (any planned speed in [0, v_max]), vL, w, gap (the predicted gap)."""
    a = rule_braking(protocol, rule_key)
    at_vl = leader_prediction(protocol, rule_key, interp, horizon)
    at_w = leader_prediction(protocol, rule_key, interp, horizon, lead_speed=w)
    n = horizon - 1
    bracket = w - at_vl[0][1] + sum((at_w[i][1] - at_vl[i + 1][1] for i in range(n)), sp.Integer(0)) + at_w[n][1]
    nxt = sp.Max(0, u + a * h)
    hyp = constraint_distance(protocol, rule_key, interp, speed=u, lead_speed=at_vl[n][0])
    cons = (Bound(u, "u >= 0"), Bound(v_max - u, "u <= v_max"), Bound(vL, "vL >= 0"), Bound(v_max - vL, "vL <= v_max"),
            *_leader_box(leader_brake), Bound(gap - hyp, f"MPC (5) constraint k={n} at t"))
    margin = gap + bracket * h - nxt * h - constraint_distance(protocol, rule_key, interp, speed=nxt,
                                                               lead_speed=at_w[n][0])
    return Claim("last-constraint", "the last constraint at t gives the new last constraint at t+h",
                 (vL, gap, u, w), cons, {f"t+h k={n}": margin}, gap_hypothesis=hyp, source="MPC (5), Theorem 1",
                 depends_on=("d0.sign", "ds.dmin", *protocol.prediction_dependencies()))


def feasibility_shift_identities(protocol: Protocol, rule_key: str, interp: Interpretation,
                                 horizon: int) -> list[sp.Expr]:
    """Residuals r_j, j = 0..N-1, each identically 0 when constraint j at t+h minus constraint j+1 at t
    (j = N-1: minus the predicted gap after N slots at t) equals the sum the lemmas bound
    (``prediction_shift``, ``leader_speed_monotone``; ``last_constraint_step`` for j = N-1). The planned
    speeds are free symbols p_0 = u, p_1, ..., p_N, so the identities hold for every plan; the clips (Max,
    Min) are opaque (equal clips cancel), so nothing is expanded inside them."""
    p = [u, *(sp.Symbol(f"p{k}", real=True) for k in range(1, horizon + 1))]
    at_vl = leader_prediction(protocol, rule_key, interp, horizon)
    at_w = leader_prediction(protocol, rule_key, interp, horizon, lead_speed=w)
    m_t = horizon_margins(protocol, rule_key, interp, horizon, plan=p[:horizon])
    m_1 = horizon_margins(protocol, rule_key, interp, horizon, plan=p[1:horizon + 1], lead_speed=w,
                          gap0=gap + (w - u) * h)

    def dist(speed: sp.Expr, lead: sp.Expr) -> sp.Expr:
        return constraint_distance(protocol, rule_key, interp, speed=speed, lead_speed=lead)

    out = []
    n = horizon - 1
    for j in range(horizon):
        if j < n:
            shift = w - at_vl[0][1] + sum((at_w[i][1] - at_vl[i + 1][1] for i in range(j + 1)), sp.Integer(0))
            rhs = shift * h + dist(p[j + 1], at_vl[j + 1][0]) - dist(p[j + 1], at_w[j][0])
            out.append(_opaque_expand(m_1[f"k={j}"] - m_t[f"k={j + 1}"] - rhs))
        else:
            G = m_t[f"k={n}"] + dist(p[n], at_vl[n][0])
            bracket = (w - at_vl[0][1] + sum((at_w[i][1] - at_vl[i + 1][1] for i in range(n)), sp.Integer(0))
                       + at_w[n][1])
            out.append(_opaque_expand(m_1[f"k={n}"] - (G + bracket * h - p[n + 1] * h - dist(p[n + 1], at_w[n][0]))))
    return out


def _opaque_expand(e: sp.Expr) -> sp.Expr:
    """``expand`` with every Max / Min node kept as an opaque symbol (equal nodes, equal symbols)."""
    nodes: dict[sp.Basic, sp.Symbol] = {}

    def rec(x: sp.Basic) -> sp.Basic:
        if isinstance(x, (sp.Max, sp.Min)):
            if x not in nodes:
                nodes[x] = sp.Dummy(f"clip{len(nodes)}")
            return nodes[x]
        if not x.args:
            return x
        return x.func(*[rec(a) for a in x.args])

    out = sp.expand(rec(e))
    return out.xreplace({s: n for n, s in nodes.items()})
