"""Obligations for statements of the paper beyond the Theorem claims (issue 15), appended to ``SPECS``.

Margins are composed in ``provesafe.claims.statements`` (and ``claims.lane_change`` for Lemma 2); the
generic obligations are decided by the exact engine like every other. Lemma 2's statements involve
sqrt 2, a cosine and d_s^2 (degree 4), outside the exact polytope method, so they carry a dedicated
decision (``Spec.custom``): exact rational arithmetic where the statement is rational, rigorous ball
arithmetic (python-flint ``arb``) for the cosine, and an answer only where every comparison is decided.

``COVERAGE`` maps every numbered statement of the paper to the obligations (and report rows) that
decide it, or says why it is not formalised.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import sympy as sp
from flint import arb, ctx, fmpq

from .. import claims as C
from ..claims import Bound, Claim
from ..claims import statements as CS
from ..interpretations import Interpretation
from ..params import Params, fstr
from ..protocol import Protocol
from ..verdict import Verdict
from ..vocabulary import SYM
from . import replay as R
from .decide import decide
from .memo import cached
from .steps import Part, Spec, _gap_invariant, _gap_step_claim, _static, _step_replay, _sub

v, vL, W = SYM["v"], SYM["vL"], SYM["W"]

FIG5_SPEED = Fraction(10)
"""Section IV: "The initial speed of the six vehicles is 10 m/s" (Fig. 5) [m/s]."""


# -- generic obligations (exact engine) ------------------------------------------------------------

def _d0_equal(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    cl = _sub(CS.equal_speed_identity(protocol, interp), params)
    floor = params.d_min - params.a_i * params.h ** 2 / 2

    def fn(sign: int) -> Callable[[dict[str, Fraction]], Fraction]:
        def run(pt: dict[str, Fraction]) -> Fraction:
            d0 = R.distance(protocol, interp, params, "D0", v=pt["v"], vL=pt["v"], a=params.a_i)
            return sign * (d0 - floor)
        return run
    out = []
    for (label, m), sign in zip(cl.margins.items(), (1, -1), strict=True):
        part = Claim(cl.id, cl.statement, cl.variables, cl.constraints, {label: m}, None, cl.source,
                     cl.depends_on, cl.notes)
        out.append(Part(label, part, "all", _static(fn(sign), label)))
    return out


def _platoon_unequal(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    cl = _sub(CS.platoon_floor(protocol, interp), params)

    def fn(pt: dict[str, Fraction]) -> Fraction:
        return (R.distance(protocol, interp, params, "D0", v=pt["v"], vL=pt["vL"], a=params.a_i)
                - (params.a_i * params.h ** 2 / 2 + params.d_min))
    return [Part("platoon bound at two speeds", cl, "all", _static(fn, "D0_s(v, vL, a_i) - (a_i h^2/2 + d_min)"))]


def _ds_stopping(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    cl = _sub(CS.ds_over_stopping(protocol, interp), params)

    def fn(pt: dict[str, Fraction]) -> Fraction:
        m = R.distance(protocol, interp, params, "ds", v=pt["v"], a=params.a_i) - pt["v"] ** 2 / (-2 * params.a_i)
        return m if m > 0 else min(m, Fraction(-1, 10 ** 30))  # strict: a zero margin is a violation
    return [Part("d_s exceeds the stopping distance", cl, "all",
                 _static(fn, "d_s(v, a_i) - v^2/(-2 a_i)"), strict=True)]


def _length(protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    if params.vehicle_length is None:
        raise ValueError("the params give no vehicle_length, so the reading safe=length is not defined for them")
    rk = "single.iv.follower-iv"
    L = CS.length_threshold(params)
    Ls = sp.Rational(L.numerator, L.denominator)
    hyp = cached(C.initial_distance, protocol, rk, interp)
    base = _sub(CS.length_base(protocol, rk, interp, Ls, hyp), params)

    def fn(pt: dict[str, Fraction]) -> Fraction:
        ok = pt["gap"] - R.rule_distance(protocol, interp, params, rk, pt["v"], pt["vL"]) >= 0 and pt["gap"] > 0
        m = pt["gap"] - L
        return (m if m != 0 else Fraction(-1, 10 ** 30)) if ok else Fraction(0)
    parts = [Part("base: initial condition implies gap > L", base, "all", _static(fn, "gap - L at the initial time"),
                  strict=True)]
    for role, with_h in (("prove", False), ("refute", True)):
        cl = _sub(_gap_step_claim(protocol, rk, interp, "a_i", Ls, True, with_h), params)
        parts.append(Part(f"step ({'from the theorem hypothesis' if with_h else 'invariant'})", cl, role,
                          _step_replay(protocol, interp, params, rk, "a_i", first_move="any", target="gap",
                                       floor=L, strict=True, hypothesis=with_h), strict=True))
    return parts


# -- Lemma 2 (dedicated exact decisions) -----------------------------------------------------------

Outcome = tuple[Verdict, str, dict[str, Any], dict[str, Any] | None, bool | None]


def _q(x: Fraction) -> sp.Rational:
    return sp.Rational(x.numerator, x.denominator)


def _frac(e: sp.Expr) -> Fraction:
    e = sp.nsimplify(e) if not e.is_Rational else e
    if not e.is_Rational:
        raise ValueError(f"not rational: {e}")
    return Fraction(int(e.p), int(e.q))


def _arb_eval(e: sp.Basic, env: dict[sp.Symbol, arb]) -> arb:
    """A rigorous enclosure (python-flint ``arb``) of *e*; symbols from *env* (balls)."""
    if e.is_Rational:
        return arb(fmpq(int(e.p), int(e.q)))
    if isinstance(e, sp.Symbol):
        return env[e]
    if e is sp.pi:
        return arb.pi()
    args = [_arb_eval(a, env) for a in e.args]
    if isinstance(e, sp.Add):
        out = args[0]
        for a in args[1:]:
            out = out + a
        return out
    if isinstance(e, sp.Mul):
        out = args[0]
        for a in args[1:]:
            out = out * a
        return out
    if isinstance(e, sp.Pow):
        ex = e.args[1]
        if ex.is_Integer:
            return args[0] ** int(ex)
        if ex == sp.Rational(1, 2):
            return args[0].sqrt()
        if ex == sp.Rational(-1, 2):
            return 1 / args[0].sqrt()
    if isinstance(e, sp.cos):
        return args[0].cos()
    if isinstance(e, sp.sin):
        return args[0].sin()
    if isinstance(e, sp.Max | sp.Min):
        out = args[0]
        for a in args[1:]:
            s, d = out + a, abs(out - a)
            out = (s + d) / 2 if isinstance(e, sp.Max) else (s - d) / 2
        return out
    raise ValueError(f"no ball evaluation of {type(e).__name__}")


def _sign(x: arb) -> int | None:
    """+1 / -1 when the ball is decided to be > 0 / < 0; None when it contains 0."""
    if x > 0:
        return 1
    if x < 0:
        return -1
    return None


@dataclass(frozen=True)
class _Lemma2:
    """Lemma 2's quantities with the parameters substituted, as expressions in v."""

    ds: sp.Expr
    sq: sp.Expr       # d_s^2 - 9 W^2/2 (> 0 with d_s >= 0 is d_s > 3 W/sqrt 2)
    eq16: sp.Expr
    rho_gap: sp.Expr  # rho - 3 W/2
    arg: sp.Expr


