"""Claims indexed by the horizon slot k = 0..N-1, for every N >= 1.

Three claims of ``provesafe.claims`` / ``prove.obligations`` have one margin per slot: MPC (5)'s
horizon constraints for the maximal-braking plan (``braking_feasible``), the soundness of the leader
prediction (``prediction_soundness``) and MPC (15)'s constraint w.r.t. c^l (``static_obstacle_claim``).
Margin k of the claim built for horizon N does not depend on N (the margins are partial sums over
the slots j <= k), so the claim for every N is the claim "margin k >= 0 for every k >= 0".

*Shift lemma* (braking plan and static obstacle). Let T be one slot of the maximal-braking plan and
of the leader prediction: T(v, vL, gap) = (u_0, s_0, gap + (adv_0 - u_0) h) with u_0 = max(0, v + a h)
and (s_0, adv_0) the prediction's slot 0. If the slot-(K+1) terms from a state equal the slot-K
terms from its image under T (the *shift identities*, for every integer K >= 0: the plan
u_{K+1}(v) = u_K(u_0(v)), the prediction s_{K+1}(vL) = s_K(s_0(vL)), adv_{K+1}(vL) = adv_K(s_0(vL))),
then margin_k(x) = margin_0(T^k x). If moreover T maps the speed box into itself, and margin_0 >= 0
on the hypothesis set S = {box, gap >= D(v, vL)} (the claim for N = 1), then T maps S into S
(margin_0(x) >= 0 says exactly that T x satisfies the hypothesis), so by induction on k every
margin is >= 0: the claim holds for every N iff it holds for N = 1.

*Telescoping lemma* (the prediction, and the braking plan when the shift identities fail, e.g. the
'hold' prediction): margin_k - margin_{k-1} = Delta(k) with Delta(K) an expression in the state and
K; if Delta(K) >= 0 for every K >= 1 and margin_0 >= 0, every margin is >= 0.

Every identity and inequality of a lemma is proved as a claim with K a real variable >= 0 (or >= 1),
which covers every integer slot, by the same certificates as the claims themselves. The slot-K
terms come from the protocol's prediction (expressions in K) and from the maximal-braking formula
u_k = max(0, start + (k+1) a h) of ``claims.braking_plan`` (the lower end of eq. (3) iterated); a
regression check compares them, and the composed margins, with the claims built for N = 4.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import sympy as sp

from ... import claims as C
from ...claims import Bound, Claim
from ...interpretations import Interpretation
from ...protocol import K, Protocol
from ...vocabulary import SYM
from .polys import KR, xrep
from .proof import PartProof, prove_part
from .space import Cell

v, vL, gap, h, v_max = (SYM[n] for n in ("v", "vL", "gap", "h", "v_max"))
__all__ = ["KR", "Lemma", "braking_lemma", "prediction_lemma", "static_lemma"]


@dataclass
class Lemma:
    """The outcome of a horizon lemma on a cell: the proved steps (claims and their proofs) or why not."""

    kind: str
    proved: bool
    reason: str
    steps: list[tuple[str, PartProof]] = field(default_factory=list)
    checks: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "proved": self.proved, "reason": self.reason, "checks": self.checks,
                "steps": [{"step": s, "proof": p.to_dict()} for s, p in self.steps]}


def kind_of(claim: Claim) -> str | None:
    return {"braking-feasible": "braking", "prediction-sound": "prediction",
            "static-obstacle": "static"}.get(claim.id)


def rule_of(part_name: str) -> str | None:
    m = re.search(r"\[([a-z.\-]+)\]", part_name)
    return m.group(1) if m else None


def _prediction_k(protocol: Protocol, rule_key: str, interp: Interpretation) -> tuple[sp.Expr, sp.Expr]:
    """(speed(K), advance(K)) of the leader prediction with the slot index K symbolic (claims.leader_prediction's
    substitution of the deceleration, with K kept)."""
    speed, advance = protocol.leader_prediction(interp)
    a_name = protocol.prediction_accel(protocol.rule(rule_key).a, interp)
    sub = {SYM["a"]: SYM[a_name]}
    return xrep(speed, {**sub, K: KR}), xrep(advance, {**sub, K: KR})


def _plan_k(protocol: Protocol, rule_key: str, start: sp.Expr = v) -> sp.Expr:
    """u_K = max(0, start + (K+1) a h): claims.braking_plan's slot 0 from start + K a h."""
    a = C.rule_braking(protocol, rule_key)
    return C.braking_plan(protocol, rule_key, 1, start=start + KR * a * h)[0]


