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
from provesafe.sim import drivers, lanechange, mpc15
from provesafe.vocabulary import SYM

LMK = get_protocol("lmk")
PAPER = replace(load_params("paper"), horizon=3)
"""The paper's parameters with a short horizon (N = 3), so that the test is fast."""
INTERP = Interpretation()
F = Fraction
THIRD = sp.Rational(1, 3)
POINTS = [(F(12), F(9), F(1, 7)), (F(3, 2), F(1, 10), F(2, 3))]
"""(v, vL, slack [m]): own and leader speed [m/s] and the gap's slack above the rule distance."""
HV_ROWS = ("single.hv", "multi.hv", "multi.hv.processing")
CERTIFIED_ROWS = ("single.iv.follower-iv",)
"""Rows whose certify problems are built here (certify builds every row of ``RULE_KEYS`` the same way)."""


_COMPILED: dict[sp.Expr, tuple[Any, list[str]]] = {}


def _value(expr: sp.Expr, **point: Fraction) -> Fraction:
    """*expr* at the exact point (compiled once per expression)."""
    hit = _COMPILED.get(expr)
    if hit is None:
        names = sorted(str(s) for s in expr.free_symbols)
        hit = _COMPILED[expr] = (exact_function(expr, names), names)
    return to_fraction(hit[0](*[point[n] for n in hit[1]]))


Probe = tuple[str, str]
"""(kind, name): ``("mpc5", rule key)``, ``("hv", rule key)``, ``("condition", cid)``, ``("mpc15", "cl")`` or
``("prediction", rule key)`` -- one margin family, computed by each engine that computes it."""


def _reading(protocol: Protocol, item: str) -> list[Probe]:
    """The margin families that read *item*, from the protocol's data: the rows that use a distance, the row
    itself, the conditions; for the prediction, rows with either braking."""
    kind, _, name = item.partition(" ")
    out: list[Probe] = []
    if kind == "distance":
        out += [("mpc5", k) for k, r in protocol.rules.items() if r.distance == name]
        out += [("hv", k) for k in HV_ROWS if protocol.rules[k].distance == name]
        out += [("condition", c) for c, cond in protocol.conditions.items() if cond.distance == name]
        if name == "ds":
            out.append(("mpc15", "cl"))
    elif kind == "rule":
        out.append(("mpc5", name))
        if name in HV_ROWS:
            out.append(("hv", name))
    elif kind == "prediction":  # the speed enters the distance only; the advance, clip and braking the travel too
        out.append(("mpc5", "single.iv.follower-hv"))
        if name != "speed":
            out.append(("prediction", "single.hv"))
        if name != "accel":  # the hardest braking changes only the rows that plan with a^h_min
            out.append(("mpc5", "single.iv.follower-iv"))
            if name != "speed":
                out.append(("prediction", "single.iv.follower-iv"))
    else:
        out.append(("condition", name))
    return out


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
FAST = ("distance ds", "rule single.iv.follower-hv", "prediction clip", "condition iv.ii")
"""One item of each kind in the default run; every item under ``pytest -m slow``."""