def _lemma2_exprs(protocol: Protocol, params: Params, interp: Interpretation) -> _Lemma2:
    cls = "hv" if C.lane_change.lane_a_name(interp) == "a_h" else "iv"
    subs = params.subs(cls)
    rho_gap, sq, ds = CS.lemma2_rho_gap(protocol, interp)
    lem = C.lane_change.lemma2(protocol, interp)
    return _Lemma2(ds.xreplace(subs), sq.xreplace(subs), lem.eq16.xreplace(subs), rho_gap.xreplace(subs),
                   lem.arg.xreplace(subs))


def _hyp_at(lem: _Lemma2, speed: Fraction, prec: int = 200) -> tuple[bool, Fraction, int | None]:
    """(d_s > 3 W/sqrt 2, d_s^2 - 9 W^2/2, sign of eq. (16)) at an exact speed; the first two exact."""
    ds = _frac(lem.ds.xreplace({v: _q(speed)}))
    sq = _frac(lem.sq.xreplace({v: _q(speed)}))
    old = ctx.prec
    ctx.prec = prec
    try:
        s16 = _sign(_arb_eval(lem.eq16, {v: arb(fmpq(speed.numerator, speed.denominator))}))
    finally:
        ctx.prec = old
    return ds >= 0 and sq > 0, sq, s16


