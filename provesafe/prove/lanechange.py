"""Lemma 1 and Theorem 4 as proof obligations: every pair a lane change affects keeps its rule distance.

The claims are ``provesafe.claims.lane_pairs`` (built from the protocol's conditions and rows); this module
only wraps them into ``Part``s with their roles and an independent exact replay each (``Fraction`` stepping of
the vehicles along the lane with ``kinematics.step_1d`` / ``speed_bounds`` and the protocol's distances and
conditions evaluated exactly; the replay never evaluates the claim's margin expression). Lateral motion is
bounded soundly (``claims.lane_pairs``): a counterexample of a ``refute`` or ``all`` part moves every vehicle on a
straight slot (theta = omega = 0), which MPC (15) and the HV rule allow, so it is a trajectory of the protocol.

The obligations (``SPECS`` entries appended in ``obligations.py``):

* ``lanechange.cj`` -- c^i and c^j (condition (i), MPC (15)'s row to c^j);
* ``lanechange.cl`` -- c^i and c^l (condition (ii)), the c^l rows from slot to slot, and condition (iii) for a
  vehicle that joins C*_I2;
* ``lanechange.yield`` -- an IV yielding to a vehicle in processing keeps its yield row;
* ``lanechange.yield-entry`` -- the yield row when a vehicle enters C^Yield (an HV's light, an IV's lane change);
* ``lanechange.hv-change`` -- an HV changing lanes (the HV rule's (i)-(ii), the processing row);
* ``lanechange.hv-behind`` -- an HV behind a lane-changing IV (condition (iv));
* ``lanechange.hv-follows-iv`` -- an HV following an IV (the leader's braking under ``multi.iv-hv-behind``);
* ``lanechange.completion`` -- the rows switched by the FSM transitions.
"""

from __future__ import annotations

from collections.abc import Callable
from fractions import Fraction
from typing import Any

import sympy as sp

from ..claims import lane_change as LC
from ..claims import lane_pairs as LP
from ..claims import safety
from ..claims.single_lane import Claim, step_invariance
from ..compile import exact_function, to_fraction
from ..interpretations import Interpretation
from ..kinematics import speed_bounds, step_1d
from ..params import Params, fstr
from ..protocol import Protocol
from ..vocabulary import SYM
from . import replay as R

Replay = Callable[[dict[str, Fraction]], R.ReplayResult]


def _a(params: Params, name: str) -> Fraction:
    return params.a_i if name == "a_i" else params.a_h


def _part(name: str, claim: Claim, role: str, replay: Replay, params: Params, cls: str = "iv",
          strict: bool = False) -> Any:
    from .steps import Part, _sub
    return Part(name, _sub(claim, params, cls), role, replay, strict)


def _exact(expr: sp.Expr, params: Params, cls: str) -> Callable[..., Fraction]:
    """*expr* with the parameters substituted, as an exact evaluator of its remaining symbols (keywords)."""
    e = expr.xreplace(params.subs(cls))
    names = sorted(s.name for s in e.free_symbols)  # type: ignore[attr-defined]
    fn = exact_function(e, names)
    return lambda **kw: to_fraction(fn(*(kw[n] for n in names)))


def _condition_holds(protocol: Protocol, interp: Interpretation, params: Params, cid: str,
                     ) -> Callable[..., tuple[bool, Fraction]]:
    """Condition *cid* evaluated exactly from its definition: (holds, gap - rhs) for a gap and the slots."""
    cond = protocol.condition(cid)
    rhs = _exact(protocol.condition_rhs(cid, interp), params, cond.who)

    def check(gap: Fraction, **slots: Fraction) -> tuple[bool, Fraction]:
        m = gap - rhs(**slots)
        return LC.satisfied(m, cond.strict), m
    return check


def _slots(protocol: Protocol, cid: str, **given: Fraction) -> dict[str, Fraction]:
    """The slots condition *cid* reads (its right-hand side's free symbols), taken from *given*."""
    names = {s.name for s in protocol.condition_rhs(cid).free_symbols} - set(SYM_PARAMS)  # type: ignore[attr-defined]
    return {n: given[n] for n in names}