def _mpc5(protocol: Protocol, key: str) -> dict[str, dict[str, Any]]:
    """MPC (5)'s horizon margins of maximal braking for row *key* [m]: at a fixed gap as the claims, prove and the
    simulator compute them, and at the worst gap of the hypothesis (the rule distance) as the claims and
    certify compute them (certify builds its problems at that gap)."""
    out: dict[str, dict[str, Any]] = {}
    N = PAPER.horizon
    cls = C.rule_class(key)
    subs = PAPER.subs(cls)
    claim_m = [m.xreplace(subs) for m in C.horizon_margins(protocol, key, INTERP, N).values()]
    prove_m = [m.xreplace(subs) for m in O._braking_part(protocol, PAPER, INTERP, key).claim.margins.values()]
    model = build_model(protocol, key, INTERP, PAPER, N, cls)
    for i, (v, vL, slack) in enumerate(POINTS):
        pt = {"v": v, "vL": vL, "gap": F(40) + slack}
        plan = [max(F(0), v + (k + 1) * model.a_plan * PAPER.h) for k in range(N)]
        out[f"mpc5 {key} @{i}"] = {"claims": tuple(_value(m, **pt) for m in claim_m),
                                   "prove": tuple(_value(m, **pt) for m in prove_m),
                                   "sim": tuple(model.plan_margins_exact(plan, vL, pt["gap"]))}
    if key in CERTIFIED_ROWS:
        dist = C.initial_distance(protocol, key, INTERP).xreplace(subs)
        problem = build_problem(protocol, PAPER, "braking-feasible", key, INTERP)
        for i, (v, vL, _slack) in enumerate(POINTS):
            worst = {"v": v, "vL": vL, "gap": _value(dist, v=v, vL=vL)}
            out[f"mpc5 worst-gap {key} @{i}"] = {
                "claims": tuple(_value(m, **worst) for m in claim_m),
                "certify": tuple(_value(m, v=v, vL=vL) for m in problem.margins.values())}
    return out


def _hv(protocol: Protocol, key: str) -> dict[str, dict[str, Any]]:
    """The HV rule margin m(u, vL, gap) of row *key*, by the claims and by the simulator's driver [m]."""
    expr = C.hv_rule_margin(protocol, key, INTERP).xreplace(PAPER.subs("hv"))
    rule = drivers.hv_rule(protocol, INTERP, PAPER, key)
    out = {}
    for i, (v, vL, slack) in enumerate(POINTS):
        pt = {"u": v, "vL": vL, "gap": F(25) + slack}
        out[f"hv-rule {key} @{i}"] = {"claims": _value(expr, **pt), "sim": rule.margin_exact(v, vL, pt["gap"])}
    return out


def _condition(protocol: Protocol, cid: str) -> dict[str, dict[str, Any]]:
    """Condition *cid*'s right-hand side, by the claims and by the simulator's exact evaluator; for condition (ii)
    also the hypothesis of prove's MPC (15) obligation [m]."""
    cond = protocol.conditions[cid]
    expr = lane_change.condition_margin(protocol, cid, INTERP).xreplace(PAPER.subs(cond.who))
    fn, names = lanechange.condition_function(protocol, INTERP, PAPER, cid)
    out = {}
    for i, (v, vL, slack) in enumerate(POINTS):
        args = {"v": v, "vL": vL, "vF": vL, "T": F(3) + slack}
        rec = {"claims": F(40) - _value(expr, gap=F(40), **args), "sim": to_fraction(fn(*[args[n] for n in names]))}
        if cid == "iv.ii":
            lproto, rk = lane_change.cj_protocol(protocol, INTERP)
            claim = O.static_obstacle_claim(lproto, rk, INTERP, PAPER.horizon)
            assert claim.gap_hypothesis is not None
            rec["prove"] = _value(claim.gap_hypothesis.xreplace(PAPER.subs("iv")), v=v)
        out[f"condition {cid} @{i}"] = rec
    return out


def _mpc15(protocol: Protocol, _name: str) -> dict[str, dict[str, Any]]:
    """MPC (15)'s c^l margins of "first move u, then braking", by the claims and by the simulator's evaluator."""
    fixed = mpc15.FixedObstacle.build(Setting.of(protocol, PAPER, INTERP))
    margins = [m.xreplace(PAPER.subs("iv")) for m in
               lane_change.cl_first_move_margins(protocol, INTERP, PAPER.horizon).values()]
    out = {}
    for i, (v, _vL, slack) in enumerate(POINTS):
        gap = F(60) + slack
        out[f"mpc15-cl @{i}"] = {"claims": min(_value(m, u=v, gap=gap) for m in margins),
                                 "sim": fixed.margin_exact(v, gap)}
    return out