def _ds_nonnegative(lem: _Lemma2, vmax: Fraction) -> tuple[str, Fraction | None]:
    """Exact decision of d_s(v) >= 0 on [0, v_max]: ('proved' | 'violated' | 'unknown', violating speed)."""
    cl = Claim("ds>=0", "", (v,), (Bound(v, "v >= 0"), Bound(_q(vmax) - v, "v <= v_max")), {"d_s": lem.ds})
    dec = decide(cl)
    if dec.status == "violated" and dec.point is not None:
        return "violated", dec.point["v"]
    return dec.status, None


def _ds_monotone(lem: _Lemma2, vmax: Fraction) -> str:
    cl = Claim("dds/dv>=0", "", (v,), (Bound(v, "v >= 0"), Bound(_q(vmax) - v, "v <= v_max")),
               {"d d_s/dv": sp.diff(lem.ds, v)})
    return decide(cl).status


def _vmax(params: Params, interp: Interpretation) -> Fraction:
    return params.hv.v_max if C.lane_change.lane_a_name(interp) == "a_h" else params.iv.v_max


def _rho_equivalence(protocol: Protocol, params: Params, interp: Interpretation) -> Outcome:
    lem = _lemma2_exprs(protocol, params, interp)
    vmax = _vmax(params, interp)
    Wv = _q(params.lane_width)
    identity = sp.simplify(lem.rho_gap * 3 * Wv - lem.sq)
    ev: dict[str, Any] = {"rho - 3W/2": sp.sstr(sp.expand(lem.rho_gap)), "d_s^2 - 9W^2/2": sp.sstr(sp.expand(lem.sq)),
                          "identity (rho - 3W/2) 3W - (d_s^2 - 9W^2/2)": sp.sstr(identity)}
    if identity != 0:
        return (Verdict.UNKNOWN, f"rho - 3W/2 is not (d_s^2 - 9W^2/2)/(3W) for this protocol ({sp.sstr(identity)})",
                ev, None, True)
    status, bad = _ds_nonnegative(lem, vmax)
    ev["d_s >= 0 on [0, v_max]"] = status
    if status == "proved":
        return (Verdict.PROVED, "exact: (rho - 3W/2) 3W = d_s^2 - 9W^2/2 identically, and d_s >= 0 on [0, v_max] "
                "(exact minimisation), so rho > 3W/2 iff d_s^2 > 9W^2/2 iff d_s > 3W/sqrt 2", ev, None, True)
    if status == "violated" and bad is not None:
        sq = _frac(lem.sq.xreplace({v: _q(bad)}))
        if sq > 0:
            cx = {"state": {"v": fstr(bad)}, "margin_label": "d_s(v) (negative, yet rho > 3W/2)",
                  "margin": fstr(_frac(lem.ds.xreplace({v: _q(bad)}))), "replay": {"d_s^2 - 9W^2/2": fstr(sq)},
                  "replayed": True}
            return (Verdict.REFUTED, f"at v = {fstr(bad)} d_s < 0 but d_s^2 > 9W^2/2: rho > 3W/2 while "
                    "d_s > 3W/sqrt 2 fails", ev, cx, True)
    return (Verdict.UNKNOWN, f"d_s >= 0 on [0, v_max] is {status}; the equivalence needs it", ev, None, True)