SYM_PARAMS = ("a_i", "a_h", "a_max", "v_max", "h", "d_min", "W", "a")


def _within(x: Fraction, lo: Fraction, hi: Fraction) -> bool:
    return lo <= x <= hi


def _straight(v: Fraction, a: Fraction, params: Params, cls: str = "iv") -> tuple[Fraction, Fraction]:
    vc = params.vehicle(cls)
    r = speed_bounds(v, a, vc.a_max, vc.v_max, params.h)
    return r.lower, r.upper


def _static_obstacle(protocol: Protocol, interp: Interpretation, params: Params, plan: list[Fraction],
                     gap: Fraction) -> tuple[Fraction, int, list[dict[str, str]]]:
    """MPC (15)'s rows to c^l held at x_t(c^l) = gap (own position 0): the smallest x_t(c^l) - x_{t+(k+1)h} -
    d_s(v_{t+kh}, a) over the plan, stepped exactly; (margin, k, steps)."""
    a = _a(params, LC.lane_a_name(interp))
    x = Fraction(0)
    worst: tuple[Fraction, int] | None = None
    steps = []
    for k, s in enumerate(plan):
        x = step_1d(x, s, params.h)
        m = gap - x - R.distance(protocol, interp, params, "ds", v=s, a=a)
        steps.append({"k": str(k), "v_k": fstr(s), "x": fstr(x), "margin": fstr(m)})
        if worst is None or m < worst[0]:
            worst = (m, k)
    assert worst is not None
    return worst[0], worst[1], steps


# -- lanechange.cj ---------------------------------------------------------------------------------------------

def cj_parts(protocol: Protocol, params: Params, interp: Interpretation) -> list[Any]:
    from .steps import _step_parts
    lproto, rk = LC.cj_protocol(protocol, interp)
    cond = _condition_holds(protocol, interp, params, "iv.i")

    def start(pt: dict[str, Fraction]) -> R.ReplayResult:
        ok, m = cond(pt["gap"], **_slots(protocol, "iv.i", v=pt["v"], vL=pt["vL"], vF=Fraction(0)))
        res = R.horizon(lproto, interp, params, rk, pt["v"], pt["vL"], pt["gap"])
        res.admissible = ok and pt["gap"] > 0
        res.violated = res.violated and res.admissible
        res.detail += f"; condition (i): gap - rhs = {fstr(m)}"
        return res
    parts = [_part("start: condition (i) -> maximal braking meets MPC (15)'s rows to c^j",
                   LP.cj_start(protocol, interp, params.horizon), "all", start, params)]
    return parts + _step_parts(lproto, params, interp, rk, "a_i")


# -- lanechange.cl ---------------------------------------------------------------------------------------------

def _cl_start_replay(protocol: Protocol, interp: Interpretation, params: Params, cid: str) -> Replay:
    cond = _condition_holds(protocol, interp, params, cid)
    a = _a(params, LC.lane_a_name(interp))

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        v, g = pt["v"], pt["gap"]
        given = {"v": v, "vF": v, "vL": Fraction(0)} if cid == "iv.iii" else {"v": v, "vL": Fraction(0),
                                                                                 "vF": Fraction(0)}
        ok, cm = cond(g, **_slots(protocol, cid, **given))
        plan = R.braking_speeds(v, a, params, "iv", params.horizon)
        m, k, steps = _static_obstacle(protocol, interp, params, plan, g)
        ok = ok and g > 0
        return R.ReplayResult(m < 0 and ok, m, f"c^l row k={k} (maximal braking); condition {cid}: gap - rhs = "
                              f"{fstr(cm)}", ok, steps)
    return run


