"""Differential test over protocol items: one item changed, every engine reading it sees the change, and the
engines agree with the claims on the changed margins at exact points.

For each distance, each rule row, each field of the leader prediction and each lane-change condition, a variant
that changes only that item is built. For the paper's protocol and for the variant, every engine's own compiled
form of each margin (prove's obligation claims, certify's problems, the simulator's MPC models, HV rule, lane-change
conditions and MPC (15) rows) is evaluated at exact rational points and compared with the claim it comes from.
"""

from __future__ import annotations

from dataclasses import replace
from fractions import Fraction
from typing import Any

import pytest
import sympy as sp

from provesafe import claims as C
from provesafe.catalog import get_protocol
from provesafe.certify.margins import build_problem
from provesafe.claims import lane_change
from provesafe.compile import exact_function, to_fraction
from provesafe.interpretations import Interpretation
from provesafe.mpc import build_model
from provesafe.params import load_params
from provesafe.protocol import Condition, K, Protocol
from provesafe.prove import obligations as O
from provesafe.setting import Setting
from provesafe.sim import drivers, lanechange, multilane
from provesafe.vocabulary import SYM

LMK = get_protocol("lmk")
PAPER = replace(load_params("paper"), horizon=4)
"""The paper's parameters with a short horizon (N = 4), so that the test is fast."""
INTERP = Interpretation()
F = Fraction
THIRD = sp.Rational(1, 3)
POINTS = [(F(12), F(9), F(1, 7)), (F(3, 2), F(20), F(2, 3))]
"""(v, vL, slack [m]): own and leader speed [m/s] and the gap's slack above the rule distance."""
HV_ROWS = ("single.hv", "multi.hv", "multi.hv.processing")
CERTIFIED_ROWS = ("single.iv.follower-iv", "single.hv")
"""Rows whose certify problems are built here (certify builds every row of ``RULE_KEYS`` the same way)."""


_COMPILED: dict[sp.Expr, tuple[Any, list[str]]] = {}


def _value(expr: sp.Expr, **point: Fraction) -> Fraction:
    """*expr* at the exact point (compiled once per expression)."""
    hit = _COMPILED.get(expr)
    if hit is None:
        names = sorted(str(s) for s in expr.free_symbols)
        hit = _COMPILED[expr] = (exact_function(expr, names), names)
    return to_fraction(hit[0](*[point[n] for n in hit[1]]))


def _variants() -> list[tuple[str, Protocol]]:
    out: list[tuple[str, Protocol]] = []
    for name, d in LMK.distances.items():
        out.append((f"distance {name}", replace(LMK, id=f"t-{name}", distances={
            **LMK.distances, name: replace(d, expr=d.expr + THIRD)})))
    for key, rule in LMK.rules.items():
        other = "a_h" if rule.a == "a_i" else "a_i"
        out.append((f"rule {key}", replace(LMK, id=f"t-{key}", rules={**LMK.rules, key: replace(rule, a=other)})))
    vL, a, h = SYM["vL"], SYM["a"], SYM["h"]
    hold = vL + a * h
    out.append(("prediction speed", replace(LMK, id="t-speed", prediction=replace(
        LMK.prediction, speed=hold, advance=vL + (K + 1) * a * h))))
    out.append(("prediction advance", replace(LMK, id="t-advance", prediction=replace(
        LMK.prediction, speed=vL + (K + 1) * a * h, advance=hold))))
    out.append(("prediction clip", replace(LMK, id="t-clip", prediction=replace(LMK.prediction, clip=False))))
    out.append(("prediction accel", replace(LMK, id="t-accel", prediction=replace(LMK.prediction, accel="hardest"))))
    for cid, cond in LMK.conditions.items():
        changed: Condition = replace(cond, extra=cond.extra + THIRD)
        out.append((f"condition {cid}", replace(LMK, id=f"t-{cid}", conditions={**LMK.conditions, cid: changed})))
    return out