def _fig5(protocol: Protocol, params: Params, interp: Interpretation) -> Outcome:
    lem = _lemma2_exprs(protocol, params, interp)
    hyp1, sq, s16 = _hyp_at(lem, FIG5_SPEED)
    ds = _frac(lem.ds.xreplace({v: _q(FIG5_SPEED)}))
    ev = {"v": fstr(FIG5_SPEED), "lane_width": fstr(params.lane_width), "d_s": fstr(ds),
          "d_s^2 - 9W^2/2": fstr(sq), "eq16 sign": s16}
    state = {"v": fstr(FIG5_SPEED), "W": fstr(params.lane_width)}
    if not hyp1:
        cx = {"state": state, "margin_label": "d_s^2 - 9 W_l^2/2 (d_s > 3 W_l/sqrt 2 needs > 0)", "margin": fstr(sq),
              "replay": ev, "replayed": True}
        return (Verdict.REFUTED, f"at Fig. 5's speed {fstr(FIG5_SPEED)} m/s, d_s = {fstr(ds)} m (~{float(ds):.4g} m) "
                f"is not > 3 W_l/sqrt 2 = {3 * float(params.lane_width) / 2 ** 0.5:.4g} m (W_l = "
                f"{fstr(params.lane_width)} m): Lemma 2 does not apply, so it gives no T for condition (iv) there",
                ev, cx, True)
    if s16 is None:
        return Verdict.UNKNOWN, "the sign of eq. (16) at Fig. 5's speed is not decided by the ball", ev, None, True
    if s16 < 0:
        cx = {"state": state, "margin_label": "eq. (16) (needs > 0)", "margin": None, "replay": ev, "replayed": True}
        return (Verdict.REFUTED, "at Fig. 5's speed d_s > 3 W_l/sqrt 2 holds but eq. (16) fails (rigorous ball "
                "arithmetic)", ev, cx, True)
    return (Verdict.PROVED, f"at Fig. 5's speed both hypotheses hold (d_s^2 - 9W^2/2 = {fstr(sq)} > 0 exactly; "
            "eq. (16) > 0 by rigorous ball arithmetic)", ev, None, True)


def _positive_on(f: sp.Expr, lo: Fraction, hi: Fraction, skip: sp.Expr, depth: int = 40,
                 budget: int = 20000) -> tuple[str, Fraction | None]:
    """Rigorously: f(v) > 0 on [lo, hi] wherever skip(v) > 0 may hold. Bisection with ``arb`` balls;
    ('proved', None), ('violated', v) at an exact v where skip > 0 and f < 0, or ('unknown', None)."""
    stack = [(lo, hi, 0)]
    n = 0
    old = ctx.prec
    ctx.prec = 200
    try:
        while stack:
            a, b, d = stack.pop()
            n += 1
            if n > budget:
                return "unknown", None
            mid, rad = (a + b) / 2, (b - a) / 2
            ball = arb(fmpq(mid.numerator, mid.denominator), fmpq(rad.numerator, rad.denominator))
            if _sign(_arb_eval(skip, {v: ball})) == -1:
                continue
            if _sign(_arb_eval(f, {v: ball})) == 1:
                continue
            pt = arb(fmpq(mid.numerator, mid.denominator))
            if _sign(_arb_eval(skip, {v: pt})) == 1 and _sign(_arb_eval(f, {v: pt})) == -1:
                return "violated", mid
            if d >= depth:
                return "unknown", None
            stack += [(mid, b, d + 1), (a, mid, d + 1)]
    finally:
        ctx.prec = old
    return "proved", None