def _cl_step_replay(protocol: Protocol, interp: Interpretation, params: Params) -> Replay:
    a = _a(params, LC.lane_a_name(interp))
    N, h = params.horizon, params.h

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        v, g, uu, ww = pt["v"], pt["gap"], pt["u"], pt["w"]
        lo, hi = _straight(v, a, params)
        now, _, _ = _static_obstacle(protocol, interp, params, [uu, *R.braking_speeds(uu, a, params, "iv", N - 1)], g)
        ok = _within(uu, lo, hi) and _within(ww, Fraction(0), params.iv.v_max) and now >= 0 and g > 0
        g1 = step_1d(g, ww, h) - step_1d(Fraction(0), uu, h)
        m, k, steps = _static_obstacle(protocol, interp, params, R.braking_speeds(uu, a, params, "iv", N), g1)
        return R.ReplayResult(m < 0 and ok, m, f"t+h: c^l row k={k} of maximal braking from u={fstr(uu)} with "
                              f"gap'={fstr(g1)} (c^l moved with w={fstr(ww)}); at t the first move is feasible "
                              f"(smallest row {fstr(now)})", ok, steps)
    return run


def cl_parts(protocol: Protocol, params: Params, interp: Interpretation) -> list[Any]:
    N = params.horizon
    return [
        _part("start: condition (ii) -> maximal braking meets MPC (15)'s rows to c^l",
              LP.cl_start(protocol, interp, N, "iv.ii"), "all", _cl_start_replay(protocol, interp, params, "iv.ii"),
              params),
        _part("step: the rows to c^l stay satisfiable from slot to slot (c^l: any along-lane motion)",
              LP.cl_step(protocol, interp, N), "all", _cl_step_replay(protocol, interp, params), params),
        _part("join: condition (iii) -> the IV behind a vehicle that starts its lane change meets its rows to it "
              "as c^l", LP.cl_start(protocol, interp, N, "iv.iii"), "all",
              _cl_start_replay(protocol, interp, params, "iv.iii"), params),
    ]


# -- braking steps (yield row, HV rows) ---------------------------------------------------------------------

def _brake_replay(protocol: Protocol, interp: Interpretation, params: Params, rule_key: str, own_a: Fraction,
                  leader: str | None, hypothesis: Callable[[dict[str, Fraction]], tuple[bool, Fraction]],
                  cls: str) -> Replay:
    """One slot: the follower brakes maximally with *own_a*, the leader moves with w (``leader`` None: any
    along-lane speed in [0, v_max]; else on a straight slot braking at most with that class's a_min); target:
    gap' >= D(u, w) of *rule_key*."""
    h = params.h

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        v, vl, g, ww = pt["v"], pt["vL"], pt["gap"], pt["w"]
        uu = _straight(v, own_a, params, cls)[0]
        if leader is None:
            lead_ok = _within(ww, Fraction(0), params.vehicle(cls).v_max)
        else:
            lead_ok = _within(ww, *_straight(vl, _a(params, leader), params))
        hyp_ok, hm = hypothesis(pt)
        ok = lead_ok and hyp_ok and g > 0 and _within(v, Fraction(0), params.vehicle(cls).v_max)
        g1 = step_1d(g, ww, h) - step_1d(Fraction(0), uu, h)
        m = g1 - R.rule_distance(protocol, interp, params, rule_key, uu, ww)
        steps = [{"u": fstr(uu), "w": fstr(ww), "gap'": fstr(g1), "D(u, w)": fstr(g1 - m), "hypothesis": fstr(hm)}]
        return R.ReplayResult(m < 0 and ok, m, f"one slot braking: u={fstr(uu)}, w={fstr(ww)}, gap'={fstr(g1)}, "
                              f"{rule_key} at t+h", ok, steps)
    return run


def _row_hyp(protocol: Protocol, interp: Interpretation, params: Params,
             rule_key: str) -> Callable[[dict[str, Fraction]], tuple[bool, Fraction]]:
    def hyp(pt: dict[str, Fraction]) -> tuple[bool, Fraction]:
        m = pt["gap"] - R.rule_distance(protocol, interp, params, rule_key, pt["v"], pt["vL"])
        return m >= 0, m
    return hyp


def _cond_hyp(protocol: Protocol, interp: Interpretation, params: Params, cid: str,
              planner_behind: bool = False) -> Callable[[dict[str, Fraction]], tuple[bool, Fraction]]:
    cond = _condition_holds(protocol, interp, params, cid)

    def hyp(pt: dict[str, Fraction]) -> tuple[bool, Fraction]:
        given = {"v": pt["v"], "vL": pt["vL"], "vF": pt["v"] if planner_behind else Fraction(0)}
        return cond(pt["gap"], **_slots(protocol, cid, **given))
    return hyp


