"""A vectorised float simulator for SCREENING many single-lane scenarios at once (Section II).

``run_batch`` steps B single-lane scenarios together in numpy (state arrays of shape (B, n)) with
the semantics of the reference engine (``provesafe.sim.engine``, float mode), for the solver-free
IV choices of ``Scenario.iv_choice``:

* ``brake`` / ``min-feasible``: the maximal-braking plan's first move max(0, v + a h);
* ``max-feasible``: the largest feasible first move u* of MPC (5). MPC (5) is feasible iff the
  maximal-braking plan is, and the feasible first moves form [lower, u*]; u* is found on the
  model's own margin ``HorizonModel.first_move_margin_pre`` (the piece decomposition checked
  against ``claims.horizon_margins`` at build time) with the reference's grid search
  (``mpc.largest_true``) reproduced bit for bit at a fraction of the evaluations
  (``largest_feasible``): the transition is placed by u* in closed form (``IVModelBatch.root``: per
  horizon step a quadratic in the planned speed, valid while the braking continuation is unclipped),
  so the coarse rounds need no evaluation and the fine ones about two; misses gallop from the guess;

the HV rule driver (``drivers.HVRule``: the nominal driver or ``hv_actions`` segments, clipped
into the rule), the front vehicle's piecewise-constant ``Segment`` lists, and the monitors of
``monitors`` (collision per the ``safe`` reading, min-gap, invariant with ``FLOAT_TOL``,
mpc-infeasible, hv-rule). Every formula comes from the compiled protocol objects the engine uses
(``mpc.build_model``, ``drivers.hv_rule``); none is re-typed here.

It returns, per scenario, the first violation of each property (step, vehicle, margin [m]), the
number of violations, and the minimum margin per property (as ``Tracker.summary``), plus what the
hunter's search guides need (per-pair minimum gap). It is a float fast path for screening ONLY:
a violation it reports is evidence of nothing until ``provesafe.sim.exact.replay_exact`` (or the
hunter's exact check) confirms it in rational arithmetic.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np

from ..compile import numpy_function
from ..interpretations import Interpretation
from ..mpc import HorizonModel, build_model
from ..mpc.batched import IVModelBatch, largest_feasible
from ..params import Params
from ..protocol import Protocol
from .api import Scenario, Segment
from .controllers import fallback_speed
from .drivers import HVRule, hv_rule
from .monitors import FLOAT_TOL, collision_threshold
from .world import neighbours, platoon_flags, validate

SUPPORTED_CHOICES = ("brake", "min-feasible", "max-feasible")
"""IV choices the batch path simulates (``optimal`` needs the MPC solver: use ``provesafe.sim.run``)."""
BATCH_PROPERTIES = ("collision", "min-gap", "invariant", "mpc-infeasible", "hv-rule")
"""Properties the batch path monitors (single lane: no lane changes)."""
_STAGE = {"collision": (0, 0), "min-gap": (0, 1), "invariant": (0, 2), "hv-rule": (1, 0), "mpc-infeasible": (2, 0)}
"""Order of the reference engine's violation list within one step: monitors of the state (per
vehicle: collision, min-gap, invariant), then HV decisions, then IV decisions."""


@dataclass(frozen=True)
class BatchViolation:
    """A violation seen by the batch path: property, step, vehicle index, signed margin [m] (float)."""

    property: str
    step: int
    vehicle: int
    margin: float


@dataclass(frozen=True)
class MinMargin:
    """The smallest margin [m] of a property over the run, and where it was first reached."""

    margin: float
    step: int
    vehicle: int


@dataclass
class BatchOutcome:
    """What one scenario of a batch produced (float screening; see the module docstring).

    first: per violated property, its earliest violation (lowest step, then vehicle); counts: number
    of violations per property (one per run of violated steps, one per event, as ``Tracker``);
    min_margin: per property observed, the smallest margin (``Tracker.summary``); min_gap /
    gap0: per vehicle, the smallest and the initial gap to its leader [m] (None: front vehicle);
    class_margin: smallest gap - rule distance over the followers of class ``iv`` / ``hv`` [m];
    violations: every violation in the reference engine's order (only with ``record=True``).
    """

    scenario: Scenario
    first: dict[str, BatchViolation]
    counts: dict[str, int]
    min_margin: dict[str, MinMargin]
    min_gap: tuple[float | None, ...]
    gap0: tuple[float | None, ...]
    class_margin: dict[str, float]
    violations: list[BatchViolation] | None = None

    def violated(self, prop: str) -> bool:
        return prop in self.first

    @property
    def first_violation(self) -> BatchViolation | None:
        """The earliest violation of any property, in the reference engine's order."""
        if not self.first:
            return None
        return min(self.first.values(), key=lambda w: (w.step, _STAGE[w.property][0], w.vehicle,
                                                       _STAGE[w.property][1]))

    def summary(self) -> dict[str, dict[str, Any]]:
        """The minimum margins in the form of ``Tracker.summary`` (property -> margin, step, vehicle)."""
        return {k: {"margin": m.margin, "step": m.step, "vehicle": m.vehicle} for k, m in self.min_margin.items()}


