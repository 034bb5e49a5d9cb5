"""Obligations decided by a dedicated exact argument rather than one generic Claim.

* ``thm1.recursive-feasibility``: proved by lemmas (``claims.recursive``: the shift identities, D non-increasing
  in the leader speed, the prediction shift, the last constraint, each decided exactly); otherwise the
  extremality lemma (every MPC (5) margin is non-increasing
  in every planned speed because the distance is non-decreasing in the own speed, decided
  exactly) reduces feasibility to feasibility of the maximal-braking plan; a counterexample is a
  concrete chain (state feasible at t via an exhibited plan, a feasible first move, an admissible
  leader speed, and maximal braking failing at t+h), searched over exact rational states with the
  worst (smallest feasible) gap, and replayed.
* ``thm*.fallback-*`` (``fallback``) and ``lane.safety`` (``lane``): dispatched to their modules.
* ``lemma2.condition``: the sign of the printed time bound and the dimensions of eq. (16).
* ``fig4.*`` / ``fig5.initial-condition``: finite exact checks of the rule table at the
  simulation starts of Section IV.
"""

from __future__ import annotations

import itertools
from fractions import Fraction
from typing import Any

import sympy as sp

from .. import claims as C
from ..claims import recursive as CR
from ..dims import dimension
from ..errors import DimensionError
from ..interpretations import Interpretation
from ..params import Params, fstr
from ..protocol import Protocol
from ..verdict import ObligationResult, Verdict
from ..vocabulary import SYM
from . import replay as R
from .decide import decide
from .memo import cached, substituted, xreplace
from .obligations import PREDICTION, Spec, monotone_claim
from .parts import _decide_cached


def deps(spec: Spec, protocol: Protocol) -> tuple[str, ...]:
    from . import fallback, lane

    if spec.id in fallback.SUBJECTS:
        return fallback.deps(spec.id, protocol)
    if spec.id == "lane.safety":
        return lane.deps(protocol)
    if spec.id == "thm1.recursive-feasibility":
        return tuple(d for d in ("d0.sign", "d0.initial", *protocol.prediction_dependencies()) if d != "lead.accel")
    if spec.id == "lemma2.condition":
        return ("lemma2.sign", "lemma2.cos", "lane.a")
    return spec.deps


def reading_fingerprint(spec: Spec, protocol: Protocol, params: Params, interp: Interpretation) -> Any:
    """What the decision of a dedicated obligation reads from the protocol under *interp* (the rule distances as
    initial condition and in MPC (5), the leader prediction, the fallback move, the lane's pair types), with the
    parameters substituted; None when the obligation has no such fingerprint."""
    from ..claims import lane as CL
    from . import fallback

    if spec.id in fallback.SUBJECTS:
        from ..claims import fallback as CF

        rk0 = fallback.SUBJECTS[spec.id][0]
        keys = [rk0]
        extra: tuple[Any, ...] = (xreplace(CF.fallback_speed(protocol, rk0, interp), params.subs("iv")),)
    elif spec.id == "lane.safety":
        types = CL.pair_types(protocol, interp)
        keys = sorted({k for t in types for k in (t.rule, t.leader_rule)})
        extra = (tuple(sorted((t.rule, t.leader_rule) for t in types)),)
    else:
        return None
    out = []
    for rk in keys:
        subs = params.subs(C.rule_class(rk))
        pred = C.leader_prediction(protocol, rk, interp, params.horizon)
        out.append((rk, xreplace(C.initial_distance(protocol, rk, interp), subs),
                    xreplace(C.constraint_distance(protocol, rk, interp), subs),
                    tuple((xreplace(s_, subs), xreplace(a_, subs)) for s_, a_ in pred)))
    return (tuple(out), extra)


def effective_deps(spec: Spec, protocol: Protocol, params: Params) -> tuple[str, ...]:
    """``deps``, without the ambiguities none of whose readings changes what the decision reads
    (``reading_fingerprint``): a reading that gives the identical problem is not decided twice."""
    from ..interpretations import AMBIGUITIES

    declared = deps(spec, protocol)
    base = reading_fingerprint(spec, protocol, params, Interpretation())
    if base is None:
        return declared
    keep = []
    for a in declared:
        for opt in AMBIGUITIES[a].options:
            if opt != AMBIGUITIES[a].default and \
                    reading_fingerprint(spec, protocol, params, Interpretation({a: opt})) != base:
                keep.append(a)
                break
    return tuple(keep)