VARIANTS = _variants()


def _mpc5_probes(protocol: Protocol) -> dict[str, dict[str, Fraction]]:
    """Per rule row and point: the worst MPC (5) horizon margin of maximal braking [m], at a fixed gap as the
    claims, prove and the simulator compute it, and at the rule distance's gap (the worst gap of the theorem's
    hypothesis) as the claims and certify compute it."""
    out: dict[str, dict[str, Fraction]] = {}
    N = PAPER.horizon
    for key in protocol.rules:
        cls = C.rule_class(key)
        subs = PAPER.subs(cls)
        claim_m = [m.xreplace(subs) for m in C.horizon_margins(protocol, key, INTERP, N).values()]
        dist = C.initial_distance(protocol, key, INTERP).xreplace(subs)
        prove_claim = O._braking_part(protocol, PAPER, INTERP, key).claim
        prove_m = [m.xreplace(subs) for m in prove_claim.margins.values()]
        model = build_model(protocol, key, INTERP, PAPER, N, cls)
        problem = (build_problem(protocol, PAPER, "braking-feasible", key, INTERP) if key in CERTIFIED_ROWS
                   else None)
        for i, (v, vL, slack) in enumerate(POINTS):
            pt = {"v": v, "vL": vL, "gap": F(40) + slack}
            rec = {"claims": min(_value(m, **pt) for m in claim_m), "prove": min(_value(m, **pt) for m in prove_m)}
            plan = [max(F(0), v + (k + 1) * model.a_plan * PAPER.h) for k in range(N)]
            rec["sim"] = min(model.plan_margins_exact(plan, vL, pt["gap"]))
            out[f"mpc5 {key} @{i}"] = rec
            if problem is not None:
                worst = {"v": v, "vL": vL, "gap": _value(dist, v=v, vL=vL)}
                out[f"mpc5 worst-gap {key} @{i}"] = {
                    "claims": min(_value(m, **worst) for m in claim_m),
                    "certify": min(_value(m, v=v, vL=vL) for m in problem.margins.values())}
    return out


def _hv_probes(protocol: Protocol) -> dict[str, dict[str, Fraction]]:
    """The HV rule margin m(u, vL, gap) of every HV row, by the claims and by the simulator's driver [m]."""
    out = {}
    for key in HV_ROWS:
        expr = C.hv_rule_margin(protocol, key, INTERP).xreplace(PAPER.subs("hv"))
        rule = drivers.hv_rule(protocol, INTERP, PAPER, key)
        for i, (v, vL, slack) in enumerate(POINTS):
            pt = {"u": v, "vL": vL, "gap": F(25) + slack}
            out[f"hv-rule {key} @{i}"] = {"claims": _value(expr, **pt), "sim": rule.margin_exact(v, vL, pt["gap"])}
    return out


def _condition_probes(protocol: Protocol) -> dict[str, dict[str, Fraction]]:
    """Each lane-change condition's right-hand side, by the claims and by the simulator's exact evaluator; for
    condition (ii) also the hypothesis of prove's MPC (15) obligation [m]."""
    out = {}
    for cid, cond in protocol.conditions.items():
        expr = lane_change.condition_margin(protocol, cid, INTERP).xreplace(PAPER.subs(cond.who))
        fn, names = lanechange.condition_function(protocol, INTERP, PAPER, cid)
        for i, (v, vL, slack) in enumerate(POINTS):
            args = {"v": v, "vL": vL, "vF": vL, "T": F(3) + slack}
            rhs = F(40) - _value(expr, gap=F(40), **args)
            rec = {"claims": rhs, "sim": to_fraction(fn(*[args[n] for n in names]))}
            if cid == "iv.ii":
                lproto, rk = lane_change.cj_protocol(protocol, INTERP)
                claim = O.static_obstacle_claim(lproto, rk, INTERP, PAPER.horizon)
                assert claim.gap_hypothesis is not None
                rec["prove"] = _value(claim.gap_hypothesis.xreplace(PAPER.subs("iv")), v=v)
            out[f"condition {cid} @{i}"] = rec
    return out