def _identity(name: str, lhs: sp.Expr, rhs: sp.Expr, variables: tuple[sp.Symbol, ...], box: list[Bound],
              cell: Cell) -> tuple[bool, PartProof]:
    cl = Claim(name, name, variables, (*box, Bound(KR, "K >= 0")), {"lhs - rhs": lhs - rhs, "rhs - lhs": rhs - lhs})
    pr = prove_part(cl, False, cell)
    return pr.proved, pr


def _nonneg(name: str, margins: dict[str, sp.Expr], variables: tuple[sp.Symbol, ...], box: list[Bound],
            cell: Cell) -> tuple[bool, PartProof]:
    cl = Claim(name, name, variables, tuple(box), margins)
    pr = prove_part(cl, False, cell)
    return pr.proved, pr


def _equal(a: sp.Expr, b: sp.Expr, trials: int = 8) -> bool:
    """Regression check (not a proof): equal structurally, or at random exact points of state and parameters."""
    if sp.expand(a - b) == 0:
        return True
    import random
    from fractions import Fraction

    from .space import PARAMS
    rng = random.Random(7)
    syms = sorted((a - b).free_symbols, key=lambda s: s.name)  # type: ignore[attr-defined]
    for _ in range(trials):
        vals: dict[sp.Symbol, sp.Expr] = {}
        for s in syms:
            x = Fraction(rng.randint(1, 400), rng.choice([7, 10, 13, 100]))
            if s.name in ("a_i", "a_h", "a"):  # type: ignore[attr-defined]
                x = -x
            vals[s] = sp.Rational(x.numerator, x.denominator)
        if SYM["a_i"] in vals and SYM["a_h"] in vals and not vals[SYM["a_i"]] < vals[SYM["a_h"]]:
            vals[SYM["a_i"]], vals[SYM["a_h"]] = vals[SYM["a_h"]] - 1, vals[SYM["a_i"]]
        if xrep(a - b, vals) != 0:
            return False
    del PARAMS
    return True