def run(spec: Spec, protocol: Protocol, params: Params, interp: Interpretation) -> ObligationResult:
    import functools

    from . import fallback, lane

    fns: dict[str, Any] = {"thm1.recursive-feasibility": _recursive, "lemma2.condition": _lemma2,
                           "fig4.initial-condition": _fig4_start, "fig4.platoon-spacing": _fig4_platoon,
                           "fig5.initial-condition": _fig5, "lane.safety": lane.run}
    for oid in fallback.SUBJECTS:
        fns[oid] = functools.partial(fallback.run, oid)
    fn = fns.get(spec.id) or spec.custom  # custom: prove/statements.py
    assert fn is not None, f"obligation {spec.id} has neither parts nor a dedicated decision"
    out: Any = fn(protocol, params, interp)
    verdict, reason, evidence, cx, dims = out
    if cx is not None:
        cx = {**cx, "params": params.to_dict()}
    return ObligationResult(spec.id, spec.claim, interp.to_dict(), verdict, reason, evidence, cx, dims, "prove")


# -- recursive feasibility ---------------------------------------------------------------------------

def _grid(vmax: Fraction, a: Fraction, h: Fraction, breakpoints: list[Fraction] | None = None) -> list[Fraction]:
    """Exact speeds to search [m/s]: rest, the clipping breakpoint of a braking slot, cruise speeds and, for the
    leader, the *breakpoints* of the protocol's own prediction (``claims.single_lane.prediction_breakpoints``)."""
    pts = [Fraction(0), -a * h / 2, Fraction(5), vmax, *(breakpoints or [])]
    return sorted({p for p in pts if 0 <= p <= vmax})


def _recursive(protocol: Protocol, params: Params, interp: Interpretation) -> tuple[Any, ...]:
    """Proof by lemmas (see ``_recursive_lemmas``); else a concrete chain (exact search); else unknown."""
    rk = "single.iv.follower-iv"
    mono = decide(substituted(monotone_claim(protocol, rk, interp), params.subs("iv")))
    lemmas, witnesses = _recursive_lemmas(protocol, params, interp, rk)
    evidence: dict[str, Any] = {"extremality_lemma": mono.summary(), "lemmas": lemmas,
                                "method": "lemmas: the extremality lemma, the shift identities (symbolic), "
                                          "D non-increasing in the leader speed, the prediction shift and the last "
                                          "constraint, each decided exactly; otherwise an exact search over "
                                          "rational states with the smallest feasible gap"}
    if mono.status == "proved" and all(lm["status"] == "proved" for lm in lemmas):
        return (Verdict.PROVED, "feasible at t means (extremality lemma, proved) the plan (u, then maximal braking) "
                "meets all N constraints; for j < N-1, constraint j at t+h minus constraint j+1 at t is (identity, "
                "symbolic in the parameters) a sum of prediction-shift terms and D(p, speed_{j+1}(vL)) - "
                "D(p, speed_j(w)), all >= 0 (proved); constraint N-1 at t+h follows from constraint N-1 at t "
                "(last-constraint lemma, proved): so maximal braking from u is feasible at t+h", evidence, None, True)
    failed = [lm for lm in lemmas if lm["status"] != "proved"]
    found = _recursive_search(protocol, params, interp, rk, mono, evidence, witnesses)
    if found is not None:
        return found
    why = ("the extremality lemma is not proved" if mono.status != "proved" else
           "; ".join(f"{lm['lemma']}: {lm['status']} ({lm['reason'][:160]})" for lm in failed))
    return (Verdict.UNKNOWN, f"not proved ({why}) and no counterexample among {evidence.get('states_checked', 0)} "
            "exact states (worst gap)", evidence, None, True)


