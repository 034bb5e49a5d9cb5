"""The obligations without one generic claim (``prove/special.py``), for symbolic parameters.

* ``fig4.*`` / ``fig5.initial-condition``: Section IV's simulation starts are claims about concrete
  numbers (speeds 5 or 10 m/s, spacings 5, 2.5 or 17 m, and the simulation's parameters). With the
  speeds and spacings fixed and the parameters symbolic, each claim is a finite conjunction of
  inequalities in the parameters (spacing >= the rule's distance at those speeds). That conjunction
  *is* the claim, so "holds exactly when" it holds is exact by construction; each conjunct is reported
  proved for all parameters, refuted for all (certificates of its sign), or as a condition, and the
  refuted cells are replayed with the per-set check at sampled parameter sets. This restates the
  claim for other parameters; it does not generalise Section IV.
* ``lemma2.condition``: under the ``arc`` reading of eq. (16) the condition reduces to
  d_s(v) > 3 W / sqrt 2 (eq. (16) then holds by cos x <= 1 - x^2/2 + x^4/24 with x = 3 W / d_s < sqrt 2),
  so the claim is decided exactly by comparing d_s(0) (``magnitude``: is v = 0 excluded?) or
  d_s(v_max) (``literal``: is the condition satisfiable at all?) with 3 W / sqrt 2. Under the
  ``literal`` reading the argument of cos is d_s / h, a speed: eq. (16) is transcendental in v and
  dimensionally inconsistent, and the claim stays ``unknown``.
* ``thm1.recursive-feasibility``: see ``recursive``: proved where the step without the hypothesis and
  braking feasibility for every N are proved; otherwise unknown (a refuting chain needs a family in N).
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import sympy as sp

from ... import ball
from ...interpretations import Interpretation
from ...params import Params, fstr
from ...protocol import Protocol
from ...verdict import ObligationResult, Verdict
from ...vocabulary import SYM
from .. import replay as R
from .. import special as PS
from ..obligations import Spec
from . import conditions as CO
from .decision import Settings
from .polys import Cond, pretty
from .space import LANE, WHOLE, Cell, sample

v = SYM["v"]


def run(spec: Spec, protocol: Protocol, interp: Interpretation, st: Settings) -> ObligationResult:
    fn = {"fig4.initial-condition": _fig4_start, "fig4.platoon-spacing": _fig4_platoon,
          "fig5.initial-condition": _fig5, "lemma2.condition": _lemma2,
          "thm1.recursive-feasibility": _recursive}.get(spec.id)
    if fn is None:  # a dedicated per-set decision (prove/special.py) without a symbolic counterpart yet
        return ObligationResult(spec.id, spec.claim, interp.to_dict(), Verdict.UNKNOWN,
                                "not decided for all parameters: this obligation has a dedicated per-set decision "
                                "(prove/special.py) and no symbolic one yet",
                                {"mode": "symbolic", "outcome": "unknown"}, None, None, "prove")
    outcome, verdict, reason, evidence, cx = fn(protocol, interp, st)
    evidence = {"mode": "symbolic", "outcome": outcome, **evidence}
    return ObligationResult(spec.id, spec.claim, interp.to_dict(), verdict, reason, evidence, cx, None, "prove")


# -- Section IV: conjunctions of inequalities in the parameters -------------------------------------

def _conjunction(protocol: Protocol, interp: Interpretation, st: Settings, speed: int, spacing: Fraction,
                 keys: list[tuple[str, str]], per_set: Any) -> tuple[Any, ...]:
    s = sp.Integer(speed)
    sp_ = sp.Rational(spacing.numerator, spacing.denominator)
    conjuncts = []
    for label, rk in keys:
        d = protocol.rule_distance(rk, interp, v=s, vL=s)
        conjuncts.append((label, rk, Cond(sp.expand(sp_ - d), False, f"{label}: {spacing} m >= {rk} distance at "
                                                                        f"{speed} m/s")))
    rows = []
    always, never, open_ = [], [], []
    for label, rk, c in conjuncts:
        pr = CO.prove_on(c, WHOLE)
        if pr is not None:
            always.append(c)
            rows.append({"pair": label, "rule": rk, "condition": c.text(), "status": "holds for all parameters",
                         "proof": pr.to_dict()})
            continue
        neg = CO.prove_on(c.negated(), WHOLE)
        if neg is not None:
            never.append(c)
            rows.append({"pair": label, "rule": rk, "condition": c.text(), "status": "fails for all parameters",
                         "proof": neg.to_dict()})
            continue
        open_.append(c)
        rows.append({"pair": label, "rule": rk, "condition": pretty(c), "status": "a condition on the parameters"})
    note = ("Section IV is a claim about concrete numbers: the speeds and spacings are fixed as in the paper and "
            "only the parameters are symbolic; the claim is the conjunction of the rows below, so the outcome "
            "restates it for every parameter set (it does not generalise the simulation).")
    ev: dict[str, Any] = {"note": note, "conjuncts": rows}
    # replays of the per-set check where the conjunction fails
    fail_cells = [WHOLE] if never else [WHOLE.with_(c.negated()) for c in open_]
    replays = []
    for cell in fail_cells:
        for p in sample(cell, 3, seed=st.seed + 7, include=st.include):
            verdict, *_ = per_set(protocol, p, interp)
            replays.append({"cell": cell.label(), "params": {k: fstr(x) for k, x in p.values().items() if k != "W"},
                            "per_set_verdict": verdict.value})
    ev["replays"] = replays
    if any(r["per_set_verdict"] != "refuted" for r in replays):
        return ("unknown", Verdict.UNKNOWN, "the per-set check does not confirm a refuted cell (engine bug: report it)",
                ev, None)
    ev["details"] = [_rows_md(rows, replays, note)]
    if never:
        ev["cells"] = [{"status": "refuted", **WHOLE.to_dict()}]
    elif not open_:
        ev["cells"] = [{"status": "proved", **WHOLE.to_dict()}]
    else:
        ev["cells"] = [{"status": "proved", **Cell(tuple(open_)).to_dict()}] + [
            {"status": "refuted", **Cell((*open_[:k], c.negated())).to_dict()} for k, c in enumerate(open_)]
    if never:
        return ("family", Verdict.REFUTED, "refuted for every admissible parameter set: "
                + "; ".join(c.label for c in never) + " fails for all parameters", ev,
                {"family": {"state": {"v": str(speed), "vL": str(speed), "gap": fstr(spacing)}}, "replayed": True})
    if not open_:
        return "proved", Verdict.PROVED, "every row holds for all admissible parameters (certificates)", ev, None
    cond = " and ".join(f"({pretty(c)})" for c in open_)
    return ("condition", Verdict.REFUTED, f"holds exactly when {cond} (Section IV's speeds and spacings fixed; the "
            "claim is this conjunction); refuted (per-set check replayed) otherwise", ev, None)


def _rows_md(rows: list[dict[str, Any]], replays: list[dict[str, Any]], note: str) -> str:
    lines = [note, "", "| pair | rule | condition | status |", "|---|---|---|---|"]
    lines += [f"| {r['pair']} | {r['rule']} | `{r['condition']}` | {r['status']} |" for r in rows]
    if replays:
        lines += ["", "Per-set check at sampled parameter sets where the conjunction fails:", "",
                  "| cell | parameters | per-set verdict |", "|---|---|---|"]
        lines += [f"| {r['cell']} | {', '.join(f'{k}={x}' for k, x in r['params'].items())} | "
                  f"{r['per_set_verdict']} |" for r in replays]
    return "\n".join(lines)


def _per_set(fn: Any) -> Any:
    def run(protocol: Protocol, p: Params, interp: Interpretation) -> tuple[Any, ...]:
        return fn(protocol, p, interp)
    return run


def _fig4_start(protocol: Protocol, interp: Interpretation, st: Settings) -> tuple[Any, ...]:
    keys = PS._single_keys(protocol, interp)
    return _conjunction(protocol, interp, st, 5, Fraction(5), keys, _per_set(PS._fig4_start))


def _fig4_platoon(protocol: Protocol, interp: Interpretation, st: Settings) -> tuple[Any, ...]:
    keys = [("platoon member followed by an IV", "single.iv.follower-iv"),
            ("platoon tail followed by an HV (Theorem 2 (ii))", "single.iv.follower-hv"),
            ("platoon member of a platoon followed by an HV",
             protocol.rule_key("single", "iv", "iv", "iv", interp, platoon_with_hv_behind=True))]
    return _conjunction(protocol, interp, st, 5, Fraction(5, 2), keys, _per_set(PS._fig4_platoon))


def _fig5(protocol: Protocol, interp: Interpretation, st: Settings) -> tuple[Any, ...]:
    keys = [("IV following an IV", "multi.iv.leader-iv"), ("IV following an HV", "multi.iv.leader-hv"),
            ("HV in state free/wait following any vehicle", "multi.hv")]
    return _conjunction(protocol, interp, st, 10, Fraction(17), keys, _per_set(PS._fig5))


# -- Lemma 2 ------------------------------------------------------------------------------------------

def _lemma2(protocol: Protocol, interp: Interpretation, st: Settings) -> tuple[Any, ...]:
    W, _h = SYM["W"], SYM["h"]
    a = SYM["a_i"] if interp.get("lane.a") == "iv" else SYM["a_h"]
    ds = protocol.call("ds", interp, v=v, a=a)
    ev: dict[str, Any] = {"d_s": sp.sstr(ds)}
    if interp.get("lemma2.cos") == "literal":
        return ("unknown", Verdict.UNKNOWN, "eq. (16) read literally takes the cosine of d_s / h, a speed: it is "
                "transcendental in v (cos of a quadratic) and dimensionally inconsistent, outside the polynomial "
                "method; decided per parameter set only", ev, None)
    cell = Cell((LANE,))
    at = sp.Integer(0) if interp.get("lemma2.sign") == "magnitude" else SYM["v_max"]
    # the condition d_s(at) > 3 W / sqrt 2, squared (d_s(at) > 0): d_s(at)^2 - 9 W^2 / 2 > 0
    d_at = ds.xreplace({v: at})
    pos = CO.prove_on(Cond(d_at, True, "d_s > 0"), cell)
    cond = Cond(sp.expand(d_at ** 2 - sp.Rational(9, 2) * W ** 2), True, f"d_s({sp.sstr(at)}, a)^2 > 9 W^2 / 2")
    ev.update({"point": sp.sstr(at), "condition": cond.text(), "d_s positive there": pos is not None,
               "eq16": "with x = 3 W / d_s < sqrt 2: d_s^2 (1 - cos x) >= 9 W^2 (1/2 - x^2/24) > 9 W^2 * 5/12 > 3 W^2, "
                       "by cos x <= 1 - x^2/2 + x^4/24 (alternating Taylor series): under the arc reading eq. (16) "
                       "holds wherever d_s > 3 W / sqrt 2"})
    if pos is None:
        return "unknown", Verdict.UNKNOWN, "d_s is not proved positive at the decisive speed", ev, None
    always = CO.prove_on(cond, cell)
    never = CO.prove_on(cond.negated(), cell)
    replays = []
    for p in sample(cell.with_(cond), 4, seed=st.seed + 5, include=st.include) if never is None else []:
        replays.append(_lemma2_replay(protocol, interp, p, at))
    ev["replays"] = replays
    ev["details"] = [_lemma2_md(ev)]
    if any(not r["violated"] for r in replays):
        return "unknown", Verdict.UNKNOWN, "a replay does not confirm the refutation (engine bug: report it)", ev, None
    what = ("v = 0 satisfies the condition, and T = -v/a_min = 0 is not a positive time" if at == 0 else
            "v = v_max satisfies the condition, and T = v/a_min < 0")
    holds = ("v = 0 is excluded by the condition, so every v satisfying it is > 0 and -v/a_min > 0; eq. (16) is "
             "dimensionally consistent" if at == 0 else "no speed in [0, v_max] satisfies the condition (d_s is "
             "increasing in v), so the claim holds vacuously")
    ev["cells"] = ([{"status": "refuted", **cell.to_dict()}] if always is not None else
                   [{"status": "proved", **cell.to_dict()}] if never is not None else
                   [{"status": "proved", **cell.with_(cond.negated()).to_dict()},
                    {"status": "refuted", **cell.with_(cond).to_dict()}])
    if always is not None:
        return ("family", Verdict.REFUTED, f"refuted for every admissible parameter set: {what}", ev,
                {"family": {"state": {"v": sp.sstr(at)}}, "replayed": True})
    if never is not None:
        return "proved", Verdict.PROVED, f"proved for every admissible parameter set: {holds}", ev, None
    neg = cond.negated()
    return ("condition", Verdict.REFUTED, f"holds exactly when {pretty(neg)} ({holds}); refuted otherwise ({what}; "
            f"replayed with rigorous ball arithmetic at {len(replays)} parameter sets)", ev,
            {"family": {"state": {"v": sp.sstr(at)}, "condition": cond.text()}, "replayed": True})


def _lemma2_replay(protocol: Protocol, interp: Interpretation, p: Params, at: sp.Expr) -> dict[str, Any]:
    a = p.a_i if interp.get("lane.a") == "iv" else p.a_h
    vv = Fraction(0) if at == 0 else p.iv.v_max
    ds = R.distance(protocol, interp, p, "ds", v=vv, a=a)
    Wl = p.lane_width
    first = ds > 0 and ds * ds > Fraction(9, 2) * Wl * Wl
    x = 3 * Wl / ds if ds > 0 else None
    eq16 = None
    if x is not None:
        val = ball.Ball(ds * ds) * (1 - ball.cos(x)) - 3 * Wl * Wl
        eq16 = bool(val > 0)
    T = -vv / a if interp.get("lemma2.sign") == "magnitude" else vv / a
    return {"params": {k: fstr(y) for k, y in p.values().items()}, "v": fstr(vv), "d_s": fstr(ds),
            "d_s > 3W/sqrt2": bool(first), "eq16 (ball arithmetic)": eq16, "T": fstr(T),
            "violated": bool(first and eq16 and not T > 0)}


def _lemma2_md(ev: dict[str, Any]) -> str:
    lines = [f"d_s(v, a) = `{ev['d_s']}`; decisive speed v = `{ev['point']}`; condition `{ev['condition']}`.", "",
             f"Eq. (16): {ev['eq16']}.", ""]
    if ev.get("replays"):
        lines += ["| parameters | v | d_s | d_s > 3W/sqrt2 | eq. (16) | T | violated |",
                  "|---|---|---|---|---|---|---|"]
        lines += [f"| {', '.join(f'{k}={x}' for k, x in r['params'].items())} | {r['v']} | {r['d_s']} | "
                  f"{r['d_s > 3W/sqrt2']} | {r['eq16 (ball arithmetic)']} | {r['T']} | {r['violated']} |"
                  for r in ev["replays"]]
    return "\n".join(lines)


# -- Theorem 1 recursive feasibility -------------------------------------------------------------------

def _recursive(protocol: Protocol, interp: Interpretation, st: Settings) -> tuple[Any, ...]:
    from .recursive import decide
    return decide(protocol, interp, st)