@dataclass
class BatchRun:
    """The outcomes of ``run_batch`` in input order, and what the run cost."""

    outcomes: list[BatchOutcome]
    groups: int
    slots: int
    seconds: float
    meta: dict[str, Any] = field(default_factory=dict)


def unsupported_reason(scenario: Scenario) -> str | None:
    """Why the batch path cannot run *scenario* (None: it can): optimal choice, several lanes or a
    lane-change request (those run on the reference engines)."""
    if scenario.iv_choice not in SUPPORTED_CHOICES:
        return f"iv_choice {scenario.iv_choice!r} needs the MPC solver"
    if len({s.lane for s in scenario.vehicles}) > 1 or any(s.target_lane is not None for s in scenario.vehicles):
        return "multi-lane scenario"
    if any(lane != scenario.vehicles[0].lane for lane in scenario.leader) and len(scenario.leader) > 1:
        return "leader segments for several lanes"
    return None


def supports(scenario: Scenario) -> bool:
    """The batch path can simulate *scenario* (see ``unsupported_reason``)."""
    return unsupported_reason(scenario) is None


# --- compiled pieces ------------------------------------------------------------------------------
@dataclass(frozen=True)
class _Layout:
    """The structure shared by the scenarios of one group: classes, leaders and rule keys."""

    classes: tuple[str, ...]
    leader: tuple[int | None, ...]
    keys: tuple[str | None, ...]
    choice: str
    lane: int


def _layout(scenario: Scenario, protocol: Protocol, interp: Interpretation) -> _Layout:
    """Leaders and rule-table rows exactly as ``engine.run_single_lane`` determines them."""
    specs = scenario.vehicles
    classes = tuple(s.cls for s in specs)
    lane = [s.lane for s in specs]
    nb = neighbours([s.x for s in specs], lane)
    flags = platoon_flags(list(classes), [s.platoon for s in specs], nb)
    keys: list[str | None] = []
    for i in range(len(specs)):
        j, k = nb.leader[i], nb.follower[i]
        if j is None:
            keys.append(None)
        elif classes[i] == "hv":
            keys.append("single.hv")
        else:
            keys.append(protocol.rule_key("single", "iv", classes[j], None if k is None else classes[k], interp,
                                          platoon_with_hv_behind=flags[i]["hv_behind"]))
    return _Layout(classes, nb.leader, tuple(keys), scenario.iv_choice, specs[0].lane)


def _table(segment_lists: Sequence[tuple[Segment, ...]], steps: int) -> np.ndarray:
    """Commanded acceleration per row and step (NaN after the last segment) [m/s^2]."""
    out = np.full((len(segment_lists), max(steps, 1)), np.nan)
    for r, segs in enumerate(segment_lists):
        t = 0
        for seg in segs:
            if seg.slots <= 0:
                continue
            end = min(t + seg.slots, steps)
            if t < end:
                out[r, t:end] = float(Fraction(seg.accel))
            t += seg.slots
            if t >= steps:
                break
    return out