def _recursive_lemmas(protocol: Protocol, params: Params, interp: Interpretation,
                      rk: str) -> tuple[list[dict[str, Any]], list[dict[str, Fraction]]]:
    """The lemmas of the proof, each decided exactly, and the points where a lemma fails."""
    N, subs = params.horizon, params.subs("iv")
    out: list[dict[str, Any]] = []
    witnesses: list[dict[str, Fraction]] = []
    residuals = cached(CR.feasibility_shift_identities, protocol, rk, interp, N)
    bad = [j for j, r in enumerate(residuals) if r != 0]
    out.append({"lemma": "shift identities", "status": "proved" if not bad else "unknown",
                "reason": ("constraint j at t+h minus constraint j+1 at t (j = N-1: minus the predicted gap after "
                           "N slots) equals the bounded sum, for every plan and all parameters (sympy expand: 0)")
                if not bad else f"residual not 0 for j in {bad}"})
    for name, claim in (
            ("leader-speed monotonicity", cached(CR.leader_speed_monotone, protocol, rk, interp)),
            ("prediction shift", cached(CR.prediction_shift, protocol, rk, interp, N, leader_brake="a_i")),
            ("last constraint", cached(CR.last_constraint_step, protocol, rk, interp, N, leader_brake="a_i"))):
        dec = _decide_cached(substituted(claim, subs), False)
        reason = dec.reason or (f"margin {dec.margin_label} = {fstr(dec.margin_value)} at "
                                + ", ".join(f"{k}={fstr(x)}" for k, x in (dec.point or {}).items())
                                if dec.margin_value is not None else dec.status)
        out.append({"lemma": name, "status": dec.status, "reason": reason, "statement": claim.statement,
                    "point": None if dec.point is None else {k: fstr(x) for k, x in dec.point.items()},
                    "margin": dec.margin_label})
        if dec.point is not None:
            witnesses.append(dict(dec.point))
        if dec.status != "proved":
            break  # the proof fails here; the search below looks for a counterexample
    return out, witnesses


def _recursive_search(protocol: Protocol, params: Params, interp: Interpretation, rk: str, mono: Any,
                      evidence: dict[str, Any], witnesses: list[dict[str, Fraction]]) -> tuple[Any, ...] | None:
    """A concrete chain: MPC (5) feasible at t (plan exhibited), a feasible first move, an admissible leader
    speed, and maximal braking failing at t+h -- searched over exact rational states with the worst
    (smallest feasible) gap, replayed; the speeds of failing lemmas' witnesses are searched first."""
    a = params.a_i
    h, N, vc = params.h, params.horizon, params.iv
    subs = params.subs("iv")
    names = ["v", "vL", "gap"]
    vmax = vc.v_max
    plan_syms = [sp.Symbol(f"p{k}", real=True) for k in range(N)]
    hm = cached(C.horizon_margins, protocol, rk, interp, N, plan=plan_syms)
    # the parameters substituted first (smaller trees to evaluate; exact, so the same values)
    hm_sub = [xreplace(m, subs) for m in hm.values()]
    bf = cached(C.braking_feasible, protocol, rk, interp, N)
    bf_sub = [xreplace(m, subs) for m in bf.margins.values()]
    hm_all = _evaluator(hm_sub, [*names, *map(str, plan_syms)])
    bf_all = _evaluator(bf_sub, names)
    checked = 0
    pairs: list[tuple[Fraction, Fraction, list[Fraction] | None, list[Fraction] | None]] = []
    for wt in witnesses:
        if "vL" in wt and "w" in wt:
            for uu in ([wt["u"]] if "u" in wt else [Fraction(0), -a * h / 2, -a * h, Fraction(1), Fraction(5), vmax]):
                pairs.append((uu, wt["vL"], [uu], [wt["w"]]))  # v = u: the move u is admissible after v
    bps = [Fraction(int(r.p), int(r.q)) for r in C.single_lane.prediction_breakpoints(protocol, rk, interp, N, subs)]
    pairs += [(vv, vl, None, None) for vv, vl in itertools.product(_grid(vmax, a, h), _grid(vmax, a, h, bps))]
    for vv, vl, us, ws in pairs:
        own = R.speed_bounds(vv, a, vc.a_max, vmax, h)
        lead = R.speed_bounds(vl, a, vc.a_max, vmax, h)
        for uu, ww in itertools.product(us or sorted({own.lower, own.upper}), ws or sorted({lead.lower, lead.upper})):
            plan = [uu, *R.braking_speeds(uu, a, params, "iv", N - 1)]
            # smallest gap with the plan (u, then maximal braking) feasible at t (claims' margins)
            lows = [-x for x in hm_all(vv, vl, 0, *plan)]
            g = max(lows)
            checked += 1
            g1 = g + (ww - uu) * h
            if min(bf_all(uu, ww, g1)) >= 0:  # claims' margins: braking feasible at t+h
                continue
            nxt = R.horizon(protocol, interp, params, rk, uu, ww, g1)  # independent replay
            if not nxt.violated:
                continue
            now = R.horizon(protocol, interp, params, rk, vv, vl, g, first=uu)
            if now.margin < 0 or not (own.lower <= uu <= own.upper and lead.lower <= ww <= lead.upper):
                continue
            cx = {"state": {"v": fstr(vv), "vL": fstr(vl), "gap": fstr(g)},
                  "actions": {"first_move_u": fstr(uu), "leader_w": fstr(ww),
                              "plan_at_t": [fstr(x) for x in plan]},
                  "margin_label": nxt.detail, "margin": fstr(nxt.margin),
                  "replay": {"t": now.to_dict(), "t+h": nxt.to_dict()}, "replayed": True}
            evidence["states_checked"] = checked
            if mono.status != "proved":
                return (Verdict.UNKNOWN, "maximal braking fails at t+h, but the extremality lemma is not proved "
                        f"({mono.reason}), so another plan may be feasible", evidence, None, True)
            return (Verdict.REFUTED, "MPC (5) is feasible at t (plan exhibited, smallest horizon margin "
                    f"{fstr(now.margin)}) but at t+h maximal braking violates a constraint by {fstr(nxt.margin)} m, "
                    "so by the extremality lemma no plan is feasible", evidence, cx, True)
    evidence["states_checked"] = checked
    return None