def _monotone(protocol: Protocol, params: Params, interp: Interpretation) -> Outcome:
    lem = _lemma2_exprs(protocol, params, interp)
    vmax = _vmax(params, interp)
    mono = _ds_monotone(lem, vmax)
    nonneg, _ = _ds_nonnegative(lem, vmax)
    ev: dict[str, Any] = {"d_s non-decreasing in v": mono, "d_s >= 0": nonneg, "eq16": sp.sstr(lem.eq16)}
    if mono != "proved" or nonneg != "proved":
        return (Verdict.UNKNOWN, "d_s is not proved non-decreasing and non-negative in v, so the first hypothesis "
                "is not known to be monotone", ev, None, True)
    # the first hypothesis holds on an up-set (v_t, v_max]; the statement is eq. (16) > 0 on all of it
    grid = [Fraction(k, 10) for k in range(int(vmax * 10) + 1)]
    at = {s: _hyp_at(lem, s) for s in grid}
    below = [s for s in grid if not at[s][0]]
    lo = max(below) if below else Fraction(0)
    first = next((s for s in grid if at[s][0] and at[s][2] == 1), None)
    ev["last speed (0.1 m/s grid) where d_s > 3W/sqrt 2 fails"] = fstr(lo)
    status, bad = _positive_on(lem.eq16, lo, vmax, lem.sq)
    ev["eq. (16) > 0 on (lo, v_max] wherever d_s > 3W/sqrt 2 may hold"] = status
    if status == "violated" and first is not None:
        status, bad = _positive_on(lem.eq16, first, vmax, lem.sq)
    if status == "violated" and bad is not None and first is not None:
        cx = {"state": {"v": fstr(first), "v2": fstr(bad)}, "margin_label": "eq. (16) at the higher speed v2",
              "margin": None, "replay": {"v": _hyp_at(lem, first)[2], "v2": _hyp_at(lem, bad)[2]},
              "replayed": True}
        return (Verdict.REFUTED, f"both hypotheses hold at v = {fstr(first)} m/s but eq. (16) fails at the higher "
                f"speed v2 = {fstr(bad)} m/s (~{float(bad):.6g}; rigorous ball arithmetic): as v grows the lemma "
                "applies and stops applying again", ev, cx, True)
    if status == "proved":
        return (Verdict.PROVED, f"d_s is non-decreasing (exact), d_s > 3W/sqrt 2 fails at v = {fstr(lo)} (exact), and "
                f"eq. (16) > 0 on [{fstr(lo)}, {fstr(vmax)}] wherever d_s > 3W/sqrt 2 may hold (rigorous ball "
                "bisection): once the lemma applies it applies at every higher speed", ev, None, True)
    return (Verdict.UNKNOWN, "the ball bisection of eq. (16) did not decide within its budget", ev, None, True)


# -- the obligations ---------------------------------------------------------------------------------

LEMMA2_DEPS = ("lemma2.cos", "lane.a", "ds.dmin")
PREDICTION: tuple[str, ...] = ("lead.index", "lead.clip", "lead.accel")  # as obligations.PREDICTION