class _Monitor:
    """Batch ``monitors.Tracker``: per row and property the worst margin, first violation and count."""

    def __init__(self, rows: int, n: int, record: bool) -> None:
        self.worst = {p: np.full(rows, np.inf) for p in BATCH_PROPERTIES}
        self.worst_step = {p: np.full(rows, -1) for p in BATCH_PROPERTIES}
        self.worst_veh = {p: np.full(rows, -1) for p in BATCH_PROPERTIES}
        self.first_step = {p: np.full(rows, -1) for p in BATCH_PROPERTIES}
        self.first_veh = {p: np.full(rows, -1) for p in BATCH_PROPERTIES}
        self.first_margin = {p: np.full(rows, np.nan) for p in BATCH_PROPERTIES}
        self.count = {p: np.zeros(rows, dtype=np.int64) for p in BATCH_PROPERTIES}
        self.active = {p: np.zeros((rows, n), dtype=bool) for p in ("collision", "min-gap", "invariant")}
        self.any_active = {(p, i): False for p in ("collision", "min-gap", "invariant") for i in range(n)}
        self.record: list[list[tuple[int, int, int, int, int, float]]] | None = \
            [[] for _ in range(rows)] if record else None

    def _worst(self, prop: str, m: int, step: int, vehicle: int, margin: np.ndarray) -> None:
        w = self.worst[prop][:m]
        upd = margin < w
        np.copyto(w, margin, where=upd)
        np.copyto(self.worst_step[prop][:m], step, where=upd)
        np.copyto(self.worst_veh[prop][:m], vehicle, where=upd)

    def _new(self, prop: str, step: int, vehicle: int, margin: np.ndarray, new: np.ndarray) -> None:
        rows = np.flatnonzero(new)
        self.count[prop][rows] += 1
        fs = self.first_step[prop]
        firsts = rows[fs[rows] < 0]
        fs[firsts] = step
        self.first_veh[prop][firsts] = vehicle
        self.first_margin[prop][firsts] = margin[firsts]
        if self.record is not None:
            stage, rank = _STAGE[prop]
            for r in rows:
                self.record[r].append((step, stage, vehicle, rank, BATCH_PROPERTIES.index(prop), float(margin[r])))

    def observe(self, prop: str, m: int, step: int, vehicle: int, margin: np.ndarray, violated: np.ndarray) -> None:
        """A run-type property (collision, min-gap, invariant) of *vehicle* on rows [:m] at *step*."""
        self._worst(prop, m, step, vehicle, margin)
        key = (prop, vehicle)
        anyv = bool(violated.any())
        if not anyv and not self.any_active[key]:
            return
        act = self.active[prop][:m, vehicle]
        new = violated & ~act
        if new.any():
            self._new(prop, step, vehicle, margin, new)
        act[:] = violated
        self.any_active[key] = anyv

    def events(self, prop: str, step: int, vehicle: int, rows: np.ndarray, margin: np.ndarray, m: int) -> None:
        """One-off events (mpc-infeasible, hv-rule) of *vehicle* on the rows ``rows`` (mask over [:m])."""
        full = np.full(m, np.inf)
        full[rows] = margin[rows]
        self._worst(prop, m, step, vehicle, np.where(rows, full, np.inf))
        self._new(prop, step, vehicle, full, rows)