def _evaluator(exprs: list[sp.Expr], names: list[str]) -> Any:
    """Exact values of all *exprs* at a point (one shared program; ``exact_function`` where it does not apply)."""
    from ..compile import exact_function
    from ..exacteval import Batch

    batch = Batch.compile(exprs, names)
    if batch is not None:
        return batch.values
    fns = [exact_function(e, names) for e in exprs]
    return lambda *args: [Fraction(f(*args)) for f in fns]  # type: ignore[arg-type]


# -- Lemma 2 -----------------------------------------------------------------------------------------

def _lemma2(protocol: Protocol, params: Params, interp: Interpretation) -> tuple[Any, ...]:
    v, W = SYM["v"], SYM["W"]
    lem = C.lane_change.lemma2(protocol, interp)
    ds, cond16, T = lem.ds, lem.eq16, lem.T
    problems = []
    for label, e in (("eq. (16)", cond16), ("d_s > 3 W/sqrt(2)", ds - 3 * W / sp.sqrt(2)), ("T bound", T)):
        try:
            dimension(e, field=label)
        except DimensionError as exc:
            problems.append(f"{label}: {exc.message}")
    subs = params.subs("iv")
    evidence: dict[str, Any] = {"eq16": sp.sstr(cond16), "T": sp.sstr(T), "dimension_problems": problems}
    # T is positive iff v > 0 (a < 0): is v = 0 excluded by the condition d_s > 3 W/sqrt 2?
    ds0 = ds.xreplace({v: 0}).xreplace(subs)
    thr2 = (3 * W) ** 2 / 2
    excl0 = bool(ds0 < 0 or ds0 ** 2 <= thr2.xreplace(subs))  # exact rational comparison
    vmax = params.iv.v_max
    Tval = T.xreplace(subs).xreplace({v: sp.Rational(vmax.numerator, vmax.denominator)})
    dsv = ds.xreplace(subs).xreplace({v: sp.Rational(vmax.numerator, vmax.denominator)})
    cond_a = bool(dsv > 0 and dsv ** 2 > thr2.xreplace(subs))
    c16 = cond16.xreplace(subs).xreplace({v: sp.Rational(vmax.numerator, vmax.denominator)})
    c16_true = bool(sp.N(c16, 50) > 0) if not problems else None
    evidence.update({"v=0 excluded by the condition": excl0, "T(v_max)": sp.sstr(Tval),
                     "condition at v_max": {"d_s > 3W/sqrt2": cond_a, "eq16 (50 digits)": c16_true}})
    dims = not problems
    if interp.get("lemma2.sign") == "literal":
        if cond_a and (c16_true or c16_true is None) and Tval < 0:
            cx = {"state": {"v": fstr(vmax)}, "margin_label": "T = v/a_min", "margin": sp.sstr(Tval),
                  "replay": {"T": sp.sstr(Tval), "condition d_s > 3W/sqrt2": cond_a, "eq16": c16_true},
                  "replayed": True}
            return (Verdict.REFUTED, f"at v = v_max the condition holds but the bound v/a_min = {Tval} s is negative",
                    evidence, cx, dims)
    else:
        if not excl0:
            return (Verdict.UNKNOWN, "v = 0 is not excluded by the condition; T = 0 there", evidence, None, dims)
        if problems:  # the claim includes "eq. (16) is dimensionally consistent": a unit error refutes it
            cx = {"state": {}, "margin_label": "dimensions of eq. (16)", "margin": None,
                  "replay": {"dimension_problems": problems}, "replayed": True}
            return (Verdict.REFUTED, "-v/a_min > 0 whenever the condition holds (v = 0 is excluded exactly), but "
                    "eq. (16) is dimensionally inconsistent under this reading (exact dimensional analysis): "
                    + "; ".join(problems), evidence, cx, dims)
        return (Verdict.PROVED, "the condition excludes v = 0 (exact: d_s(0)^2 <= 9 W^2/2), so -v/a_min > 0; "
                "eq. (16) is dimensionally consistent. That -v/a_min bounds T_min from above relies on ref. [3] and "
                "is not decided", evidence, None, dims)
    return (Verdict.UNKNOWN, "no state found where the condition holds", evidence, None, dims)