def _brake_parts(protocol: Protocol, params: Params, interp: Interpretation, rule_key: str, what: str,
                 hypothesis: Any, hyp_replay: Callable[[dict[str, Fraction]], tuple[bool, Fraction]],
                 straight_leader: str, cls: str, own: str | None = None) -> list[Any]:
    """A braking step as two parts: any along-lane leader motion (role ``prove``) and a leader braking straight
    with *straight_leader* (role ``refute``)."""
    own_a = _a(params, own or protocol.rule(rule_key).a)
    own_sym = SYM[own] if own else None
    out = []
    for leader, role in ((None, "prove"), (straight_leader, "refute")):
        cl = LP.braking_step(protocol, rule_key, interp, hypothesis=hypothesis, leader=leader, own_brake=own_sym)
        lead = "any along-lane motion of the leader" if leader is None else f"leader braking straight with {leader}"
        out.append(_part(f"{what} ({lead})", cl, role,
                         _brake_replay(protocol, interp, params, rule_key, own_a, leader, hyp_replay, cls),
                         params, cls))
    return out


def yield_parts(protocol: Protocol, params: Params, interp: Interpretation) -> list[Any]:
    from .steps import _step_replay
    rk = LP.YIELD_ROW
    lead = LP.yield_leader_brake(interp)
    parts = _brake_parts(protocol, params, interp, rk, "step: maximal braking keeps the yield row",
                         LP.row_hypothesis(protocol, rk, interp), _row_hyp(protocol, interp, params, rk), lead, "iv")
    si = step_invariance(protocol, rk, interp, leader_brake=lead, any_first_move=True)
    parts.append(_part(f"step: any first move meeting the yield row's k=0 constraint keeps it (leader braking "
                       f"straight with {lead})", si, "all",
                       _step_replay(protocol, interp, params, rk, lead, first_move="any", target="distance"), params))
    return parts


# -- lanechange.yield-entry ------------------------------------------------------------------------------------

def _yield_horizon_replay(protocol: Protocol, interp: Interpretation, params: Params,
                          hypothesis: Callable[[dict[str, Fraction]], tuple[bool, Fraction]]) -> Replay:
    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        ok, hm = hypothesis(pt)
        res = R.horizon(protocol, interp, params, LP.YIELD_ROW, pt["v"], pt["vL"], pt["gap"])
        res.admissible = ok
        res.violated = res.violated and ok
        res.detail += f"; yield row, maximal braking; hypothesis margin {fstr(hm)}"
        return res
    return run


def _yields(protocol: Protocol, interp: Interpretation, params: Params, v: Fraction, vl: Fraction, g: Fraction,
            ) -> tuple[bool, Fraction]:
    """Whether an IV at speed *v* yields to a vehicle of C^Yield at speed *vl* and gap *g* (``LC.yields_at``: always
    in the paper, under ``Protocol.yield_gap`` only at gap >= its yield row) and the yield-row margin [m]."""
    m = g - R.rule_distance(protocol, interp, params, LP.YIELD_ROW, v, vl)
    return LC.yields_at(protocol, m), m


def _yielded_to_start_part(protocol: Protocol, params: Params, interp: Interpretation) -> Any:
    """Under ``Protocol.yield_gap``: the IV starting its lane change is yielded to at t+h (``LP.yielded_to_start``),
    replayed exactly over the slot as in ``_entry_start_replay``."""
    start = _start_slot(protocol, interp, params)

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        ok, cm, uu, ww, g1 = start(pt)
        _, m = _yields(protocol, interp, params, uu, ww, g1)
        return R.ReplayResult(ok and m < 0, m, f"slot [t, t+h): u={fstr(uu)}, w={fstr(ww)}; at t+h gap={fstr(g1)}, "
                              f"gap - yield row = {fstr(m)}; condition (iii) at t: gap - rhs = {fstr(cm)}",
                              admissible=ok)
    return _part("entry: condition (iii) -> the IV behind yields to the lane-changing IV one slot later "
                 "(Protocol.yield_gap)", LP.yielded_to_start(protocol, interp), "all", run, params)


