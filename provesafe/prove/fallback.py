"""Safety of one IV when MPC (5) may be infeasible and the IV applies the ``infeasible`` reading's move.

``thm1.no-collision`` and ``thm2.d1-no-collision`` assume MPC (5) is feasible at every step. The
``*.fallback-*`` obligations drop that assumption: at each slot the IV applies any feasible first move
when MPC (5) is feasible, and the fallback move (``infeasible``: brake with a^i_min, brake with the rule's
a, or hold the previous speed) when it is not. Decision:

* **proved** by an inductive invariant, each step a claim decided exactly (``decide``). Two candidates,
  both built in ``provesafe.claims.fallback``: (A) the rule's initial condition gap >= D(v, vL) with gap > 0
  (and gap >= d_min for min-gap): its MPC step is the step of ``thm1.invariance`` / ``thm2.d1-invariance``,
  and its fallback step is either vacuous (the invariant keeps MPC (5) feasible: the braking plan meets
  all N constraints) or decided for the fallback move; (B) the braking envelope gap > E(v, vL)
  (``claims.fallback.braking_envelope``: the follower braking with the fallback's deceleration, the leader with its
  bound) with gap > 0 -- for the fallbacks that brake. Base: Theorems 1-2's hypothesis implies it.
* **refuted** by an exact trajectory (``trajectory.run_pair``) from a state satisfying the hypothesis:
  for min-gap, the initial state itself when the hypothesis allows gap < d_min; otherwise a start where
  MPC (5) is infeasible (from the failing part's witness, the speed nudged off rest where needed), the
  leader braking as hard as it may, the follower applying feasible moves or the fallback.
* **unknown** otherwise, with the parts that failed.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import sympy as sp

from ..claims import Claim
from ..claims import fallback as CF
from ..interpretations import Interpretation
from ..params import Params, fstr
from ..protocol import Protocol
from ..verdict import Verdict
from ..vocabulary import SYM
from . import obligations as O
from . import trajectory as T
from .memo import cached, substituted
from .parts import _decide_cached, decide_part, dims_ok

SUBJECTS: dict[str, tuple[str, str, str]] = {
    # obligation id -> (rule-table row, the leader's hardest braking, target)
    "thm1.fallback-no-collision": ("single.iv.follower-iv", "a_i", "collision"),
    "thm1.fallback-min-gap": ("single.iv.follower-iv", "a_i", "min-gap"),
    "thm2.fallback-no-collision": ("single.iv.follower-hv", "a_i", "collision"),
    "thm2.fallback-min-gap": ("single.iv.follower-hv", "a_i", "min-gap"),
}


def deps(oid: str, protocol: Protocol) -> tuple[str, ...]:
    """``d0.sign``, the prediction's readings, ``infeasible``; ``lead.accel`` only where the rule brakes with
    a_h (for a_i rules both of its readings predict with a_i)."""
    rk = SUBJECTS[oid][0]
    out = ["d0.sign", "d0.initial", *protocol.prediction_dependencies(), "infeasible"]
    if protocol.rule(rk).a == "a_i":
        out = [d for d in out if d != "lead.accel"]
    return tuple(out)


def _record(name: str, claim: Claim, strict: bool, params: Params) -> dict[str, Any]:
    sub = substituted(claim, params.subs("iv"))
    dec = _decide_cached(sub, strict)
    return {"part": name, "status": "proved" if dec.status == "proved" else dec.status, "reason": dec.reason,
            "claim": sub, "point": dec.point, "margin": dec.margin_label}


def _part_record(part: O.Part, params: Params) -> dict[str, Any]:
    rec = decide_part(part, params)
    return {"part": part.name, "status": rec["status"], "reason": rec["reason"], "claim": rec["claim"],
            "counterexample": rec.get("counterexample")}


def _invariant_text(inv: tuple[CF.GapBound, ...], params: Params) -> list[str]:
    subs = params.subs("iv")
    return [f"gap {'>' if b.strict else '>='} {sp.sstr(b.expr)}  (with the parameters: "
            f"{sp.sstr(sp.expand(b.expr.xreplace(subs)) if not b.expr.has(sp.Max) else b.expr.xreplace(subs))})"
            for b in inv]


def _rule_candidate(protocol: Protocol, params: Params, interp: Interpretation, rk: str, leader: str,
                    target: str) -> tuple[tuple[CF.GapBound, ...], list[dict[str, Any]]]:
    floor = sp.Integer(0) if target == "collision" else SYM["d_min"]
    inv = CF.rule_invariant(protocol, rk, interp)
    if target != "collision":
        inv = (*inv, CF.GapBound("minimal gap", floor))
    recs: list[dict[str, Any]] = []
    # the MPC step: thm1.invariance / thm2.d1-invariance's step, thm1.no-collision's (and min-gap's) step
    recs += [_part_record(p, params) for p in O._step_parts(protocol, params, interp, rk, leader, moves=("any",))]
    pos = O._gap_invariant(rk, leader, "positive")(protocol, params, interp)
    recs += [_part_record(p, params) for p in pos if p.role == "prove"]
    if target != "collision":
        mg = O._gap_invariant(rk, leader, "min-gap")(protocol, params, interp)
        recs += [_part_record(p, params) for p in mg if p.role in ("all", "prove")]
    return inv, recs


def _fallback_parts(protocol: Protocol, params: Params, interp: Interpretation, rk: str, leader: str,
                    inv: tuple[CF.GapBound, ...], *, rule: bool) -> list[dict[str, Any]]:
    """The fallback step: vacuous when the invariant keeps MPC (5) feasible, else decided for the move."""
    if rule:
        keep = _part_record(O._braking_part(protocol, params, interp, rk), params)
    else:
        cl = cached(CF.invariant_keeps_feasible, protocol, rk, interp, inv, params.horizon)
        keep = _record("the invariant keeps MPC (5) feasible (no fallback ever)", cl, False, params)
    keep["part"] = "no fallback: " + keep["part"]
    if keep["status"] == "proved":
        return [keep]
    out = [{**keep, "status": f"{keep['status']} (not needed: the fallback step is decided instead)",
            "optional": True}]
    for cl, strict in cached(CF.invariant_step, protocol, rk, interp, inv, leader_brake=leader, move="fallback"):
        out.append(_record(f"fallback step ({interp.get('infeasible')}): " + ", ".join(cl.margins), cl, strict,
                           params))
    return out


def _envelope_candidate(protocol: Protocol, params: Params, interp: Interpretation, rk: str, leader: str,
                        target: str) -> tuple[tuple[CF.GapBound, ...], list[dict[str, Any]]] | None:
    a_f = CF.fallback_braking(protocol, rk, interp)
    if a_f is None:
        return None
    floor = sp.Integer(0) if target == "collision" else SYM["d_min"]
    inv = CF.envelope_invariant(a_f, SYM[leader], floor=floor, strict_floor=target == "collision")
    recs = []
    for cl, strict in cached(CF.invariant_base, protocol, rk, interp, inv):
        recs.append(_record("base: the hypothesis implies the invariant", cl, strict, params))
    for cl, strict in cached(CF.invariant_step, protocol, rk, interp, inv, leader_brake=leader, move="mpc"):
        recs.append(_record("MPC step: " + ", ".join(cl.margins), cl, strict, params))
    return inv, recs


def _proved(recs: list[dict[str, Any]]) -> bool:
    return all(r["status"] == "proved" for r in recs if not r.get("optional"))


def _public(recs: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{"part": r["part"], "status": r["status"], "reason": r["reason"]} for r in recs]


def _nudged(params: Params, a_rule: Fraction, v: Fraction) -> list[Fraction]:
    """Speeds to try for a start where MPC (5) is infeasible: the witness's, and (a follower at rest
    cannot collide) speeds in (0, -a h), where maximal braking still stops it within one slot."""
    b = -a_rule * params.h
    out = [v] if v > 0 else []
    out += [b * Fraction(j, 100) for j in (99, 90, 75, 50, 25, 10)]
    return out


def _search(protocol: Protocol, params: Params, interp: Interpretation, rk: str, leader: str, target: str,
            witnesses: list[dict[str, Fraction]]) -> T.Run | None:
    """An exact trajectory from the hypothesis that violates the target (see the module docstring)."""
    from . import replay as R

    a_rule = params.decel(protocol.rule(rk).a)
    floor, strict = (Fraction(0), True) if target == "collision" else (params.d_min, False)
    starts: list[tuple[Fraction, Fraction, Fraction]] = []
    later: list[tuple[Fraction, Fraction, Fraction]] = []
    for pt in witnesses:
        if "v" not in pt or "vL" not in pt:
            continue
        for vv in [*_nudged(params, a_rule, pt["v"]), pt["v"]]:
            vl = pt["vL"]
            d = R.rule_distance(protocol, interp, params, rk, vv, vl)
            for g in sorted({max(d, pt.get("gap", d)), d}):
                if g <= 0 or g < d:
                    g = max(d, Fraction(1, 10 ** 6))
                # MPC (5) infeasible at the start first (the fallback applies at once), then the others
                (later if T.feasible(protocol, interp, params, rk, vv, vl, g) else starts).append((vv, vl, g))
    starts += later
    seen = set()
    for st in starts:
        if st in seen:
            continue
        seen.add(st)
        for follower, steps in (("brake", 3000), ("max", 200)):
            run = T.run_pair(protocol, interp, params, rk, leader, *st, leader=T.brake_hardest, follower=follower,
                             steps=steps, floor=floor, strict=strict)
            if run.violation is not None:
                return run
    return None


def _cx(run: T.Run, target: str) -> dict[str, Any]:
    assert run.violation is not None
    v, vL, gap = run.states[0]
    return {"state": {"v": fstr(v), "vL": fstr(vL), "gap": fstr(gap)},
            "actions": {"leader": f"brakes as hard as it may (a_L = {run.leader_brake}) from the first slot",
                        "follower": f"maximal braking while MPC (5) is feasible"
                                    f"{' (the largest feasible move, approx.)' if run.follower == 'max' else ''}, "
                                    f"the '{run.fallback}' fallback while it is not"},
            "margin_label": f"{run.violation[0]} at step {run.violation[1]}", "margin": fstr(run.violation[2]),
            "trajectory": run.to_dict(), "replayed": True}


def run(oid: str, protocol: Protocol, params: Params, interp: Interpretation) -> tuple[Any, ...]:
    """(verdict, reason, evidence, counterexample, dims_ok) of fallback obligation *oid* under *interp*."""
    rk, leader, target = SUBJECTS[oid]
    evidence: dict[str, Any] = {"rule_key": rk, "leader_brakes_at_most": leader, "target": target,
                                "infeasible": interp.get("infeasible"), "candidates": []}
    claims: list[Claim] = []
    witnesses: list[dict[str, Fraction]] = []
    reasons = []
    cands: list[tuple[str, tuple[CF.GapBound, ...], list[dict[str, Any]], bool]] = []
    inv_a, recs_a = _rule_candidate(protocol, params, interp, rk, leader, target)
    cands.append(("(A) the rule's initial condition", inv_a, recs_a, True))
    env = _envelope_candidate(protocol, params, interp, rk, leader, target)
    if env is not None:
        cands.append(("(B) the braking envelope", env[0], env[1], False))
    for name, inv, recs, rule in cands:
        if _proved(recs):  # the fallback step only where the rest holds
            recs = recs + _fallback_parts(protocol, params, interp, rk, leader, inv, rule=rule)
        claims += [r["claim"] for r in recs]
        evidence["candidates"].append({"invariant": name, "conjuncts": _invariant_text(inv, params),
                                       "parts": _public(recs), "proved": _proved(recs)})
        for r in recs:
            cx = r.get("counterexample")
            if cx and "state" in cx:
                witnesses.append({k: Fraction(x) for k, x in cx["state"].items()})
            elif r.get("point"):
                witnesses.append(dict(r["point"]))
        if _proved(recs):
            ok, _ = dims_ok(claims)
            how = next((r["part"] for r in recs if r["part"].startswith("no fallback") and r["status"] == "proved"),
                       None)
            return (Verdict.PROVED, f"invariant {name}: " + " and ".join(_invariant_text(inv, params)) + "; base, "
                    "MPC step and " + ("no fallback (the invariant keeps MPC (5) feasible)" if how else
                                       f"fallback step ({interp.get('infeasible')})") + " proved exactly",
                    evidence, None, ok)
        bad = [r for r in recs if r["status"] != "proved" and not r.get("optional")]
        reasons.append(f"{name}: {bad[0]['part']}: {bad[0]['status']}" if bad else f"{name}: not proved")
    ok, _ = dims_ok(claims)
    if target != "collision":
        base = next((r for r in recs_a if r["part"].startswith("base") and r["status"] == "refuted"), None)
        if base is not None and base.get("counterexample"):
            st = {k: Fraction(x) for k, x in base["counterexample"]["state"].items()}
            r0 = T.run_pair(protocol, interp, params, rk, leader, st["v"], st["vL"], st["gap"], steps=0,
                            floor=params.d_min, strict=False)
            if r0.violation is not None:
                return (Verdict.REFUTED, f"the hypothesis allows gap < d_min at the start: v={fstr(st['v'])}, "
                        f"vL={fstr(st['vL'])}, gap={fstr(st['gap'])} (margin {fstr(r0.violation[2])} m)",
                        evidence, _cx(r0, target), ok)
    found = _search(protocol, params, interp, rk, leader, target, witnesses)
    if found is not None and found.violation is not None:
        evidence["search"] = "exact trajectory found"
        return (Verdict.REFUTED, f"from the hypothesis (gap >= the rule distance) with MPC (5) infeasible, the "
                f"'{interp.get('infeasible')}' fallback gives {found.violation[0]} at step {found.violation[1]} "
                f"(margin {fstr(found.violation[2])} m), exact trajectory", evidence, _cx(found, target), ok)
    evidence["search"] = f"no violating trajectory from {len(witnesses)} witness state(s)"
    return (Verdict.UNKNOWN, "no invariant proved and no violating trajectory found: " + "; ".join(reasons),
            evidence, None, ok)