# -- Section IV starts ---------------------------------------------------------------------------------

def _pair_checks(protocol: Protocol, params: Params, interp: Interpretation, speed: Fraction, spacing: Fraction,
                 keys: list[tuple[str, str]]) -> tuple[Any, ...]:
    rows = []
    worst: tuple[Fraction, str] | None = None
    for label, rk in keys:
        d = R.rule_distance(protocol, interp, params, rk, speed, speed)
        m = spacing - d
        rows.append({"pair": label, "rule": rk, "distance": fstr(d), "spacing": fstr(spacing), "margin": fstr(m)})
        if worst is None or m < worst[0]:
            worst = (m, label)
    assert worst is not None
    ev = {"speed": fstr(speed), "checks": rows}
    if worst[0] < 0:
        cx = {"state": {"v": fstr(speed), "vL": fstr(speed), "gap": fstr(spacing)}, "margin_label": worst[1],
              "margin": fstr(worst[0]), "replay": rows, "replayed": True}
        return (Verdict.REFUTED, f"{worst[1]}: spacing {spacing} m is below the required distance by "
                f"{fstr(-worst[0])} m", ev, cx, True)
    return (Verdict.PROVED, f"every pair satisfies its rule (smallest margin {fstr(worst[0])} m, {worst[1]})", ev,
            None, True)


def _single_keys(protocol: Protocol, interp: Interpretation) -> list[tuple[str, str]]:
    plat = protocol.rule_key("single", "iv", "iv", "iv", interp, platoon_with_hv_behind=True)
    return [("IV behind a vehicle, followed by an IV", "single.iv.follower-iv"),
            ("IV followed by an HV (Theorem 2 (ii))", "single.iv.follower-hv"),
            ("HV behind a vehicle (HV rule)", "single.hv"),
            ("platoon member of a platoon followed by an HV", plat)]


def _fig4_start(protocol: Protocol, params: Params, interp: Interpretation) -> tuple[Any, ...]:
    keys = _single_keys(protocol, interp)
    # Theorem 2 (i)/(ii) follower side: x - x^Follow >= D0_s(vF, v, a_h) is the HV rule row
    return _pair_checks(protocol, params, interp, Fraction(5), Fraction(5), keys)


def _fig4_platoon(protocol: Protocol, params: Params, interp: Interpretation) -> tuple[Any, ...]:
    keys = [("platoon member followed by an IV", "single.iv.follower-iv"),
            ("platoon tail followed by an HV (Theorem 2 (ii))", "single.iv.follower-hv"),
            ("platoon member of a platoon followed by an HV",
             protocol.rule_key("single", "iv", "iv", "iv", interp, platoon_with_hv_behind=True))]
    return _pair_checks(protocol, params, interp, Fraction(5), Fraction(5, 2), keys)


def _fig5(protocol: Protocol, params: Params, interp: Interpretation) -> tuple[Any, ...]:
    keys = [("IV following an IV", "multi.iv.leader-iv"), ("IV following an HV", "multi.iv.leader-hv"),
            ("HV in state free/wait following any vehicle", "multi.hv")]
    return _pair_checks(protocol, params, interp, Fraction(10), Fraction(17), keys)


__all__ = ["PREDICTION", "deps", "run"]