def _mpc15_probes(protocol: Protocol) -> dict[str, dict[str, Fraction]]:
    """MPC (15)'s c^l margins of "first move u, then braking", by the claims and by the simulator's evaluator."""
    setting = Setting.of(protocol, PAPER, INTERP)
    fixed = multilane._FixedObstacle.build(setting)
    margins = [m.xreplace(PAPER.subs("iv")) for m in
               lane_change.cl_first_move_margins(protocol, INTERP, PAPER.horizon).values()]
    out = {}
    for i, (v, _vL, slack) in enumerate(POINTS):
        gap = F(60) + slack
        out[f"mpc15-cl @{i}"] = {"claims": min(_value(m, u=v, gap=gap) for m in margins),
                                 "sim": fixed.margin_exact(v, gap)}
    return out


def _prediction_probes(protocol: Protocol) -> dict[str, dict[str, Fraction]]:
    """The prediction-soundness margins (leader braking with a_i), by the claims, prove and certify [m]."""
    out = {}
    for key in CERTIFIED_ROWS:
        subs = PAPER.subs(C.rule_class(key))
        claim = C.prediction_soundness(protocol, key, INTERP, PAPER.horizon, leader_brake="a_i")
        problem = build_problem(protocol, PAPER, "prediction-sound", key, INTERP, "a_i")
        prove = O._prediction_sound(protocol, PAPER, INTERP)[0].claim if key == "single.iv.follower-iv" else None
        for i, (_v, vL, _slack) in enumerate(POINTS):
            rec = {"claims": min(_value(m.xreplace(subs), vL=vL) for m in claim.margins.values()),
                   "certify": min(_value(m, vL=vL) for m in problem.margins.values())}
            if prove is not None:
                rec["prove"] = min(_value(m.xreplace(subs), vL=vL) for m in prove.margins.values())
            out[f"prediction {key} @{i}"] = rec
    return out


PROBES = (_mpc5_probes, _hv_probes, _condition_probes, _mpc15_probes, _prediction_probes)


def _all(protocol: Protocol) -> dict[str, dict[str, Fraction]]:
    out: dict[str, dict[str, Fraction]] = {}
    for probe in PROBES:
        out.update(probe(protocol))
    return out


@pytest.fixture(scope="module")
def paper_values() -> dict[str, dict[str, Fraction]]:
    return _all(LMK)


def _disagreements(values: dict[str, dict[str, Any]]) -> list[str]:
    return [f"{name}: {rec}" for name, rec in values.items() if len(set(rec.values())) != 1]


def test_engines_agree_with_the_claims_on_the_paper(paper_values: dict[str, dict[str, Fraction]]) -> None:
    """On the paper's protocol, every engine's compiled margin equals the claim's at every exact point."""
    assert [] == _disagreements(paper_values)
    assert {"claims", "prove", "certify", "sim"} <= {e for rec in paper_values.values() for e in rec}


@pytest.mark.parametrize(("item", "variant"), VARIANTS, ids=[name for name, _ in VARIANTS])
def test_one_item_changes_every_engine_reading_it(item: str, variant: Protocol,
                                                  paper_values: dict[str, dict[str, Fraction]]) -> None:
    """A variant changing only *item*: the engines still agree with the claims, and some margin changed."""
    values = _all(variant)
    assert [] == _disagreements(values)
    changed = [name for name, rec in values.items() if rec["claims"] != paper_values[name]["claims"]]
    assert changed, f"{item}: no engine margin reads this protocol item"
    for name in changed:  # every engine that computes a changed margin computes the new value
        assert all(val != paper_values[name][engine] for engine, val in values[name].items()), name