def _prediction(protocol: Protocol, key: str) -> dict[str, dict[str, Any]]:
    """The prediction-soundness margins of row *key* (leader braking with a_i), by the claims, certify and (for
    the IV row prove decides it for) prove [m]."""
    subs = PAPER.subs(C.rule_class(key))
    claim = C.prediction_soundness(protocol, key, INTERP, PAPER.horizon, leader_brake="a_i")
    problem = build_problem(protocol, PAPER, "prediction-sound", key, INTERP, "a_i")
    prove = O._prediction_sound(protocol, PAPER, INTERP)[0].claim if key == "single.iv.follower-iv" else None
    out = {}
    for i, (_v, vL, _slack) in enumerate(POINTS):
        rec = {"claims": tuple(_value(m.xreplace(subs), vL=vL) for m in claim.margins.values()),
               "certify": tuple(_value(m, vL=vL) for m in problem.margins.values())}
        if prove is not None:
            rec["prove"] = tuple(_value(m.xreplace(subs), vL=vL) for m in prove.margins.values())
        out[f"prediction {key} @{i}"] = rec
    return out


PROBES = {"mpc5": _mpc5, "hv": _hv, "condition": _condition, "mpc15": _mpc15, "prediction": _prediction}


def _compute(protocol: Protocol, probes: list[Probe]) -> dict[str, dict[str, Any]]:
    out: dict[str, dict[str, Any]] = {}
    for kind, name in probes:
        out.update(PROBES[kind](protocol, name))
    return out


def _every_probe() -> list[Probe]:
    return sorted({p for item, _ in VARIANTS for p in _reading(LMK, item)})


_PAPER: dict[Probe, dict[str, dict[str, Any]]] = {}


def _paper(probes: list[Probe]) -> dict[str, dict[str, Any]]:
    """The paper protocol's values of *probes* (computed once per probe in the session)."""
    out: dict[str, dict[str, Any]] = {}
    for probe in probes:
        if probe not in _PAPER:
            _PAPER[probe] = _compute(LMK, [probe])
        out.update(_PAPER[probe])
    return out


def _disagreements(values: dict[str, dict[str, Any]]) -> list[str]:
    return [f"{name}: {rec}" for name, rec in values.items() if len(set(rec.values())) != 1]


@pytest.mark.parametrize("probes", [
    pytest.param([p for item in FAST for p in _reading(LMK, item)], id="items of the default run"),
    pytest.param(_every_probe(), id="every margin family", marks=pytest.mark.slow)])
def test_engines_agree_with_the_claims_on_the_paper(probes: list[Probe]) -> None:
    """On the paper's protocol, every engine's compiled margin equals the claim's at every exact point."""
    values = _paper(probes)
    assert [] == _disagreements(values)
    assert {"claims", "prove", "sim"} <= {e for rec in values.values() for e in rec}


def test_every_protocol_item_is_read() -> None:
    """Every distance, rule row, prediction field and condition of the paper's protocol is read by some margin."""
    items = {name for name, _ in VARIANTS}
    assert {f"rule {k}" for k in LMK.rules} | {f"distance {d}" for d in LMK.distances} <= items
    assert all(_reading(LMK, item) for item in items)




def _params() -> list[Any]:
    return [pytest.param(name, v, id=name, marks=() if name in FAST else pytest.mark.slow) for name, v in VARIANTS]


@pytest.mark.parametrize(("item", "variant"), _params())
def test_one_item_changes_every_engine_reading_it(item: str, variant: Protocol) -> None:
    """A variant changing only *item*: the engines agree with the claims on it, and every engine computing a
    margin family that reads the item computes a new value."""
    probes = _reading(LMK, item)
    values, paper_values = _compute(variant, probes), _paper(probes)
    assert [] == _disagreements(values)
    families: dict[tuple[str, str], list[bool]] = {}
    for name, rec in values.items():
        if name.startswith("mpc5 worst-gap"):  # a constant in a distance cancels at the hypothesis' worst gap
            continue
        family = name.rsplit(" @", 1)[0]
        for engine, val in rec.items():
            families.setdefault((family, engine), []).append(val != paper_values[name][engine])
    assert [] == [f"{family} ({engine})" for (family, engine), moved in families.items() if not any(moved)]