def braking_lemma(protocol: Protocol, rule_key: str, interp: Interpretation, cell: Cell) -> Lemma:
    """The shift lemma for MPC (5)'s horizon constraints under maximal braking (telescoping as the fallback)."""
    lem = Lemma("braking", False, "")
    box = C.speed_box()
    plan0 = C.braking_plan(protocol, rule_key, 1)[0]
    s0, adv0 = C.leader_prediction(protocol, rule_key, interp, 1)[0]
    sK, advK = _prediction_k(protocol, rule_key, interp)
    uK = _plan_k(protocol, rule_key)
    # regression checks against the claims built for N = 4
    ref = C.leader_prediction(protocol, rule_key, interp, 4)
    refplan = C.braking_plan(protocol, rule_key, 4)
    for k in range(4):
        if not (_equal(ref[k][0], xrep(sK, {KR: k})) and _equal(ref[k][1], xrep(advK, {KR: k}))
                and _equal(refplan[k], xrep(uK, {KR: k}))):
            lem.reason = f"the slot-K terms do not match the claims' slot {k} (regression check failed)"
            return lem
    lem.checks.append("slot-K plan and prediction equal claims.braking_plan / claims.leader_prediction for k < 4")
    T = {v: plan0, vL: s0, gap: gap + (adv0 - plan0) * h}
    hm = C.horizon_margins(protocol, rule_key, interp, 4)
    comp = hm["k=0"]
    composed_ok = True
    for k in range(1, 4):
        comp = xrep(comp, T)
        composed_ok = composed_ok and _equal(hm[f"k={k}"], comp)
    ok1, p1 = _identity("plan shift: u_{K+1}(v) = u_K(u_0(v))", xrep(uK, {KR: KR + 1}), xrep(uK, {v: plan0}),
                        (v, KR), box[:2], cell)
    ok2, p2 = _identity("prediction shift: s_{K+1}(vL) = s_K(s_0(vL))", xrep(sK, {KR: KR + 1}),
                        xrep(sK, {vL: s0}), (vL, KR), box[2:], cell)
    ok3, p3 = _identity("prediction shift: adv_{K+1}(vL) = adv_K(s_0(vL))", xrep(advK, {KR: KR + 1}),
                        xrep(advK, {vL: s0}), (vL, KR), box[2:], cell)
    shift_ok = ok1 and ok2 and ok3
    if shift_ok and not composed_ok:
        lem.reason = "the shift identities hold but margin_k != margin_0 o T^k for the claims built for N = 4 " \
                     "(regression check failed: the claims' structure changed)"
        return lem
    if shift_ok:
        lem.checks.append("margin_k = margin_0 o T^k for the claims built for N = 4 (k < 4, at random exact points)")
        ok4, p4 = _nonneg("T maps the speed box into itself", {"u_0 >= 0": plan0, "u_0 <= v_max": v_max - plan0,
                                                               "s_0 >= 0": s0, "s_0 <= v_max": v_max - s0},
                          (v, vL), box, cell)
        lem.steps = [("plan shift", p1), ("prediction speed shift", p2), ("prediction advance shift", p3),
                     ("T maps the speed box into itself", p4)]
        if ok4:
            lem.proved = True
            lem.reason = ("shift lemma: margin_k = margin_0 o T^k and T maps the hypothesis set into itself, so the "
                          "claim holds for every N iff it holds for N = 1")
            return lem
        why = f"T does not keep the speed box ({p4.reason})"
    else:
        bad = [n for n, ok in (("plan", ok1), ("speed", ok2), ("advance", ok3)) if not ok]
        why = f"the shift identities fail ({', '.join(bad)})"
    # telescoping: Delta(K) = h (adv_K - u_K) - D(u_K, s_K) + D(u_{K-1}, s_{K-1}) >= 0 for K >= 1
    def D(p: sp.Expr, l: sp.Expr) -> sp.Expr:
        return C.initial_distance(protocol, rule_key, interp, speed=p, lead_speed=l)
    Kp = KR + 1  # K >= 0 stands for the slot K + 1 >= 1
    delta = (h * (xrep(advK, {KR: Kp}) - xrep(uK, {KR: Kp})) - D(xrep(uK, {KR: Kp}), xrep(sK, {KR: Kp}))
             + D(uK, sK))
    for k in range(1, 4):
        if not _equal(hm[f"k={k}"] - hm[f"k={k - 1}"], xrep(delta, {KR: k - 1})):
            lem.reason = f"{why}; the telescoping difference does not match the claims' slot {k} (regression check)"
            return lem
    ok5, p5 = _nonneg("telescoping: margin_{K+1} - margin_K >= 0", {"Delta": delta}, (v, vL, KR),
                      [*box, Bound(KR, "K >= 0")], cell)
    lem.steps = [("telescoping difference >= 0 for every slot K + 1 >= 1", p5)]
    if ok5:
        lem.proved = True
        lem.reason = (f"{why}, but the telescoping lemma holds: every margin_{{k+1}} - margin_k >= 0, so every "
                      "margin is >= margin_0, and the claim holds for every N iff it holds for N = 1")
        return lem
    lem.reason = f"{why}; the telescoping difference is not proved >= 0 ({p5.reason})"
    return lem