# --- the batch run ----------------------------------------------------------------------------------
def run_batch(scenarios: Sequence[Scenario], protocol: Protocol, params: Params,
              interpretation: Interpretation | None = None, *, record: bool = False) -> BatchRun:
    """Simulate *scenarios* (all ``supports``-ed) in float batches; outcomes in input order.

    Scenarios sharing classes, leaders, rule keys and IV choice are stepped together; record: also
    list every violation (for validation against the reference engine). Raises ``ValueError`` for an
    unsupported scenario (check with ``supports`` first) and ``InvalidScenario`` for a bad one.
    """
    t0 = time.perf_counter()
    interp = interpretation or Interpretation()
    groups: dict[_Layout, list[int]] = {}
    for idx, sc in enumerate(scenarios):
        validate(sc)
        reason = unsupported_reason(sc)
        if reason is not None:
            raise ValueError(f"scenario {sc.name!r}: the batch path cannot run it ({reason}); use provesafe.sim.run")
        groups.setdefault(_layout(sc, protocol, interp), []).append(idx)
    outcomes: list[BatchOutcome | None] = [None] * len(scenarios)
    for layout, members in groups.items():
        for idx, out in zip(members, _run_group(layout, [scenarios[i] for i in members], protocol, params, interp,
                                                record), strict=True):
            outcomes[idx] = out
    done = [o for o in outcomes if o is not None]
    return BatchRun(done, len(groups), sum(s.steps for s in scenarios), time.perf_counter() - t0,
                    {"protocol": protocol.id, "protocol_hash": protocol.hash(), "interpretation": interp.label(),
                     "params": params.name, "float_tolerance": FLOAT_TOL})