def _start_slot(protocol: Protocol, interp: Interpretation,
                params: Params) -> Callable[[dict[str, Fraction]], tuple[bool, Fraction, Fraction, Fraction, Fraction]]:
    """The slot in which an IV starts its lane change in front of the IV behind, replayed exactly: (condition
    (iii) at t holds, the gap is > 0 and both straight moves are admissible; its margin; u; w; the gap at t+h)."""
    cond = _condition_holds(protocol, interp, params, "iv.iii")
    a_lane = _a(params, LC.lane_a_name(interp))

    def start(pt: dict[str, Fraction]) -> tuple[bool, Fraction, Fraction, Fraction, Fraction]:
        v, vl, g, uu, ww = pt["v"], pt["vL"], pt["gap"], pt["u"], pt["w"]
        ok, cm = cond(g, **_slots(protocol, "iv.iii", v=v, vF=v, vL=vl))
        ok = ok and g > 0 and _within(uu, *_straight(v, params.a_i, params)) and \
            _within(ww, *_straight(vl, a_lane, params))
        return ok, cm, uu, ww, step_1d(g, ww, params.h) - step_1d(Fraction(0), uu, params.h)
    return start


def _entry_start_replay(protocol: Protocol, interp: Interpretation, params: Params) -> Replay:
    start = _start_slot(protocol, interp, params)

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        ok, cm, uu, ww, g1 = start(pt)
        yok, _ = _yields(protocol, interp, params, uu, ww, g1)  # Protocol.yield_gap: yielded to at t+h only then
        res = R.horizon(protocol, interp, params, LP.YIELD_ROW, uu, ww, g1)
        res.admissible = ok = ok and yok
        res.violated = res.violated and ok
        res.detail = (f"slot [t, t+h): the IV behind moves with u={fstr(uu)}, the lane-changing IV with w={fstr(ww)} "
                      f"(straight); at t+h gap={fstr(g1)} and the yield row's {res.detail} (maximal braking); "
                      f"condition (iii) at t: gap - rhs = {fstr(cm)}")
        return res
    return run


def yield_entry_parts(protocol: Protocol, params: Params, interp: Interpretation) -> list[Any]:
    N = params.horizon

    gates = [_cond_hyp(protocol, interp, params, cid, planner_behind=True) for cid in LC.light_gate(protocol)]

    def beside(pt: dict[str, Fraction]) -> tuple[bool, Fraction]:
        ok, m = pt["gap"] >= 0, pt["gap"]
        for gate in gates:  # the protocol's gate on the light (none in the paper)
            g_ok, g_m = gate(pt)
            ok, m = ok and g_ok, min(m, g_m)
        if LC.yield_gap_gated(protocol):  # the IV yields only at gap >= its yield row (Protocol.yield_gap)
            y_ok, y_m = _yields(protocol, interp, params, pt["v"], pt["vL"], pt["gap"])
            ok, m = ok and y_ok, min(m, y_m)
        return ok, m
    return [
        _part("entry: an HV switches its light on beside or ahead of the IV (free -> wait)",
              LP.yield_entry_light(protocol, interp, N), "all",
              _yield_horizon_replay(protocol, interp, params, beside), params),
        _part("entry: an IV starts its lane change ahead of the IV (condition (iii)); in C^Yield one slot later",
              LP.yield_entry_start(protocol, interp, N), "all", _entry_start_replay(protocol, interp, params),
              params),
        *(_yield_beyond_part(protocol, params, interp, leader) for leader in ("iv", "hv")),
        *([_yielded_to_start_part(protocol, params, interp)] if LC.yield_gap_gated(protocol) else []),
    ]