STATEMENT_SPECS: tuple[Spec, ...] = (
    Spec("d0.equal-speeds",
         "for all v in [0, v_max]: D0_s(v, v, a^i_min) = d_min - a^i_min h^2/2 (the distance at equal speeds is "
         "independent of velocity)", "remark after eq. (6)", ("d0.sign",), _d0_equal),
    Spec("ds.exceeds-stopping-distance",
         "for all v in [0, v_max]: d_s(v, a^i_min) > v^2/(-2 a^i_min) (ref. [3]'s distance exceeds the stopping "
         "distance)", "Section II.A, remark after eq. (6)", ("ds.dmin",), _ds_stopping),
    Spec("platoon.spacing-floor-unequal",
         "for all v, vL in [0, v_max] (platoon members at unequal speeds): D0_s(v, vL, a^i_min) >= a_min h^2/2 + "
         "d_min, the printed platoon bound", "Section II.C, after Table I", ("d0.sign",), _platoon_unequal),
    Spec("thm1.no-collision-length",
         "under the reading safe=length (vehicles of the params' vehicle_length L collide when gap <= L): Theorem "
         "1's hypothesis implies gap > L, and with MPC (5) feasible at every step gap > L is invariant",
         "Theorem 1; reading safe=length", ("d0.sign", *PREDICTION), _length, assumptions=("mpc5-feasible",)),
    Spec("thm3.ds-min-gap",
         "an IV following an HV at d_s(v, a^h_min) (rule multi.iv.leader-hv) keeps gap >= d_min: the hypothesis "
         "gap >= d_s implies it, and with MPC (5) feasible at every step it is invariant",
         "Theorem 3; following protocol (i) ('safe' read as min-gap)", ("ds.dmin", *PREDICTION),
         _gap_invariant("multi.iv.leader-hv", "a_h", "min-gap"), assumptions=("mpc5-ds-feasible",)),
    Spec("lemma2.rho-equivalence",
         "for all v in [0, v_max]: the turning radius rho = d_s^2/(3 W_l) exceeds 3 W_l/2 iff d_s > 3 W_l/sqrt 2 "
         "(Lemma 2's two forms of its first hypothesis agree)", "Lemma 2", ("lane.a", "ds.dmin"), None,
         custom=_rho_equivalence),
    Spec("lemma2.monotone",
         "as v grows, Lemma 2 keeps applying: if both hypotheses (d_s > 3 W_l/sqrt 2 and eq. (16)) hold at a speed, "
         "they hold at every higher speed up to v_max", "Lemma 2, eq. (16)", LEMMA2_DEPS, None, custom=_monotone),
    Spec("lemma2.fig5-applicable",
         "at Fig. 5's speed (10 m/s) with the params' lane width W_l, Lemma 2's hypotheses hold, so its bound may "
         "give condition (iv)'s T there", "Lemma 2; Section IV (Fig. 5)", LEMMA2_DEPS, None, custom=_fig5),
)


# -- coverage: every numbered statement of the paper -------------------------------------------------

@dataclass(frozen=True)
class Statement:
    """A numbered statement of the paper, the obligations / report rows deciding it, or why none does."""

    ref: str
    text: str
    obligations: tuple[str, ...] = ()
    reason: str = ""