def _run_group(layout: _Layout, scs: list[Scenario], protocol: Protocol, params: Params, interp: Interpretation,
               record: bool) -> list[BatchOutcome]:
    order = sorted(range(len(scs)), key=lambda r: -scs[r].steps)  # active rows are always a prefix
    scs_sorted = [scs[r] for r in order]
    B, n = len(scs_sorted), len(layout.classes)
    steps = np.array([s.steps for s in scs_sorted])
    T = int(steps.max()) if B else 0
    h = float(params.h)
    x = np.array([[float(v.x) for v in s.vehicles] for s in scs_sorted])
    v = np.array([[float(vs.v) for vs in s.vehicles] for s in scs_sorted])
    classes = layout.classes
    leader = layout.leader
    followers = [i for i in range(n) if leader[i] is not None]
    fronts = [i for i in range(n) if leader[i] is None]
    N = params.horizon
    ivs: dict[int, IVModelBatch] = {}
    hv_dist: Callable[..., Any] | None = None
    rule: HVRule | None = None
    for i in followers:
        if classes[i] == "hv":
            if rule is None:
                rule = hv_rule(protocol, interp, params, "single.hv")
                hv_dist = numpy_function(build_model(protocol, "single.hv", interp, params, 1, cls="hv").distance,
                                         ["v", "vL"])
        else:
            model = build_model(protocol, layout.keys[i] or "", interp, params, N, cls="iv")
            if layout.choice == "max-feasible" and not model.monotone:
                raise ValueError(f"rule {model.rule_key}: the distance is not monotone in the own speed; "
                                 "max-feasible needs the solver")
            ivs[i] = IVModelBatch.build(model)
    dist: dict[int, Callable[..., Any]] = {i: (ivs[i].distance if i in ivs else hv_dist) for i in followers}  # type: ignore[misc]
    threshold, strict = collision_threshold(interp, params)
    thr, d_min = float(threshold), float(params.d_min)
    fallback = interp.get("infeasible")
    lead_acc = _table([s.leader.get(layout.lane, ()) for s in scs_sorted], T)
    hv_acc = {i: _table([s.hv_actions.get(i, ()) for s in scs_sorted], T)
              for i in range(n) if classes[i] == "hv" and any(i in s.hv_actions for s in scs_sorted)}
    desired = np.array([[float(s.desired_speed if s.desired_speed is not None else vs.v) for vs in s.vehicles]
                        for s in scs_sorted])
    limits = {i: (float(params.vehicle(classes[i]).a_min), float(params.vehicle(classes[i]).a_max),
                  float(params.vehicle(classes[i]).v_max)) for i in fronts}
    mon = _Monitor(B, n, record)
    min_gap = np.full((B, n), np.inf)
    gap0 = np.full((B, n), np.nan)
    inv_min = np.full((B, n), np.inf)
    # number of rows observed / decided at step t (rows sorted by steps, descending)
    neg = -steps
    for t in range(T + 1):
        m = int(np.searchsorted(neg, -t, side="right"))  # rows with steps >= t
        if m == 0:
            break
        xs, vs = x[:m], v[:m]
        # --- monitors of the state at step t (engine: observe) -----------------------------------
        for i in followers:
            j = leader[i]
            gap = xs[:, j] - xs[:, i]
            d = np.asarray(dist[i](vs[:, i], vs[:, j]), dtype=float)
            if t == 0:
                gap0[:m, i] = gap
            np.minimum(min_gap[:m, i], gap, out=min_gap[:m, i])
            col = gap - thr
            mon.observe("collision", m, t, i, col, col < 0 if strict else col <= 0)
            mg = gap - d_min
            mon.observe("min-gap", m, t, i, mg, mg < 0)
            inv = gap - d
            np.minimum(inv_min[:m, i], inv, out=inv_min[:m, i])
            mon.observe("invariant", m, t, i, inv, inv < -FLOAT_TOL)
        md = int(np.searchsorted(neg, -t, side="left"))  # rows with steps > t decide
        if md == 0 or t == T:
            continue
        xs, vs = x[:md], v[:md]
        u = np.full((md, n), np.nan)
        # --- front vehicles -------------------------------------------------------------------------
        for i in fronts:
            a_lo, a_hi, v_top = limits[i]
            vi = vs[:, i]
            lo = np.maximum(0.0, vi + a_lo * h)
            hi = np.minimum(v_top, vi + a_hi * h)
            a = lead_acc[:md, t]
            if classes[i] == "hv":
                a = np.where(np.isnan(a), _hv_accel(hv_acc, i, md, t, vi, desired[:md, i], params, h), a)
            u[:, i] = np.where(np.isnan(a), vi, np.maximum(lo, np.minimum(hi, vi + a * h)))
        # --- HVs with a leader (engine: _decide_hvs) ----------------------------------------------------
        for i in followers:
            if classes[i] != "hv":
                continue
            assert rule is not None
            j = leader[i]
            vi, vL, gap = vs[:, i], vs[:, j], xs[:, j] - xs[:, i]
            lo, hi = rule.bounds(vi)
            a = _hv_accel(hv_acc, i, md, t, vi, desired[:md, i], params, h)
            cmd = np.maximum(lo, np.minimum(hi, vi + a * h))
            ok = rule.margin(cmd, vL, gap) >= -FLOAT_TOL
            ui = cmd.copy()
            if not ok.all():
                need = np.flatnonzero(~ok)
                lo_n, vL_n, gap_n = lo[need], vL[need], gap[need]
                up = largest_feasible(lambda w: rule.margin(w, vL_n, gap_n), lo_n, hi[need])  # noqa: B023
                none = np.isnan(up)
                ui[need] = np.where(none, lo_n, np.maximum(lo_n, np.minimum(cmd[need], up)))
                if none.any():
                    rows = np.zeros(md, dtype=bool)
                    rows[need[none]] = True
                    mfull = np.full(md, np.inf)
                    mfull[need[none]] = rule.margin(lo_n[none], vL_n[none], gap_n[none])
                    mon.events("hv-rule", t, i, rows, mfull, md)
            u[:, i] = ui
        # --- IVs with a leader (engine: _decide_ivs) ----------------------------------------------------
        for i, ivm in ivs.items():
            j = leader[i]
            model = ivm.model
            vi, vL, gap = vs[:, i], vs[:, j], xs[:, j] - xs[:, i]
            lo = np.maximum(0.0, vi + ivm.lo_step)  # HorizonModel.bounds0, in arrays
            hi = np.minimum(ivm.v_max, vi + ivm.hi_step)
            lt, c0 = ivm.state(vL)
            nonempty = lo <= hi
            m0 = np.where(nonempty, ivm.margin(lo, gap, lt, c0), -1.0)
            infeasible = ~nonempty | ~(m0 >= -FLOAT_TOL)
            if layout.choice == "max-feasible":
                hi_c = np.where(nonempty, hi, lo)
                ui = largest_feasible(lambda w: ivm.margin(w, gap, lt, c0), lo, hi_c, f_lo=m0,  # noqa: B023
                                      root=ivm.root(gap, lt, c0),
                                      margin_rows=lambda w, r: ivm.margin(w, gap[r], lt[r], c0[r]))  # noqa: B023
                # feasible within FLOAT_TOL but margin(lo) < 0: the reference engine's u* is NaN there (its
                # IV then drives on NaN and no monitor fires); the batch path applies the braking move
                ui = np.where(np.isnan(ui), lo, ui)
            else:
                ui = lo
            if infeasible.any():
                ui = np.where(infeasible, _fallback(fallback, vi, model, params), ui)
                mon.events("mpc-infeasible", t, i, infeasible, m0, md)
            u[:, i] = ui
        x[:md] = xs + u * h
        v[:md] = u
    return _outcomes(scs, order, mon, min_gap, gap0, inv_min, layout, followers)