def _yield_beyond_part(protocol: Protocol, params: Params, interp: Interpretation, leader: str) -> Any:
    """A vehicle enters C^Yield beyond the IV's own leader: the IV's row to that leader switches
    (``LP.yield_beyond_leader``); the replay compares the two rows' distances exactly."""
    kept = protocol.rule_key("multi", "iv", leader, None, interp)
    key = protocol.rule_key("multi", "iv", leader, None, interp,
                            yielding=LC.yielding(protocol, any_yield=True, nearest_in_yield=False))

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        m = (R.rule_distance(protocol, interp, params, kept, pt["v"], pt["vL"])
             - R.rule_distance(protocol, interp, params, key, pt["v"], pt["vL"]))
        return R.ReplayResult(m < 0, m, f"{kept} - {key} at v={fstr(pt['v'])}, vL={fstr(pt['vL'])}")
    return _part(f"entry: a vehicle enters C^Yield beyond the IV's {leader} leader in its lane: {kept} -> {key}",
                 LP.yield_beyond_leader(protocol, interp, leader), "all", run, params)


# -- lanechange.hv-change --------------------------------------------------------------------------------------

def hv_change_parts(protocol: Protocol, params: Params, interp: Interpretation) -> list[Any]:
    rk = LP.HV_PROCESSING_ROW
    hv_i = LP._condition(protocol, "hv.i", interp)
    parts = _brake_parts(protocol, params, interp, rk, "start: the HV rule's (i) -> braking keeps the processing row "
                         "to c^j1", hv_i, _cond_hyp(protocol, interp, params, "hv.i"), "a_i", "hv", own="a_h")
    parts += _brake_parts(protocol, params, interp, rk, "step: braking keeps the processing row",
                          LP.row_hypothesis(protocol, rk, interp), _row_hyp(protocol, interp, params, rk), "a_i",
                          "hv", own="a_h")
    entry = LP.row_hypothesis(protocol, LP.HV_ROW, interp, "free/wait row at t")
    parts += _brake_parts(protocol, params, interp, rk, "entry: the free/wait row to c^j2 -> braking keeps the "
                          "processing row to c^j2", entry, _row_hyp(protocol, interp, params, LP.HV_ROW), "a_i",
                          "hv", own="a_h")
    parts.append(_part("behind: the HV rule's (ii) -> the IV behind in the target lane can keep its yield row",
                       LP.yield_entry_hv_start(protocol, interp, params.horizon), "all",
                       _yield_horizon_replay(protocol, interp, params,
                                             _cond_hyp(protocol, interp, params, "hv.ii", planner_behind=True)),
                       params))
    if LC.yield_gap_gated(protocol):  # an IV yields only at gap >= its yield row: the HV starting must be there
        hv_ii = _cond_hyp(protocol, interp, params, "hv.ii", planner_behind=True)

        def yielded(pt: dict[str, Fraction]) -> R.ReplayResult:
            ok, cm = hv_ii(pt)
            _, m = _yields(protocol, interp, params, pt["v"], pt["vL"], pt["gap"])
            return R.ReplayResult(ok and m < 0, m, f"gap - yield row = {fstr(m)}; the HV rule's (ii): gap - rhs = "
                                  f"{fstr(cm)}", admissible=ok)
        parts.append(_part("behind: the HV rule's (ii) -> the IV behind in the target lane yields to the HV "
                           "(Protocol.yield_gap)", LP.yielded_to_hv_start(protocol, interp), "all", yielded, params))
    return parts


# -- lanechange.hv-behind --------------------------------------------------------------------------------------

def _hv_behind_replay(protocol: Protocol, interp: Interpretation, params: Params, straight: bool) -> Replay:
    rhs = _exact(protocol.condition_rhs("iv.iv", interp), params, "iv")
    a_lane = _a(params, LC.lane_a_name(interp))

    def at(v: Fraction, vF: Fraction, T: Fraction) -> Fraction:
        return rhs(**_slots(protocol, "iv.iv", v=v, vF=vF, vL=Fraction(0), T=T))

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        v, vf, g, TT, uu, ww = pt["v"], pt["vF"], pt["gap"], pt["T"], pt["u"], pt["w"]
        lane_ok = _within(ww, *_straight(v, a_lane, params)) if straight else _within(ww, Fraction(0), params.iv.v_max)
        ok = (params.h <= TT and g > 0 and _within(uu, *_straight(vf, params.a_h, params, "hv")) and lane_ok
              and g - at(v, vf, TT) >= 0)
        g1 = step_1d(g, ww, params.h) - step_1d(Fraction(0), uu, params.h)
        m = g1 - at(ww, uu, TT - params.h)
        return R.ReplayResult(m < 0 and ok, m, f"HV behind moves with u={fstr(uu)}, the lane-changing IV with "
                              f"w={fstr(ww)}: gap' = {fstr(g1)}, condition (iv)'s margin with T - h = "
                              f"{fstr(TT - params.h)} s is {fstr(m)}",
                              ok, [{"gap": fstr(g), "gap'": fstr(g1), "rhs(T - h)": fstr(g1 - m)}])
    return run


