"""The multi-lane stepping loop (Section III): FSM free / wait / processing, following, lane changes.

World: lanes 1, 0, -1 at y = lane * W_l. Every vehicle has a pose (x, y, theta), a current lane beta and
a target lane alpha (alpha = beta without a request), an FSM state and, for an HV, a turn light (on in
wait and processing). A request (``VehicleSpec.target_lane``, ``request_at``; the target must be an
adjacent lane) puts the vehicle in state wait at slot ``request_at``; s(t-h) is the state during the
previous slot (every vehicle is free before slot 0), so wait -> processing happens at t >= request_at + 1.

Per slot t, in this order (floats; ``exact=True`` runs the same loop in Fractions, with the pose of a turning
vehicle as rigorous ball enclosures, see ``run_multilane``):

1. **Transitions.** free -> wait on request. An IV in wait moves to processing iff the lane-change
   protocol (i)-(iv) holds (``lanechange.lane_change_conditions``; T of (iv) from ``lemma2_time`` per
   ``lemma2.sign``: the literal T = v/a_min is negative and is used as printed). An HV in wait moves
   to processing as soon as the HV rule's (i)-(ii) hold (the nominal driver changes lanes at the first
   allowed moment). IVs see an HV with its turn light on as ``processing`` (Section III).
2. **HVs.** free/wait: keep the ``multi.hv`` row (distance per ``multi.hv-distance``) to c^j2, the
   leader in the current lane; processing: ``multi.hv.processing`` (d_s(v, a^h_min)) to both c^j2 and
   c^j1 (nearest vehicle with x >= x(c^h) in the target lane). Inside the rule a pluggable behaviour
   picks the acceleration: ``hv_policy`` (adversary), ``Scenario.hv_actions``, or the nominal driver.
3. **IVs in free/wait** follow per the multi-lane following protocol: c^j2 is the nearest leader in the
   current lane, or (C^Yield non-empty) the nearest of those and C^Yield, with the row chosen by
   ``Protocol.rule_key('multi', ...)`` (multi.iv.leader-iv / leader-hv / yield; yielding per
   ``claims.lane_change.yielding``: ``Protocol.yield_to``; C^Yield restricted by ``lane_change.yields_at``:
   ``Protocol.yield_gap``, only the vehicles at gap >= the yield row), under MPC (5) (the single
   lane machinery: ``engine._decide_ivs`` with the fast batched solver or the cvxpy reference). Another
   lane's vehicle is an "imaginary vehicle": its x and its speed along x.
4. **IVs in processing** move under the convex part of MPC (15): the speed lies in the intersection of
   the feasible first moves for c^j (D0 with the lane-change a_min, c^j chosen from C+_I1 by the rule of
   (15)) and for c^l (d_s with x_t(c^l) held fixed over the horizon, as printed). C+_I1, C+_I2 and C+_H
   are frozen at the start of the lane change (Section III.B: "considers C+_I1 = C+_I1(t) unchanged");
   ``cstar=intended`` adds IVs ahead that enter processing later. Both regions are intervals
   [lower, u*] (monotone distances), so the intersection is [lower, min(u*_j, u*_l)]. MPC (15)'s J only
   involves y and theta, so the longitudinal choice is: ``optimal``: the feasible speed nearest the
   desired speed; ``max-feasible`` / ``brake`` / an ``iv_move`` callback as in single lane.
5. **Steering profile** (our choice; the paper leaves Omega_t to ref. [3]): with Y the target lane
   centre, theta_ref = theta_max tanh((Y - y) / 1.5 m) and omega = (theta_ref - theta) / 0.15 s, clipped to
   |omega| <= 0.6 rad/s and so that theta_{t+h} stays in [theta_min, theta_max] = [-pi/8, pi/8]; the pose
   advances with ``kinematics.step_unicycle``. The lane change completes when |y - Y| < 0.05 m and
   |theta| < 0.01 rad: y := Y, theta := 0, beta := alpha, state free (light off).
6. **Monitors** (2-D): collision per the ``safe`` reading -- ``length``: the footprints (vehicle_length x
   1.8 m rectangles behind the reference point x, rotated by theta) overlap (separating-axis test);
   point readings: two vehicles occupying a common lane (lateral extent y +- 0.9 m meets the lane band)
   with |dx| <= 0 (``positive-gap``) or < d_min (``min-gap``), or passing through each other; min-gap;
   invariant (gap < the distance of the row the vehicle kept); mpc-infeasible; hv-rule; lane-change
   (``lanechange.audit_lane_changes`` re-checks every start from the trace, independently of step 1).

Trace: ``v`` is the speed along x over the slot ending at that step (what other vehicles see: the
imaginary vehicle's speed); a vehicle's own MPC uses its unicycle speed input. ``meta['lane_changes']``
records every start with the condition margins, T and Lemma 2's hypotheses; ``meta['light_gated']`` counts, per
HV, the slots ``Protocol.light_gate`` kept its light off (free -> wait waits for the gate); ``meta['blocked']`` counts,
per waiting vehicle, the slots each condition failed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..ball import Ball, Undecided, precision, rmin
from ..claims import lane_change
from ..compile import exact_function, numpy_function, to_fraction
from ..interpretations import Interpretation
from ..kinematics import UnicycleState, step_unicycle, step_unicycle_enclosed
from ..mpc import FastMPC, HorizonModel, Objective, build_model, largest_first_move, largest_true_exact
from ..params import Params
from ..protocol import Protocol
from ..setting import Setting
from .api import Scenario, Trace
from .controllers import IVMove, MoveContext, clamp, fallback_speed
from .drivers import HVPolicy, HVRule, hv_rule
from .engine import DEFAULT_ALPHA, DEFAULT_SPACING, _decide_ivs, _Distance, _distance, _hv_command, shared_solver
from .footprint import separation, separation_exact
from .lanechange import (
    LaneView,
    SafetySets,
    audit_lane_changes,
    cj_of,
    hv_conditions,
    hv_in_target,
    hv_neighbours,
    lane_change_conditions,
    lemma2_time,
    safety_sets,
)
from .monitors import FLOAT_TOL, Tracker, collision_threshold
from .mpc15 import FixedObstacle
from .steering import CAR_WIDTH, CAR_WIDTH_EXACT, STEERING, THETA_MAX, THETA_TOL, Y_TOL, steering_rate
from .world import InvalidScenario, accel_at, validate


@dataclass
class _LaneChange:
    """A lane change in progress: frozen sets (at the start), start step, record index."""

    start: int
    sets: SafetySets
    record: int
    plus_h_now: frozenset[int]


def same_row(protocol: Protocol, key: str) -> str:
    """The first rule key (sorted) whose row equals *key*'s (same distance and braking): the compiled MPC (5)
    depends on nothing else (``multi.hv``, whose distance follows a reading, is never merged)."""
    if key == "multi.hv" or key not in protocol.rules:
        return key
    rule = protocol.rules[key]
    for k in sorted(protocol.rules):
        r = protocol.rules[k]
        if k != "multi.hv" and (r.distance, r.a) == (rule.distance, rule.a):
            return k
    return key


def _validate_multilane(scenario: Scenario) -> None:
    validate(scenario)
    for i, s in enumerate(scenario.vehicles):
        if s.target_lane is not None and (s.target_lane not in (1, 0, -1) or abs(s.target_lane - s.lane) != 1):
            raise InvalidScenario("a target lane must be a lane adjacent to the vehicle's lane", source=scenario.name,
                                  field=f"vehicles[{i}].target_lane", value=s.target_lane)


def run_multilane(scenario: Scenario, protocol: Protocol, params: Params, interpretation: Interpretation | None,
                  *, exact: bool = False, iv_move: IVMove | None = None, hv_policy: HVPolicy | None = None,
                  solver: FastMPC | None = None, reference: bool = False) -> Trace:
    """Run a multi-lane scenario (module docstring).

    exact: the EXACT replay. Everything runs in ``fractions.Fraction`` (positions, speeds, IV and HV
    decisions, FSM transitions with the lane-change conditions, monitors, the lane-change audit). A vehicle
    in processing moves by the unicycle step (eq. (1)), whose trigonometric values are not rational: its
    turn rate is the steering profile's float value taken as an exact rational (so theta stays rational),
    and its x, y (and its speed along x, and every gap or margin computed from them) become
    ``ball.Ball`` enclosures, outward rounded at ``ball.PREC_BITS`` bits (widths ~1e-70 m after a lane
    change). Decisions stay exact rationals: a first move is applied only if its feasibility is decided for
    every point of the balls (``largest_true_exact`` treats an undecided interior test as false), and every
    branch (sets, transitions, monitors) must be decided; when one is not (``ball.Undecided``), the replay
    stops: ``meta['exact_until']`` is the last step fully covered and ``meta['undecided']`` says why.
    ``meta['interval_from']`` is the first step whose state holds a ball (None: all exact rationals). A
    violation whose margin is a ball was decided on the balls: it holds for the exact real-number run."""
    _validate_multilane(scenario)
    return _Run(scenario, protocol, params, interpretation or Interpretation(), iv_move, hv_policy,
                solver or shared_solver(), reference, exact).go()


class _Run:
    def __init__(self, scenario: Scenario, protocol: Protocol, params: Params, interp: Interpretation,
                 iv_move: IVMove | None, hv_policy: HVPolicy | None, solver: FastMPC, reference: bool,
                 exact: bool = False) -> None:
        self.sc, self.protocol, self.params, self.interp = scenario, protocol, params, interp
        self.exact = exact
        self.num: Callable[[Any], Any] = Fraction if exact else float
        self.stop_at: int | None = None  # exact mode: the step at which a processing vehicle would move
        self.iv_move, self.hv_policy, self.solver, self.reference = iv_move, hv_policy, solver, reference
        specs = scenario.vehicles
        self.n = n = len(specs)
        self.cls = [s.cls for s in specs]
        num = self.num
        self.h: Any = num(params.h)
        self.W: Any = num(params.lane_width)
        self.x: list[Any] = [num(s.x) for s in specs]
        self.beta = [s.lane for s in specs]
        self.alpha = list(self.beta)
        self.y: list[Any] = [self.W * b for b in self.beta]
        self.theta: list[Any] = [num(0)] * n
        self.vu: list[Any] = [num(s.v) for s in specs]  # unicycle speed input of the previous slot
        self.vx: list[Any] = list(self.vu)  # speed along x over the previous slot (seen by others)
        self.fsm_prev = ["free"] * n
        self.fsm = ["free"] * n
        self.finished: set[int] = set()  # lane changes completed at the end of the slot just simulated
        self.done = [False] * n
        self.changes: dict[int, _LaneChange] = {}
        self.records: list[dict[str, Any]] = []
        self.blocked: dict[int, dict[str, int]] = {}
        self.gated: dict[int, int] = {}  # per HV, the slots its light was kept off by Protocol.light_gate
        self.tracker = Tracker()
        self.counts = {"solves": 0, "unknown": 0, "inexact": 0, "infeasible": 0, "callback_clamped": 0,
                       "solver-disagrees": 0}
        self.fallback = interp.get("infeasible")
        self.N = params.horizon
        self.setting = setting = Setting.of(protocol, params, interp)
        self.lproto, self.key_j = lane_change.cj_protocol(protocol, interp)
        self.model_j = build_model(self.lproto, self.key_j, interp, params, self.N, cls="iv")
        self.dist_j = _distance(self.model_j)
        ds_expr = lane_change.ds_lane(protocol, interp).xreplace(params.subs("iv"))
        self.ds_np = numpy_function(ds_expr, ["v"])
        ds_ex = exact_function(ds_expr, ["v"])
        self.dist_l: Callable[[Any], Any] = lambda w: to_fraction(ds_ex(w))
        self.fixed: FixedObstacle = setting.compiled("mpc15-cl", build=lambda: FixedObstacle.build(setting))
        self.interval_from: int | None = None  # exact mode: the first step whose state holds an enclosure
        self.undecided: str | None = None  # exact mode: why the replay stopped early
        self.models: dict[str, HorizonModel] = {}
        self.dists: dict[str, _Distance] = {}
        self.hv_rules: dict[str, HVRule] = {k: hv_rule(protocol, interp, params, k)
                                            for k in sorted(set(lane_change.HV_ROWS_BY_STATE.values()))}
        self.hv_dist = {k: _distance(build_model(protocol, k, interp, params, 1, cls="hv")) for k in self.hv_rules}
        self.threshold, self.strict = collision_threshold(interp, params)
        self.keys_used: list[set[str]] = [set() for _ in range(n)]

    # -- helpers ---------------------------------------------------------------------------------
    def model(self, key: str) -> HorizonModel:
        if key not in self.models:
            self.models[key] = build_model(self.protocol, same_row(self.protocol, key), self.interp, self.params,
                                           self.N, cls="iv")
            self.dists[key] = _distance(self.models[key])
        return self.models[key]

    def seen_states(self) -> list[str]:
        """s(t-h) as IVs see it: an HV with its turn light on reads as processing."""
        return [lane_change.seen_state(self.cls[k], self.fsm_prev[k]) for k in range(self.n)]

    def view(self) -> LaneView:
        alpha = [self.alpha[k] if self.fsm_prev[k] in ("wait", "processing") else self.beta[k] for k in range(self.n)]
        return LaneView(self.x, self.beta, alpha, self.seen_states(), self.cls)

    def target_y(self, i: int) -> float:
        return self.W * self.alpha[i]

    # -- 1. transitions --------------------------------------------------------------------------
    def settle(self) -> None:
        """A lane change that completed at t (its pose reached the target lane at the end of [t-h, t)) makes the
        vehicle free for the slot [t, t+h); the state during [t-h, t), s(t-h), which every safety-related set
        and condition reads at t, stays processing (Section III: s(t-h) is the state during [t-h, t))."""
        for i in self.finished:
            self.fsm[i] = "free"
        self.finished.clear()

    def transitions(self, step: int) -> None:
        specs = self.sc.vehicles
        view = self.view()
        new = list(self.fsm)  # s(t-h), with the lane changes completed at t already free (``settle``)
        for i in range(self.n):
            if self.fsm_prev[i] != "wait":
                continue
            if self.cls[i] == "iv":
                lt = lemma2_time(self.protocol, self.interp, self.params, self.vx[i])
                conds = lane_change_conditions(self.protocol, self.interp, self.params, view, self.vx, i, T=lt.T)
            else:
                lt = None
                conds = hv_conditions(self.protocol, self.interp, self.params, self.x, self.vx, self.beta,
                                      self.alpha[i], i, alpha=self.alpha, states=self.fsm_prev)
            if all(c.holds for c in conds):
                new[i] = "processing"
                sets = safety_sets(view, i)
                rec: dict[str, Any] = {
                    "vehicle": i, "cls": self.cls[i], "from": self.beta[i], "to": self.alpha[i], "start_step": step,
                    "end_step": None, "x": self.x[i],
                    "conditions": {c.id: None if c.margin is None else float(c.margin) for c in conds}}
                if lt is not None:
                    rec.update({"T": float(lt.T), "T_reading": lt.reading, "T_negative": lt.negative,
                                "lemma2_ds": float(lt.ds), "lemma2_width_hypothesis": lt.hyp_width,
                                "lemma2_eq16_hypothesis": lt.hyp_eq16, "plus_h_changed": False})
                self.records.append(rec)
                self.changes[i] = _LaneChange(step, sets, len(self.records) - 1, sets.plus_h)
            else:
                b = self.blocked.setdefault(i, {})
                for c in conds:
                    if not c.holds:
                        b[c.id] = b.get(c.id, 0) + 1
        gate = lane_change.light_gate(self.protocol)
        for i, s in enumerate(specs):
            if (self.fsm_prev[i] == "free" and s.target_lane is not None and not self.done[i]
                    and step >= (s.request_at or 0)):
                if self.cls[i] == "hv" and gate and not self.light_may_go_on(i, s.target_lane, gate):
                    self.gated[i] = self.gated.get(i, 0) + 1
                    continue  # the request stays pending: free, light off (Protocol.light_gate)
                new[i] = "wait"
                self.alpha[i] = s.target_lane
        self.fsm = new

    def light_may_go_on(self, i: int, target: int, gate: tuple[str, ...]) -> bool:
        """Whether HV *i* may switch its light on for lane *target* (Protocol.light_gate): every gating condition
        of the HV rule holds, evaluated as for its wait -> processing (``hv_conditions``)."""
        conds = hv_conditions(self.protocol, self.interp, self.params, self.x, self.vx, self.beta, target, i,
                              alpha=self.alpha, states=self.fsm_prev)
        return all(c.holds for c in conds if c.id in gate)

    # -- 2./3./4. speeds -------------------------------------------------------------------------
    def decide(self, step: int, status: list[str], drow: list[float], mrow: list[float]) -> list[Any]:
        n, h = self.n, self.h
        u: list[Any] = [None] * n
        sview = LaneView(self.x, self.beta,
                         [self.alpha[k] if self.fsm[k] in ("wait", "processing") else self.beta[k] for k in range(n)],
                         self.seen_states(), self.cls)
        leader: list[int | None] = [None] * n
        models: list[HorizonModel | None] = [None] * n
        objectives: list[Objective | None] = [None] * n
        keys: list[str | None] = [None] * n
        for i in range(n):
            spec = self.sc.vehicles[i]
            vc = self.params.vehicle(spec.cls)
            num = self.num
            lo = max(num(0), self.vu[i] + num(vc.a_min) * h)
            hi = min(num(vc.v_max), self.vu[i] + num(vc.a_max) * h)
            same = [c for c in range(n) if c != i and self.beta[c] == self.beta[i] and self.x[c] > self.x[i]]
            if self.cls[i] == "hv":
                self.decide_hv(step, i, same, lo, hi, u, drow, mrow)
                continue
            if self.fsm[i] == "processing":
                self.decide_processing(step, i, u, status, drow, mrow)
                continue
            yld = [c for c in sorted(safety_sets(sview, i).yield_) if self.yielded_to(i, c)]
            cand = same + [c for c in yld if c not in same]
            if not cand:
                a = accel_at(self.sc.leader.get(self.beta[i], ()), step)
                u[i] = self.vu[i] if a is None else clamp(self.vu[i] + self.num(a) * h,
                                                          self.front_floor(i, lo), hi)
                status[i] = "front"
                continue
            j = min(cand, key=lambda c: (self.x[c], c))
            behind = [c for c in range(n) if c != i and self.beta[c] == self.beta[i] and self.x[c] < self.x[i]]
            k = max(behind, key=lambda c: (self.x[c], -c)) if behind else None
            yielding = lane_change.yielding(self.protocol, any_yield=bool(yld), nearest_in_yield=j in yld)
            key = self.protocol.rule_key("multi", "iv", self.cls[j], None if k is None else self.cls[k], self.interp,
                                         yielding=yielding)
            self.keys_used[i].add(key)
            leader[i], models[i], keys[i] = j, self.model(key), key
            desired = self.sc.desired_speed if self.sc.desired_speed is not None else spec.v
            objectives[i] = Objective("follow", DEFAULT_ALPHA, float(DEFAULT_SPACING), 1.0, float(desired))
            gap = self.x[j] - self.x[i]
            d = self.dists[key](self.vx[i], self.vx[j])
            drow[i], mrow[i] = d, gap - d
        if any(m is not None for m in models):
            nb = _Leaders(tuple(leader))
            _decide_ivs(self.sc, models, objectives, keys, step, self.x, self.vx, u, nb, self.exact, self.params,
                        self.iv_move, self.solver, status, self.tracker, self.fallback, self.counts, self.num,
                        self.reference)
        return u

    def front_floor(self, i: int, lo: Any) -> Any:
        """The lowest speed [m/s] front IV *i* may reach in this slot: an IV brakes at most with the ``a`` of the
        row it keeps (``Protocol.rule_key`` with no leader and the vehicle behind it in its lane; a^h_min when an HV
        follows it under ``multi.iv-hv-behind=d1`` or ``[multilane] iv_hv_behind = "d1"``, as Theorem 2 (ii) and
        the single-lane hunter's ``front_brake_limit``), not with its class's a_min; ``model.leader=hardest`` (a
        front vehicle outside the paper's model) keeps *lo*, the class limit."""
        if self.interp.get("model.leader") == "hardest":
            return lo
        behind = [k for k in range(self.n) if k != i and self.beta[k] == self.beta[i] and self.x[k] < self.x[i]]
        k = max(behind, key=lambda c: (self.x[c], -c)) if behind else None
        key = self.protocol.rule_key("multi", "iv", None, None if k is None else self.cls[k], self.interp)
        return max(lo, self.vu[i] + self.num(self.params.decel(self.protocol.rule(key).a)) * self.h)

    def yielded_to(self, i: int, c: int) -> bool:
        """Whether IV *i* yields to vehicle *c* of its C^Yield (``lane_change.yields_at``: with the gate
        ``Protocol.yield_gap`` only while the gap is at least the yield row ``multi.iv.yield`` at their speeds)."""
        if not lane_change.yield_gap_gated(self.protocol):
            return True
        behind = [k for k in range(self.n) if k != i and self.beta[k] == self.beta[i] and self.x[k] < self.x[i]]
        kb = max(behind, key=lambda k: (self.x[k], -k)) if behind else None
        key = self.protocol.rule_key("multi", "iv", self.cls[c], None if kb is None else self.cls[kb], self.interp,
                                     yielding=True)
        self.model(key)
        return lane_change.yields_at(self.protocol, self.x[c] - self.x[i] - self.dists[key](self.vx[i], self.vx[c]))

    def decide_hv(self, step: int, i: int, same: list[int], lo: float, hi: float, u: list[Any], drow: list[float],
                  mrow: list[float]) -> None:
        h = self.h
        state = self.fsm[i]
        key = lane_change.HV_ROWS_BY_STATE[state]
        nb = (hv_neighbours(self.x, self.beta, self.alpha[i], i,
                            hv_in_target(self.protocol, self.beta, self.alpha, self.fsm_prev, self.alpha[i]))
              if state == "processing" else None)
        followed: list[int] = []
        for role in lane_change.hv_followed(state):
            j = (min(same, key=lambda c: (self.x[c], c)) if same else None) if role == "j2" else \
                (nb.j1 if nb is not None else None)
            if j is not None and j not in followed:
                followed.append(j)
        self.keys_used[i].add(key)
        if not followed:
            a = accel_at(self.sc.leader.get(self.beta[i], ()), step)
            if a is None:
                a = _hv_command(self.sc, self.hv_policy, i, step, self.vu[i], None, None, lo, hi, None, self.exact,
                                self.params, h)
            u[i] = clamp(self.vu[i] + self.num(a) * h, lo, hi)
            return
        rule = self.hv_rules[key]
        ups: list[Any] = []
        worst = None
        for j in followed:
            gap = self.x[j] - self.x[i]
            if self.exact:
                ups.append(rule.max_speed_exact(self.vu[i], self.vx[j], gap))
            else:
                r = rule.max_speed(np.array([self.vu[i]]), np.array([self.vx[j]]), np.array([gap]))[0]
                ups.append(None if np.isnan(r) else float(r))
            d = self.hv_dist[key](self.vu[i], self.vx[j])
            if worst is None or float(gap - d) < float(worst[0]):  # which one the policy sees (float order)
                worst = (gap - d, d, j)
        assert worst is not None
        drow[i] = worst[1]
        mrow[i] = rmin([self.x[j] - self.x[i] - self.hv_dist[key](self.vu[i], self.vx[j]) for j in followed]) \
            if self.exact else worst[0]
        jb = worst[2]
        rule_up = None if any(r is None for r in ups) else min(ups)  # type: ignore[type-var]
        a = _hv_command(self.sc, self.hv_policy, i, step, self.vu[i], self.vx[jb], self.x[jb] - self.x[i], lo, hi,
                        rule_up, self.exact, self.params, h)
        cmd = clamp(self.vu[i] + self.num(a) * h, lo, hi)
        if rule_up is None:
            u[i] = lo
            self.tracker.event("hv-rule", step, i, worst[0], f"no speed keeps the HV rule {key}; braking maximally")
        else:
            u[i] = max(lo, min(cmd, rule_up))

    def decide_processing(self, step: int, i: int, u: list[Any], status: list[str], drow: list[Any],
                          mrow: list[Any]) -> None:
        """The first move of IV *i* in processing: the convex longitudinal part of MPC (15) (module docstring,
        item 4). In exact mode the move is an exact rational whose feasibility for c^j and c^l is decided for
        every point of the enclosures (``ball.Undecided`` stops the replay otherwise)."""
        ch = self.changes[i]
        v = self.vu[i]
        m = self.model_j
        lo, hi = m.bounds0(v)
        X, V = self.x, self.vx
        j = cj_of(self.protocol, self.interp, self.params, X, V, i, ch.sets.plus_i1)
        l_ = self.cl_of(i, ch, self.candidates(i, ch))
        margins: list[tuple[Any, Any]] = []
        if j is not None:
            d = self.dist_j(V[i], V[j])
            margins.append((X[j] - X[i] - d, d))
        if l_ is not None:
            d = self.dist_l(V[i]) if self.exact else float(self.ds_np(V[i]))
            margins.append((X[l_] - X[i] - d, d))
        if margins:
            mrow[i] = rmin([mm[0] for mm in margins])
            drow[i] = min(margins, key=lambda mm: float(mm[0]))[1]
        self.keys_used[i].add("lane.mpc15")
        upper = (self._upper_exact if self.exact else self._upper_float)(lo, hi, v, i, j, l_)
        if upper is None:
            u[i] = fallback_speed(self.fallback, v, m, self.params.iv.a_min)
            status[i] = f"infeasible:{self.fallback}"
            self.counts["infeasible"] += 1
            self.tracker.event("mpc-infeasible", step, i, mrow[i] if margins else self.num(-1),
                               f"MPC (15) infeasible (c^j={j}, c^l={l_}); {self.fallback}")
            return
        choice = self.sc.iv_choice
        if self.iv_move is not None:
            ref = j if j is not None else l_
            ctx = MoveContext(step, i, "lane.mpc15", v, None if ref is None else V[ref],
                              None if ref is None else X[ref] - X[i], lo, upper, self.exact)
            raw = self.num(self.iv_move(ctx))
            u[i] = clamp(raw, lo, upper)
            if u[i] != raw:
                self.counts["callback_clamped"] += 1
            status[i] = "callback"
        elif choice in ("brake", "min-feasible"):
            u[i], status[i] = lo, choice
        elif choice == "max-feasible":
            u[i], status[i] = upper, choice
        else:
            spec = self.sc.vehicles[i]
            desired = self.num(self.sc.desired_speed if self.sc.desired_speed is not None else spec.v)
            u[i], status[i] = clamp(desired, lo, upper), "mpc15"

    def _upper_float(self, lo: float, hi: float, v: float, i: int, j: int | None, l_: int | None) -> float | None:
        """u*, the largest feasible first move for c^j and c^l (floats, tolerance ``FLOAT_TOL``); None: none."""
        if lo > hi:
            return None
        X, V = self.x, self.vx
        upper = hi
        if j is not None:
            up = float(largest_first_move(self.model_j, np.array([v]), np.array([V[j]]), np.array([X[j] - X[i]]))[0])
            if math.isnan(up):
                return None
            upper = min(upper, up)
        if l_ is not None:
            up = self.fixed.largest(lo, hi, X[l_] - X[i])
            if math.isnan(up):
                return None
            upper = min(upper, up)
        return None if upper < lo else upper

    def _upper_exact(self, lo: Fraction, hi: Fraction, v: Fraction, i: int, j: int | None,
                     l_: int | None) -> Fraction | None:
        """u* in exact arithmetic: the largest first move found by exact bisection (``largest_true_exact``) that
        is feasible for c^j (MPC (5) margins, D0 with the lane-change a_min) and for c^l (the fixed-obstacle
        margins) at every point of the enclosures; None: MPC (15) is infeasible."""
        if lo > hi:
            return None
        X, V, m = self.x, self.vx, self.model_j
        preds = []
        if j is not None:
            gap_j, vj = X[j] - X[i], V[j]
            preds.append(lambda w: m.first_move_margin_exact(w, vj, gap_j) >= 0)
        if l_ is not None:
            gap_l = X[l_] - X[i]
            preds.append(lambda w: self.fixed.margin_exact(w, gap_l) >= 0)
        upper = hi
        for pred in preds:
            top = largest_true_exact(pred, lo, upper)
            if top is None:
                return None
            upper = top
        return upper

    def candidates(self, i: int, ch: _LaneChange) -> set[int]:
        """MPC (15)'s candidates for c^l: the frozen C+_I2 and C+_H (and, ``cstar=intended``, IVs ahead in
        processing towards the own lanes)."""
        X = self.x
        cand = set(ch.sets.plus_i2) | set(ch.sets.plus_h)
        if self.interp.get("cstar") == "intended":
            own = {self.beta[i], self.alpha[i]}
            cand |= {c for c in range(self.n) if c != i and self.cls[c] == "iv" and self.fsm[c] == "processing"
                     and X[i] <= X[c] and (self.alpha[c] in own or self.beta[c] in own)}
        return cand

    def cl_of(self, i: int, ch: _LaneChange, cand: set[int]) -> int | None:
        """c^l: the candidate with the smallest x; records whether C+_H has changed since the start."""
        X = self.x
        now_h = frozenset(c for c in range(self.n) if self.cls[c] == "hv" and X[i] <= X[c])
        if now_h != ch.plus_h_now:
            self.records[ch.record]["plus_h_changed"] = True
        return min(cand, key=lambda c: (X[c], c)) if cand else None

    # -- 6. monitors -----------------------------------------------------------------------------
    def occupied(self, i: int) -> set[int]:
        half = CAR_WIDTH_EXACT / 2 if self.exact else CAR_WIDTH / 2
        lo, hi = self.y[i] - half, self.y[i] + half
        return {ln for ln in (1, 0, -1) if lo < self.W * ln + self.W / 2 and hi > self.W * ln - self.W / 2}

    def monitors(self, step: int, mrow: list[float], prev_x: list[float] | None,
                 prev_occ: list[set[int]] | None) -> list[set[int]]:
        n = self.n
        occ = [self.occupied(i) for i in range(n)]
        reading = self.interp.get("safe")
        num = self.num
        L = num(self.params.vehicle_length or 0)
        thr = num(self.threshold)
        d_min = num(self.params.d_min)
        tol = 0 if self.exact else FLOAT_TOL
        col: list[Any] = [math.inf] * n
        gapm: list[Any] = [math.inf] * n
        for i in range(n):
            for j in range(n):
                if i == j or self.x[j] < self.x[i] or (self.x[j] == self.x[i] and j > i):
                    continue  # j is ahead of i (ties: lower index ahead)
                shared = bool(occ[i] & occ[j])
                dx = self.x[j] - self.x[i]
                if shared:
                    gapm[i] = rmin(gapm[i], dx - d_min)
                if reading == "length":
                    sep = separation_exact(self, i, j, L) if self.exact else separation(self, i, j, L)
                    col[i] = rmin(col[i], sep)
                elif shared:
                    col[i] = rmin(col[i], dx - thr)
                if shared and prev_x is not None and prev_occ is not None and occ[i] & occ[j] & prev_occ[i] & \
                        prev_occ[j] and (prev_x[j] - prev_x[i]) * dx < 0:
                    col[i] = rmin(col[i], -abs(dx))  # passed through each other in a shared lane
        for i in range(n):
            if col[i] < math.inf:
                bad = col[i] < 0 if self.strict else col[i] <= 0
                self.tracker.observe("collision", step, i, col[i], bad, "footprints overlap / gap below the safe "
                                                                         "reading")
            if gapm[i] < math.inf:
                self.tracker.observe("min-gap", step, i, gapm[i], gapm[i] < 0, "gap < d_min (shared lane)")
            if mrow[i] is not None and not (isinstance(mrow[i], float) and math.isnan(mrow[i])):
                self.tracker.observe("invariant", step, i, mrow[i], mrow[i] < -tol, "gap < rule distance")
        return occ

    # -- 5. motion -------------------------------------------------------------------------------
    def move(self, step: int, u: list[Any]) -> None:
        h = self.h
        for i in range(self.n):
            ui = u[i] if self.exact else float(u[i])
            if self.fsm[i] == "processing":
                omega = steering_rate(float(self.y[i]), float(self.theta[i]), float(self.target_y(i)), float(h))
                if self.exact:
                    # the turn rate is our steering profile's choice, applied as the exact rational of its float
                    s = step_unicycle_enclosed(UnicycleState(self.x[i], self.y[i], self.theta[i]), ui,
                                               Fraction(omega), h)
                    self.vx[i] = (s.x - self.x[i]) / h
                    self.x[i], self.y[i], self.theta[i] = s.x, s.y, s.theta
                    if self.interval_from is None and any(isinstance(z, Ball) for z in (s.x, s.y, s.theta)):
                        self.interval_from = step + 1
                else:
                    s = step_unicycle(UnicycleState(self.x[i], self.y[i], self.theta[i]), ui, omega, h)
                    self.vx[i] = (float(s.x) - self.x[i]) / h
                    self.x[i], self.y[i], self.theta[i] = float(s.x), float(s.y), float(s.theta)
                if abs(self.y[i] - self.target_y(i)) < Y_TOL and abs(self.theta[i]) < THETA_TOL:
                    self.y[i], self.theta[i] = self.target_y(i), self.num(0)
                    self.beta[i] = self.alpha[i]
                    self.finished.add(i)  # free from the next slot on; s(t-h) stays processing (``settle``)
                    self.done[i] = True
                    if i in self.changes:
                        self.records[self.changes.pop(i).record]["end_step"] = step + 1
                    else:
                        for r in reversed(self.records):
                            if r["vehicle"] == i and r["end_step"] is None:
                                r["end_step"] = step + 1
                                break
            else:
                self.x[i] = self.x[i] + ui * h
                self.vx[i] = ui
            self.vu[i] = ui

    def go(self) -> Trace:
        if not self.exact:
            return self._go()
        with precision():
            return self._go()

    def _go(self) -> Trace:
        t0 = time.perf_counter()
        sc, n = self.sc, self.n
        X: list[list[Any]] = []
        V: list[list[Any]] = []
        Y: list[list[Any]] = []
        TH: list[list[Any]] = []
        LN: list[list[int]] = []
        FSM: list[list[str]] = []
        D: list[list[Any]] = []
        M: list[list[Any]] = []
        ST: list[list[str]] = []
        prev_x: list[float] | None = None
        prev_occ: list[set[int]] | None = None
        arrays = (X, V, Y, TH, LN, FSM, D, M, ST)
        for step in range(sc.steps + 1):
            marks = (len(self.tracker.violations), len(self.records))
            try:
                self.settle()
                if step < sc.steps:
                    self.transitions(step)
                X.append(list(self.x))
                V.append(list(self.vx))
                Y.append(list(self.y))
                TH.append(list(self.theta))
                LN.append(list(self.beta))
                FSM.append(list(self.fsm))
                status = [""] * n
                drow, mrow = [math.nan] * n, [math.nan] * n
                u = self.decide(step, status, drow, mrow) if step < sc.steps else None
                D.append(drow)
                M.append(mrow)
                ST.append(status)
                occ = self.monitors(step, mrow, prev_x, prev_occ)
            except Undecided as exc:
                if not self.exact:
                    raise
                # this step cannot be decided on the enclosures: the replay covers steps 0..step-1
                for arr in arrays:
                    del arr[step:]
                del self.tracker.violations[marks[0]:]
                del self.records[marks[1]:]
                self.stop_at, self.undecided = step - 1, f"step {step}: {exc}"
                break
            prev_x, prev_occ = list(self.x), occ
            if u is None:
                break
            # the fsm change of a completed lane change takes effect in the next slot
            try:
                self.move(step, u)
            except Undecided as exc:
                if not self.exact:
                    raise
                self.stop_at, self.undecided = step, f"step {step} (motion): {exc}"
                break
            self.fsm_prev = list(self.fsm)
        rows = len(X)
        dt: Any = object if self.exact else float
        times = [self.params.h * s for s in range(rows)] if self.exact else [float(self.params.h) * s
                                                                             for s in range(rows)]
        trace = Trace(scenario=sc, times=np.array(times, dtype=dt),
                      x=np.array(X, dt), v=np.array(V, dt), y=np.array(Y, dt), theta=np.array(TH, dt),
                      lane=np.array(LN, dtype=int), fsm=np.array(FSM, dtype=object), distance=np.array(D, dt),
                      margin=np.array(M, dt), status=np.array(ST, dtype=object),
                      violations=self.tracker.violations, exact=self.exact)
        audit = audit_lane_changes(trace, self.protocol, self.params, self.interp)
        for chk in audit:
            if chk.holds is False:
                worst = rmin([m for m in chk.margins.values() if m is not None])  # exact (or enclosed)
                self.tracker.event("lane-change", chk.step, chk.vehicle, worst,
                                   f"lane change {chk.from_lane}->{chk.to_lane} started while "
                                   + ", ".join(chk.failed) + " failed")
        trace.violations = self.tracker.violations
        trace.meta = {
            "protocol": self.protocol.id, "protocol_hash": self.protocol.hash(), "interpretation": self.interp.label(),
            "params": self.params.name, "iv_choice": sc.iv_choice, "engine": "multilane",
            "rule_keys": [sorted(k) for k in self.keys_used], "min_margin": self.tracker.summary(),
            "counts": self.counts, "infeasible_reading": self.fallback, "seconds": time.perf_counter() - t0,
            "float_tolerance": FLOAT_TOL, "solver": "cvxpy" if self.reference else "fast", "steering": STEERING,
            "lane_changes": self.records,
            "blocked": {str(k): v for k, v in self.blocked.items()},
            "light_gated": {str(k): v for k, v in self.gated.items()},
            "still_waiting": [i for i in range(n) if self.fsm[i] == "wait"],
            "audit": [{"step": c.step, "vehicle": c.vehicle, "cls": c.cls, "holds": c.holds,
                       "margins": {k: None if m is None else float(m) for k, m in c.margins.items()}} for c in audit],
            "lemma2_reading": self.interp.get("lemma2.sign"), "velocity_in_trace": "speed along x (dx/h)",
            "exact": self.exact, "exact_until": (self.stop_at if self.stop_at is not None else sc.steps)
            if self.exact else None,
            "interval_from": self.interval_from, "undecided": self.undecided,
            "arithmetic": None if not self.exact else ("exact" if self.interval_from is None else
                                                       "exact rationals, ball enclosures from interval_from"),
        }
        return trace


@dataclass(frozen=True)
class _Leaders:
    """The followed vehicle of each IV this slot, in the shape ``engine._decide_ivs`` reads (``.leader``)."""

    leader: tuple[int | None, ...]


__all__ = ["CAR_WIDTH", "STEERING", "THETA_MAX", "run_multilane", "same_row", "steering_rate"]