COVERAGE: tuple[Statement, ...] = (
    Statement("eq. (1)", "unicycle kinematics", (), "a model definition (no claim); the simulator and the exact "
              "multi-lane replay step it"),
    Statement("eq. (2)", "nearest lead vehicle", (), "a definition (no claim); the simulator applies it"),
    Statement("eqs. (3)-(4)", "speed range from the physical constraints", (), "a definition (no claim); every "
              "claim's admissible actions are built from it (claims.kinematic)"),
    Statement("eq. (5)", "MPC for IVs in a single lane, its leader prediction",
              ("thm1.braking-feasible", "thm1.recursive-feasibility", "mpc.prediction-sound", "braking-feasible",
               "prediction-sound", "certify.solver-agreement", "hunt.mpc-infeasible")),
    Statement("eq. (6) and remark", "D0_s; 'can be as small as d_min - a_min h^2/2, independent of velocity'",
              ("d0.floor", "d0.equal-speeds")),
    Statement("remark on ref. [3]", "d_s(v, a_min) > v^2/(-2 a_min)", ("ds.exceeds-stopping-distance",)),
    Statement("Theorem 1", "IVs only: safe under MPC (5) from the initial condition",
              ("thm1.braking-feasible", "thm1.invariance", "thm1.recursive-feasibility", "thm1.no-collision",
               "thm1.min-gap", "thm1.no-collision-length", "recursive-feasibility", "hunt.collision",
               "hunt.min-gap", "hunt.invariant", "thm1.fallback-no-collision", "thm1.fallback-min-gap",
               "lane.safety")),
    Statement("eq. (7)", "nearest following vehicle", (), "a definition (no claim); the simulator applies it"),
    Statement("Rule for HVs (single lane)", "HVs keep gap > D0_s(v, vL, a^h_min)",
              ("hv.rule-no-collision", "hv.rule-realisable", "hv.rule-realisable-hv-leader", "hunt.hv-rule")),
    Statement("Theorem 2", "IVs and HVs in one lane, D1_s for an IV followed by an HV",
              ("thm2.d1-invariance", "thm2.d1-invariance-moving", "thm2.d1-no-collision", "thm2.d1-min-gap",
               "thm2.iv-follower-distance", "thm2.iv-follows-hv", "thm2.fallback-no-collision",
               "thm2.fallback-min-gap", "lane.safety")),
    Statement("eq. (8)", "D1_s", ("thm2.d1-invariance", "thm2.d1-invariance-moving")),
    Statement("Table I", "objective functions (follow, join/maintain, split)", (), "objectives, not claims: every "
              "obligation quantifies over every feasible first move, so no verdict depends on J; the simulator "
              "and hunter use them"),
    Statement("Section II.C platoon bound", "d >= a_min h^2/2 + d_min", ("platoon.spacing-floor",
                                                                          "platoon.spacing-floor-unequal")),
    Statement("eqs. (9)-(14)", "safety-related sets C+_I1, C+_I2, C+_H, C-_I, C-_H, C^Yield", (),
              "definitions (no claim); the multi-lane simulator builds them (reading cstar)"),
    Statement("Rule for HVs (multi-lane)", "HV lane-change conditions (i)-(ii), following at d_s",
              ("hunt.multi-lane.hv-rule", "lanechange.hv-change", "lanechange.hv-follows-iv")),
    Statement("Protocol for IVs following (i)-(ii)", "IVs follow at D0_s (IV ahead) or d_s(v, a^h_min) (HV ahead)",
              ("thm3.iv-follows-hv-ds", "thm3.ds-min-gap", "fig5.initial-condition")),
    Statement("Theorem 3", "HVs safe w.r.t. IVs in multi-lane traffic, IVs free",
              ("thm3.ds-dominates-d0", "thm3.iv-follows-hv-ds", "thm3.ds-min-gap", "hunt.multi-lane.collision",
               "hunt.multi-lane.min-gap")),
    Statement("eq. (15)", "MPC for lane change", ("lanechange.conditions", "lanechange.cj", "lanechange.cl",
                                                  "hunt.multi-lane.mpc-infeasible")),
    Statement("Lane change protocol (i)-(iv)", "conditions for an IV to start a lane change",
              ("lanechange.conditions", "hunt.multi-lane.lane-change")),
    Statement("remark after the protocol", "'conditions (i)-(ii) are necessary for condition (iv)'", (),
              "relates conditions on different vehicles (ahead vs. behind); read on one state it has no precise "
              "meaning, so it is not formalised"),
    Statement("Lemma 1", "IVs in processing stay safe w.r.t. vehicles ahead",
              ("lanechange.conditions", "lanechange.cj", "lanechange.cl", "hunt.multi-lane.lane-change",
               "hunt.multi-lane.collision")),
    Statement("Lemma 2 / eq. (16)", "time bound of a lane change, its hypotheses, turning radius",
              ("lemma2.condition", "lemma2.rho-equivalence", "lemma2.monotone", "lemma2.fig5-applicable")),
    Statement("Theorem 4", "HVs safe w.r.t. IVs with lane changes",
              ("lanechange.conditions", "lanechange.yield", "lanechange.yield-entry", "lanechange.hv-change",
               "lanechange.hv-behind", "lanechange.hv-follows-iv", "lanechange.completion",
               "hunt.multi-lane.collision", "hunt.multi-lane.lane-change", "hunt.multi-lane.invariant")),
    Statement("multi-lane platoon join/split", "handled 'similarly to single lane'", (), "the paper gives no "
              "protocol beyond the objectives, so there is nothing to formalise"),
    Statement("Section IV, Fig. 4 set-up", "5 m/s, 5 m apart; platoons at 2.5 m",
              ("fig4.initial-condition", "fig4.platoon-spacing")),
    Statement("Section IV, Fig. 4 result", "mixed traffic outperforms HVs only at a large IV share", (),
              "a throughput measurement (float simulation in the scenarios stage), not a verdict"),
    Statement("Section IV, Fig. 5 set-up", "10 m/s, 17 m apart; lane changes", ("fig5.initial-condition",
                                                                                "lemma2.fig5-applicable")),
)