def _completion_replay(protocol: Protocol, interp: Interpretation, params: Params) -> Replay:
    rhs = _exact(protocol.condition_rhs("iv.iv", interp), params, "iv")

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        v, vf, g, TT = pt["v"], pt["vF"], pt["gap"], pt["T"]
        ok = TT >= 0 and g > 0 and g - rhs(**_slots(protocol, "iv.iv", v=v, vF=vf, vL=Fraction(0), T=TT)) >= 0
        m = g - R.rule_distance(protocol, interp, params, LP.HV_ROW, vf, v)
        return R.ReplayResult(m < 0 and ok, m, "the HV's multi.hv row to the IV at completion", ok)
    return run


def hv_behind_parts(protocol: Protocol, params: Params, interp: Interpretation) -> list[Any]:
    return [
        _part("invariant: condition (iv) with the time left holds after a slot (any along-lane motion of the IV)",
              LP.hv_behind_invariant(protocol, interp, straight=False), "prove",
              _hv_behind_replay(protocol, interp, params, False), params),
        _part("invariant: condition (iv) with the time left holds after a slot (the IV on a straight slot)",
              LP.hv_behind_invariant(protocol, interp, straight=True), "refute",
              _hv_behind_replay(protocol, interp, params, True), params),
        _part("completion: condition (iv) leaves the HV behind at its row to the IV (if the change lasts at most T)",
              LP.hv_behind_completion(protocol, interp), "prove", _completion_replay(protocol, interp, params),
              params),
    ]


# -- lanechange.hv-follows-iv ----------------------------------------------------------------------------------

def _chain_replay(protocol: Protocol, interp: Interpretation, params: Params, a_lead: Fraction,
                  pred: safety.GapPredicate) -> Replay:
    h = params.h

    def run(pt: dict[str, Fraction]) -> R.ReplayResult:
        v, vl, g = pt["v"], pt["vL"], pt["gap"]
        hyp = g - R.rule_distance(protocol, interp, params, LP.HV_ROW, v, vl)
        ok = hyp >= 0 and g > 0
        x, xl, sf, sl = Fraction(0), g, v, vl
        hit: tuple[int, Fraction] | None = None
        worst = g - pred.threshold
        steps: list[dict[str, str]] = []
        k = 0
        while sf > 0 or sl > 0:
            k += 1
            sl = _straight(sl, a_lead, params)[0]
            sf = _straight(sf, params.a_h, params, "hv")[0]
            xl, x = step_1d(xl, sl, h), step_1d(x, sf, h)
            m = xl - x - pred.threshold
            worst = min(worst, m)
            if hit is None and pred.unsafe(m):
                hit = (k, m)
                steps.append({"step": str(k), "x_lead": fstr(xl), "x_hv": fstr(x), "gap": fstr(xl - x)})
        final = xl - x - pred.threshold
        detail = (f"both brake to rest (leader with {fstr(a_lead)}, HV with {fstr(params.a_h)} m/s^2): "
                  + (f"collision at slot {hit[0]} (gap - threshold = {fstr(hit[1])}), " if hit else "no collision, ")
                  + f"final gap - threshold = {fstr(final)}; hypothesis gap - D = {fstr(hyp)}")
        return R.ReplayResult(hit is not None and ok, hit[1] if hit else worst, detail, ok, steps)
    return run