def _hv_accel(hv_acc: dict[int, np.ndarray], i: int, md: int, t: int, v: np.ndarray, desired: np.ndarray,
              params: Params, h: float) -> np.ndarray:
    """The HV's commanded acceleration: its ``hv_actions`` segment, else the nominal driver of
    ``drivers.nominal_accel`` (reach the desired speed as fast as the car allows) [m/s^2]."""
    vc = params.hv
    nominal = np.maximum(float(vc.a_min), np.minimum(float(vc.a_max), (desired - v) / h))
    if i not in hv_acc:
        return nominal
    seg = hv_acc[i][:md, t]
    return np.where(np.isnan(seg), nominal, seg)


def _fallback(action: str, v: np.ndarray, model: HorizonModel, params: Params) -> np.ndarray:
    """``controllers.fallback_speed`` for arrays: the speed an IV applies when MPC (5) is infeasible."""
    return fallback_speed(action, v, model, params.iv.a_min)  # type: ignore[no-any-return]


def _opt(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


def _outcomes(scs: list[Scenario], order: list[int], mon: _Monitor, min_gap: np.ndarray, gap0: np.ndarray,
              inv_min: np.ndarray, layout: _Layout, followers: list[int]) -> list[BatchOutcome]:
    out: list[BatchOutcome | None] = [None] * len(scs)
    n = len(layout.classes)
    for row, r in enumerate(order):
        first = {}
        counts = {}
        mins = {}
        for p in BATCH_PROPERTIES:
            if mon.first_step[p][row] >= 0:
                first[p] = BatchViolation(p, int(mon.first_step[p][row]), int(mon.first_veh[p][row]),
                                          float(mon.first_margin[p][row]))
            counts[p] = int(mon.count[p][row])
            if mon.worst_step[p][row] >= 0:
                mins[p] = MinMargin(float(mon.worst[p][row]), int(mon.worst_step[p][row]),
                                    int(mon.worst_veh[p][row]))
        cm = {}
        for cls in ("iv", "hv"):
            cols = [i for i in followers if layout.classes[i] == cls]
            cm[cls] = float(inv_min[row, cols].min()) if cols else math.inf
        mg = tuple(_opt(min_gap[row, i]) if i in followers else None for i in range(n))
        g0 = tuple(float(gap0[row, i]) if i in followers and not np.isnan(gap0[row, i]) else None for i in range(n))
        recs = None
        if mon.record is not None:
            recs = [BatchViolation(BATCH_PROPERTIES[pi], st, veh, mar)
                    for st, _, veh, _, pi, mar in sorted(mon.record[row], key=lambda e: e[:4])]
        out[r] = BatchOutcome(scs[r], first, counts, mins, mg, g0, cm, recs)
    return [o for o in out if o is not None]


__all__ = ["BATCH_PROPERTIES", "SUPPORTED_CHOICES", "BatchOutcome", "BatchRun", "BatchViolation", "MinMargin",
           "largest_feasible", "run_batch", "supports", "unsupported_reason"]
