"""The stepping loop of the single-lane simulator (Section II): slot length h, deterministic.

At each step t every vehicle chooses the speed u it holds over [t, t+h): the front vehicle of the
lane follows the scenario's leader segments (or keeps its speed); an HV keeps to its rule
(``drivers``); an IV applies a feasible first move of MPC (5) with the row of the rule table that
applies to it (``controllers``). Then x_{t+h} = x_t + u h (``kinematics.step_1d``) and v := u.
Monitors run on every state, step 0 included. ``exact=True`` runs everything in
``fractions.Fraction`` (positions, speeds, decisions, monitors).

Vehicle order in the lane is fixed by the initial positions (in a single lane nobody overtakes;
a vehicle passing its leader is a collision and is reported as such).
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

import numpy as np

from ..ball import Ball, certainly
from ..compile import exact_function, numpy_function, to_fraction
from ..interpretations import Interpretation
from ..kinematics import speed_bounds, step_1d
from ..mpc import FastMPC, HorizonModel, MPCState, Objective, build_model, largest_first_move, largest_first_move_exact
from ..params import Params
from ..protocol import Protocol
from .api import Scenario, Trace
from .controllers import IVMove, MoveContext, clamp, fallback_speed
from .drivers import HVContext, HVPolicy, HVRule, hv_rule, nominal_accel
from .monitors import FLOAT_TOL, Tracker, collision_threshold, gap_properties
from .world import accel_at, neighbours, platoon_flags, validate

DEFAULT_SPACING = Fraction(5, 2)
"""Intra-platoon spacing d of the join/maintain objective when the scenario gives none [m] (Section IV)."""
DEFAULT_ALPHA = 0.1
"""Discount factor alpha of Table I per slot (the paper gives no value)."""


@dataclass(eq=False)
class _Distance:
    """The rule distance D(v, vL) of one rule key, compiled for floats and exact rationals [m]."""

    fn: Callable[..., Any]
    ex: Callable[..., Any]

    def __call__(self, v: Any, vL: Any) -> Any:
        if isinstance(v, Fraction | Ball) or isinstance(vL, Ball):
            return to_fraction(self.ex(v, vL))
        return float(self.fn(float(v), float(vL)))


def _distance(model: HorizonModel) -> _Distance:
    return _Distance(numpy_function(model.distance, ["v", "vL"]), exact_function(model.distance, ["v", "vL"]))


_SOLVER = FastMPC()
_RUNS = itertools.count()
"""Run numbers: the warm-start keys (run, vehicle) of ``FastMPC.solve_batch`` (unique per run)."""


def shared_solver() -> FastMPC:
    """The process-wide fast MPC solver (its template and batch caches persist across runs)."""
    return _SOLVER


def run_single_lane(scenario: Scenario, protocol: Protocol, params: Params, interpretation: Interpretation | None,
                    *, exact: bool = False, iv_move: IVMove | None = None, hv_policy: HVPolicy | None = None,
                    solver: FastMPC | None = None, reference: bool = False) -> Trace:
    """Run a single-lane scenario (see the module docstring); ``reference`` solves MPC (5) per vehicle
    with the cvxpy reference instead of the batched fast path (for benchmarks and validation)."""
    validate(scenario)
    interp = interpretation or Interpretation()
    solver = solver or _SOLVER
    warm = ("single-lane", next(_RUNS))
    t_start = time.perf_counter()
    specs = scenario.vehicles
    n = len(specs)
    num: Callable[[Any], Any] = Fraction if exact else float
    h = params.h if exact else float(params.h)
    x = [num(s.x) for s in specs]
    v = [num(s.v) for s in specs]
    classes = [s.cls for s in specs]
    lane = [s.lane for s in specs]
    nb = neighbours(x, lane)
    flags = platoon_flags(classes, [s.platoon for s in specs], nb)
    N = params.horizon
    keys: list[str | None] = [None] * n
    models: list[HorizonModel | None] = [None] * n
    dist: list[_Distance | None] = [None] * n
    objectives: list[Objective | None] = [None] * n
    hv: HVRule = hv_rule(protocol, interp, params, "single.hv")
    spacing = float(scenario.platoon_spacing if scenario.platoon_spacing is not None else DEFAULT_SPACING)
    for i in range(n):
        j, k = nb.leader[i], nb.follower[i]
        if j is None:
            continue
        if classes[i] == "hv":
            keys[i] = "single.hv"
            dist[i] = _distance(build_model(protocol, "single.hv", interp, params, 1, cls="hv"))
            continue
        key = protocol.rule_key("single", "iv", classes[j], None if k is None else classes[k], interp,
                                platoon_with_hv_behind=flags[i]["hv_behind"])
        keys[i] = key
        models[i] = build_model(protocol, key, interp, params, N, cls="iv")
        dist[i] = _distance(models[i])  # type: ignore[arg-type]
        desired = scenario.desired_speed if scenario.desired_speed is not None else specs[i].v
        if flags[i]["member"]:
            kind = scenario.objective if scenario.objective in ("join", "maintain", "split") else "join"
            objectives[i] = Objective(kind, DEFAULT_ALPHA, spacing, 1.0, float(desired))
        else:
            objectives[i] = Objective("follow", DEFAULT_ALPHA, spacing, 1.0, float(desired))
    threshold, strict = collision_threshold(interp, params)
    threshold = num(threshold)
    d_min = num(params.d_min)
    tracker = Tracker()
    tol: Any = 0 if exact else FLOAT_TOL
    X, V, D, M = [], [], [], []
    status = [["" for _ in range(n)] for _ in range(scenario.steps + 1)]
    fallback = interp.get("infeasible")
    counts = {"solves": 0, "unknown": 0, "inexact": 0, "infeasible": 0, "callback_clamped": 0,
              "solver-disagrees": 0}

    def observe(step: int) -> None:
        drow, mrow = [], []
        for i in range(n):
            j = nb.leader[i]
            if j is None or dist[i] is None:
                drow.append(np.nan if not exact else None)
                mrow.append(np.nan if not exact else None)
                continue
            gap = x[j] - x[i]
            d = dist[i](v[i], v[j])  # type: ignore[misc]
            drow.append(d)
            mrow.append(gap - d)
            gap_properties(tracker, step, i, gap, d, threshold=threshold, strict=strict, d_min=d_min, tol=tol)
        X.append(list(x))
        V.append(list(v))
        D.append(drow)
        M.append(mrow)

    for step in range(scenario.steps):
        observe(step)
        u: list[Any] = [None] * n
        # --- front vehicles and HVs -------------------------------------------------------------
        hv_idx: list[int] = []
        for i in range(n):
            spec = specs[i]
            if nb.leader[i] is None:
                vc = params.vehicle(spec.cls)
                r = speed_bounds(v[i], num(vc.a_min), num(vc.a_max), num(vc.v_max), h)
                lo, hi = r.lower, r.upper
                a = accel_at(scenario.leader.get(spec.lane, ()), step)
                if a is None and spec.cls == "hv":
                    a = _hv_command(scenario, hv_policy, i, step, v[i], None, None, lo, hi, None, exact, params, h)
                u[i] = v[i] if a is None else clamp(v[i] + num(a) * h, lo, hi)
            elif spec.cls == "hv":
                hv_idx.append(i)
        if hv_idx:
            _decide_hvs(hv_idx, scenario, hv, hv_policy, step, x, v, u, nb, exact, params, h, tracker, num)
        # --- IVs ----------------------------------------------------------------------------------
        _decide_ivs(scenario, models, objectives, keys, step, x, v, u, nb, exact, params, iv_move, solver,
                    status[step], tracker, fallback, counts, num, reference, warm=warm)
        for i in range(n):
            x[i] = step_1d(x[i], u[i], h)
            v[i] = u[i]
    observe(scenario.steps)
    times = [params.h * s for s in range(scenario.steps + 1)]
    arr: Callable[[Any], Any] = (lambda a: np.array(a, dtype=object)) if exact else (lambda a: np.array(a, float))
    trace = Trace(
        scenario=scenario,
        times=np.array(times, dtype=object) if exact else np.array([float(t) for t in times]),
        x=arr(X), v=arr(V),
        y=np.array([[float(params.lane_width) * ln for ln in lane]] * (scenario.steps + 1)),
        theta=np.zeros((scenario.steps + 1, n)),
        lane=np.array([lane] * (scenario.steps + 1), dtype=int),
        fsm=np.array([["free"] * n] * (scenario.steps + 1), dtype=object),
        distance=np.array(D, dtype=object) if exact else np.array(D, dtype=float),
        margin=np.array(M, dtype=object) if exact else np.array(M, dtype=float),
        status=np.array(status, dtype=object),
        violations=tracker.violations,
        exact=exact,
        meta={"protocol": protocol.id, "protocol_hash": protocol.hash(), "interpretation": interp.label(),
              "params": params.name, "iv_choice": scenario.iv_choice, "rule_keys": keys,
              "objectives": [None if o is None else o.kind for o in objectives],
              "min_margin": tracker.summary(), "counts": counts, "infeasible_reading": fallback,
              "seconds": time.perf_counter() - t_start, "float_tolerance": float(tol),
              "solver": "cvxpy" if reference else "fast"},
    )
    return trace


def _hv_command(scenario: Scenario, policy: HVPolicy | None, i: int, step: int, v: Any, vL: Any, gap: Any,
                lo: Any, hi: Any, rule_upper: Any, exact: bool, params: Params, h: Any) -> Any:
    """The commanded acceleration of HV *i* (policy, then hv_actions segments, then the nominal driver)."""
    if policy is not None:
        a = policy(HVContext(step, i, v, vL, gap, lo, hi, rule_upper, exact))
        if a is not None:
            return Fraction(a) if exact else float(a)
    if i in scenario.hv_actions:
        a = accel_at(scenario.hv_actions[i], step)
        if a is not None:
            return a if exact else float(a)
    spec = scenario.vehicles[i]
    desired = scenario.desired_speed if scenario.desired_speed is not None else spec.v
    vc = params.hv
    if exact:
        return nominal_accel(v, Fraction(desired), vc.a_min, vc.a_max, h)
    return nominal_accel(float(v), float(desired), float(vc.a_min), float(vc.a_max), h)


def _decide_hvs(idx: list[int], scenario: Scenario, rule: HVRule, policy: HVPolicy | None, step: int,
                x: list[Any], v: list[Any], u: list[Any], nb: Any, exact: bool, params: Params, h: Any,
                tracker: Tracker, num: Callable[[Any], Any]) -> None:
    vL = [v[nb.leader[i]] for i in idx]
    gap = [x[nb.leader[i]] - x[i] for i in idx]
    bounds = [rule.bounds(v[i]) for i in idx]

    def upper_rule(sel: list[int]) -> list[Any]:
        if exact:
            return [rule.max_speed_exact(v[idx[j]], vL[j], gap[j]) for j in sel]
        res = rule.max_speed(np.array([v[idx[j]] for j in sel], float), np.array([vL[j] for j in sel], float),
                             np.array([gap[j] for j in sel], float))
        return [None if np.isnan(r) else float(r) for r in res]

    rule_up: list[Any] = [None] * len(idx)
    known = [False] * len(idx)
    if policy is not None:
        rule_up = upper_rule(list(range(len(idx))))
        known = [True] * len(idx)
    cmd = []
    for j, i in enumerate(idx):
        lo, hi = bounds[j]
        lo, hi = (num(lo), num(hi)) if exact else (float(lo), float(hi))
        a = _hv_command(scenario, policy, i, step, v[i], vL[j], gap[j], lo, hi, rule_up[j] if known[j] else None,
                        exact, params, h)
        cmd.append(clamp(v[i] + a * h, lo, hi))
    if exact:
        ok = [certainly(lambda: rule.margin_exact(cmd[j], vL[j], gap[j]) >= 0)  # noqa: B023
              for j in range(len(idx))]
    else:
        ok = list(rule.margin(np.array(cmd, float), np.array(vL, float), np.array(gap, float)) >= -FLOAT_TOL)
    need = [j for j in range(len(idx)) if not ok[j] and not known[j]]
    if need:
        for j, r in zip(need, upper_rule(need), strict=True):
            rule_up[j] = r
            known[j] = True
    for j, i in enumerate(idx):
        lo = num(bounds[j][0]) if exact else float(bounds[j][0])
        if ok[j]:
            u[i] = cmd[j]
        elif rule_up[j] is None:
            u[i] = lo
            m = rule.margin_exact(lo, vL[j], gap[j]) if exact else float(rule.margin(lo, vL[j], gap[j]))
            tracker.event("hv-rule", step, i, m, "no speed keeps the HV rule; braking maximally")
        else:
            u[i] = max(lo, min(cmd[j], rule_up[j]))


def _decide_ivs(scenario: Scenario, models: list[HorizonModel | None], objectives: list[Objective | None],
                keys: list[str | None], step: int, x: list[Any], v: list[Any], u: list[Any], nb: Any, exact: bool,
                params: Params, iv_move: IVMove | None, solver: FastMPC, status: list[str], tracker: Tracker,
                fallback: str, counts: dict[str, int], num: Callable[[Any], Any], reference: bool,
                warm: Any = None) -> None:
    """The IVs' moves of one slot (MPC (5) per ``scenario.iv_choice`` or the ``iv_move`` callback). warm: a
    hashable naming the run; with it the fast solver is given the keys (warm, vehicle) to warm-start from
    the previous slot's answers (``FastMPC.solve_batch``)."""
    choice = scenario.iv_choice
    feasible: list[int] = []
    for i, model in enumerate(models):
        if model is None or u[i] is not None:
            continue
        j = nb.leader[i]
        lo, hi = model.bounds0(v[i])
        gap = x[j] - x[i]
        if lo <= hi:
            m0 = (model.first_move_margin_exact(lo, v[j], gap) if exact
                  else model.first_move_margin_float(lo, v[j], gap))
        else:
            m0 = num(-1)
        if lo > hi or m0 < (0 if exact else -FLOAT_TOL):
            u[i] = fallback_speed(fallback, v[i], model, params.iv.a_min)
            status[i] = f"infeasible:{fallback}"
            counts["infeasible"] += 1
            tracker.event("mpc-infeasible", step, i, m0, f"MPC (5) infeasible ({keys[i]}); {fallback}")
            continue
        feasible.append(i)
    if not feasible:
        return
    need_upper = iv_move is not None or choice == "max-feasible"
    upper: dict[int, Any] = {}
    if need_upper:
        if exact:
            for i in feasible:
                j = nb.leader[i]
                upper[i] = largest_first_move_exact(models[i], v[i], v[j], x[j] - x[i])  # type: ignore[arg-type]
        else:
            by_model: dict[int, list[int]] = {}
            for i in feasible:
                by_model.setdefault(id(models[i]), []).append(i)
            for group in by_model.values():
                m = models[group[0]]
                ups = largest_first_move(m, np.array([v[i] for i in group], float),  # type: ignore[arg-type]
                                         np.array([v[nb.leader[i]] for i in group], float),
                                         np.array([x[nb.leader[i]] - x[i] for i in group], float))
                for i, r in zip(group, ups, strict=True):
                    # NaN: the braking move is feasible only within the float tolerance; u* is then the
                    # braking move itself (never a NaN speed, which no monitor would catch)
                    upper[i] = (float(r) if np.isfinite(r)
                                else models[i].bounds0(v[i])[0])  # type: ignore[union-attr]
    if iv_move is not None:
        for i in feasible:
            j = nb.leader[i]
            model = models[i]
            assert model is not None
            lo, _ = model.bounds0(v[i])
            ctx = MoveContext(step, i, keys[i] or "", v[i], v[j], x[j] - x[i], lo, upper[i], exact)
            raw = iv_move(ctx)
            val = Fraction(raw) if exact else float(raw)
            u[i] = clamp(val, lo, upper[i])
            if u[i] != val:
                counts["callback_clamped"] += 1
            status[i] = "callback"
        return
    if choice in ("brake", "min-feasible"):
        for i in feasible:
            u[i] = models[i].bounds0(v[i])[0]  # type: ignore[union-attr]
            status[i] = choice
        return
    if choice == "max-feasible":
        for i in feasible:
            u[i] = upper[i]
            status[i] = choice
        return
    # optimal: one batched solve (floats), then exact re-check in exact mode
    requests = []
    for i in feasible:
        j = nb.leader[i]
        requests.append((models[i], objectives[i], MPCState(float(v[i]), float(v[j]), float(x[j] - x[i]))))
    if reference:
        from ..mpc import solve_mpc_cvxpy

        results = [solve_mpc_cvxpy(m, o, s) for m, o, s in requests]  # type: ignore[arg-type]
    else:
        warm_keys = None if warm is None else [(warm, i) for i in feasible]
        results = (solver.solve_batch(requests) if warm_keys is None  # type: ignore[arg-type]
                   else solver.solve_batch(requests, warm_keys))  # type: ignore[arg-type]
    counts["solves"] += len(results)
    for i, res in zip(feasible, results, strict=True):
        model = models[i]
        assert model is not None
        if not res.feasible or res.first is None:
            # every vehicle here passed the braking-plan check (exact in exact mode), so MPC (5) IS feasible
            # (it is feasible iff the maximal-braking plan is): a solver that says otherwise disagrees with the
            # exact check. That is a solver finding, recorded, not an `mpc-infeasible` violation; the IV then
            # applies the braking move, which is feasible.
            counts["unknown" if res.status.outcome.value == "unknown" else "solver-disagrees"] += 1
            lo, _ = model.bounds0(v[i])
            u[i] = lo
            status[i] = f"{res.status.label}:solver-disagrees:brake"
            continue
        if exact:
            j = nb.leader[i]
            lo, hi = model.bounds0(v[i])
            first = Fraction(res.first)
            if lo <= first <= hi and certainly(lambda: model.first_move_margin_exact(  # noqa: B023
                    first, v[j], x[j] - x[i]) >= 0):  # noqa: B023
                u[i] = first
                status[i] = "optimal"
            else:
                # the float optimum is not exactly feasible (it lies on the boundary up to rounding). MPC (5) IS
                # feasible here (the braking plan passed the exact check), and for a monotone model its feasible
                # first moves are exactly [lo, u*]: apply the exactly feasible first move nearest to the float
                # optimum (a feasible solution, as the theorems allow); otherwise the ``infeasible`` reading.
                counts["inexact"] += 1
                ustar = (largest_first_move_exact(model, v[i], v[j], x[j] - x[i]) if model.monotone and lo <= hi
                         else None)
                if ustar is not None:
                    u[i] = max(lo, min(first, hi, ustar))
                    status[i] = "inexact:nearest-feasible"
                else:
                    u[i] = fallback_speed(fallback, v[i], model, params.iv.a_min)
                    status[i] = f"inexact:{fallback}"
        else:
            u[i] = min(max(res.first, model.bounds0(v[i])[0]), model.bounds0(v[i])[1])
            status[i] = "optimal"