def hv_follows_iv_parts(protocol: Protocol, params: Params, interp: Interpretation) -> list[Any]:
    rk = LP.HV_ROW
    lead = LP.hv_leader_brake(protocol, rk, interp)
    pred = safety.collision(interp, params)
    step = LP.hv_follows_iv_step(protocol, interp)
    thr = sp.Rational(pred.threshold.numerator, pred.threshold.denominator)
    return [
        _part(f"collision: from the HV's row both brake to rest (the IV with {lead})",
              LP.collision_chain(protocol, interp, thr), "refute",
              _chain_replay(protocol, interp, params, _a(params, lead), pred), params, "hv", strict=not pred.strict),
        _part(f"step: the HV braking with a_h keeps multi.hv behind an IV braking straight with {lead}", step, "all",
              _brake_replay(protocol, interp, params, rk, params.a_h, lead, _row_hyp(protocol, interp, params, rk),
                            "hv"), params, "hv"),
    ]


# -- lanechange.completion -------------------------------------------------------------------------------------

def completion_parts(protocol: Protocol, params: Params, interp: Interpretation) -> list[Any]:
    lproto, cj = LC.cj_protocol(protocol, interp)
    a_lane = _a(params, LC.lane_a_name(interp))
    v, vF = SYM["v"], SYM["vF"]

    def ds_lane(pv: Fraction, _pl: Fraction) -> Fraction:
        return R.distance(protocol, interp, params, "ds", v=pv, a=a_lane)

    def row(proto: Protocol, key: str) -> Callable[[Fraction, Fraction], Fraction]:
        return lambda pv, pl: R.rule_distance(proto, interp, params, key, pv, pl)

    kept: list[tuple[str, sp.Expr, Callable[[Fraction, Fraction], Fraction], str, str]] = [
        ("the lane-changing IV behind an HV it kept as c^l (d_s with the lane-change a_min)",
         LC.ds_lane(protocol, interp), ds_lane, "hv", "iv"),
        ("the lane-changing IV behind its c^j (MPC (15)'s row lane.cj)",
         lproto.rule_distance(cj, interp), row(lproto, cj), "iv", "iv"),
        ("the lane-changing IV behind an IV it kept as c^l (d_s with the lane-change a_min)",
         LC.ds_lane(protocol, interp), ds_lane, "iv", "iv"),
        ("an IV that yielded to the lane-changing IV, now its follower",
         protocol.rule_distance(LP.YIELD_ROW, interp), row(protocol, LP.YIELD_ROW), "iv", "iv"),
        ("an IV that yielded to a lane-changing HV, now its follower",
         protocol.rule_distance(LP.YIELD_ROW, interp), row(protocol, LP.YIELD_ROW), "hv", "iv"),
        ("an HV that changed lanes behind its c^j1 (processing row)",
         protocol.rule_distance(LP.HV_PROCESSING_ROW, interp), row(protocol, LP.HV_PROCESSING_ROW), "any", "hv"),
        ("an HV behind the lane-changing IV at the range the paper promises, d_s(v, a_min) ('before HVs are within "
         "range d_s')", LC.ds_lane(protocol, interp), ds_lane, "iv", "hv"),
    ]
    parts = []
    seen: set[tuple[Any, ...]] = set()
    for what, expr, fn, leader, cls in kept:
        targets = [LP.HV_ROW] if cls == "hv" else LP.switch_targets(protocol, interp, leader)
        for key in targets:
            target = protocol.rule_distance(key, interp)
            sig = (sp.srepr(expr), sp.srepr(target))
            if sig in seen:
                continue
            seen.add(sig)

            def fn_pt(pt: dict[str, Fraction], fn: Any = fn, key: str = key) -> R.ReplayResult:
                m = fn(pt["v"], pt["vL"]) - R.rule_distance(protocol, interp, params, key, pt["v"], pt["vL"])
                return R.ReplayResult(m < 0, m, f"kept distance - {key} at v={fstr(pt['v'])}, vL={fstr(pt['vL'])}")
            cl = LP.row_switch(expr.xreplace({vF: v}), target, f"{what} -> {key}")
            parts.append(_part(f"{what} -> {key}", cl, "all", fn_pt, params, cls))
    return parts