def static_lemma(protocol: Protocol, rule_key: str, interp: Interpretation, cell: Cell) -> Lemma:
    """The shift lemma for MPC (15)'s constraint w.r.t. c^l under maximal braking (no leader prediction).

    margin_k(v, gap) = gap - h (u_0 + ... + u_k) - d_s(u_k) equals margin_0(T^k (v, gap)) with T(v, gap) =
    (u_0, gap - u_0 h) (plan shift). margin_0(x) >= 0 says T x lies in S' = {v in [0, v_max], gap >= d_s(v)}.
    The claim's hypothesis (condition (ii)) need not be S', so the lemma also proves margin_0 >= 0 on S' (S' is
    T-invariant): then the N = 1 claim puts T S into S', and every later slot stays in S'."""
    from ...claims import lane_change as LC
    lem = Lemma("static", False, "")
    box = C.speed_box()[:2]
    plan0 = C.braking_plan(protocol, rule_key, 1)[0]
    uK = _plan_k(protocol, rule_key)
    refplan = C.braking_plan(protocol, rule_key, 4)
    for k in range(4):
        if not _equal(refplan[k], xrep(uK, {KR: k})):
            lem.reason = f"the slot-K plan does not match claims.braking_plan at slot {k}"
            return lem
    lem.checks.append("slot-K plan equals claims.braking_plan for k < 4")
    hm = LC.cl_margins(protocol, interp, 4, refplan)
    T = {v: plan0, gap: gap - plan0 * h}
    comp = hm["k=0"]
    for k in range(1, 4):
        comp = xrep(comp, T)
        if not _equal(hm[f"k={k}"], comp):
            lem.reason = (f"margin_{k} != margin_0 o T^{k} for the c^l margins built for N = 4 (regression check "
                          "failed: the claims' structure changed)")
            return lem
    lem.checks.append("margin_k = margin_0 o T^k for the c^l margins built for N = 4 (k < 4, at random exact points)")
    ok1, p1 = _identity("plan shift: u_{K+1}(v) = u_K(u_0(v))", xrep(uK, {KR: KR + 1}), xrep(uK, {v: plan0}),
                        (v, KR), box, cell)
    ok2, p2 = _nonneg("T maps the speed range into itself", {"u_0 >= 0": plan0, "u_0 <= v_max": v_max - plan0},
                      (v,), box, cell)
    ds_v = LC.ds_lane(protocol, interp, v)
    inv = Claim("static-shift-invariant", "gap >= d_s(v) implies margin_0 >= 0 (S' is T-invariant)", (v, gap),
                (*box, Bound(gap - ds_v, "gap >= d_s(v)")), {"k=0": hm["k=0"]}, gap_hypothesis=ds_v)
    p3 = prove_part(inv, False, cell)
    ok3 = p3.proved
    lem.steps = [("plan shift", p1), ("T maps [0, v_max] into itself", p2),
                 ("S' = {gap >= d_s(v)} is T-invariant", p3)]
    if ok1 and ok2 and ok3:
        lem.proved = True
        lem.reason = ("shift lemma: margin_k(v, gap) = margin_0(T^k (v, gap)) with T(v, gap) = (u_0, gap - u_0 h); "
                      "margin_0 >= 0 on the hypothesis set puts T x into S' = {gap >= d_s(v)}, and S' is "
                      "T-invariant (proved), so the claim holds for every N iff it holds for N = 1")
    else:
        failed = [p.reason for ok, p in ((ok1, p1), (ok2, p2), (ok3, p3)) if not ok]
        lem.reason = "the shift lemma is not proved: " + "; ".join(failed)
    return lem


def prediction_lemma(protocol: Protocol, rule_key: str, leader_brake: str, interp: Interpretation,
                     cell: Cell) -> Lemma:
    """Telescoping for the prediction soundness: slot K's real minus predicted travel is >= 0 for every K >= 1."""
    lem = Lemma("prediction", False, "")
    aL = SYM[leader_brake]
    _, advK = _prediction_k(protocol, rule_key, interp)
    realK = sp.Max(0, vL + (KR + 1) * aL * h)
    ref = C.prediction_soundness(protocol, rule_key, interp, 4, leader_brake=leader_brake)
    prev = sp.Integer(0)
    for k in range(4):
        if not _equal(ref.margins[f"k={k}"] - prev, h * xrep(realK - advK, {KR: k})):
            lem.reason = f"the slot-K travel difference does not match the claim's slot {k} (regression check)"
            return lem
        prev = ref.margins[f"k={k}"]
    lem.checks.append("slot-K travel difference equals the claim's margin differences for k < 4")
    delta = h * xrep(realK - advK, {KR: KR + 1})
    ok, pr = _nonneg("telescoping: slot K + 1 >= 1 adds a non-negative difference", {"Delta": delta}, (vL, KR),
                     [Bound(vL, "vL >= 0"), Bound(v_max - vL, "vL <= v_max"), Bound(KR, "K >= 0")], cell)
    lem.steps = [("telescoping difference >= 0 for every slot K + 1 >= 1", pr)]
    lem.proved = ok
    lem.reason = ("telescoping lemma: every margin_{k+1} - margin_k >= 0, so the claim holds for every N iff it holds "
                  "for N = 1" if ok else f"the telescoping difference is not proved >= 0 ({pr.reason})")
    return lem
