"""Monitors: the named properties of ``api.PROPERTIES``, evaluated on every state of a run.

* ``collision``: unsafe per the ``safe`` reading (``claims.safety``) -- ``positive-gap``: gap <= 0;
  ``min-gap``: gap < d_min; ``length``: gap <= vehicle_length (point positions, bumper-to-bumper length L);
* ``min-gap``: gap < d_min;
* ``invariant``: gap < the rule distance of the follower (Theorem 1/2's initial condition, with the
  row of the rule table that applies at that moment);
* ``mpc-infeasible``, ``hv-rule``, ``lane-change``: reported by the engine when they happen.

Margins are signed [m]: negative means violated (for ``collision`` with ``positive-gap`` the margin
is the gap itself; 0 is a violation). A violation is recorded when a run of violated steps starts;
``Tracker.summary`` gives, per property, the smallest margin seen (the hunter's target).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..ball import Undecided
from ..claims import safety
from ..interpretations import Interpretation
from ..params import Params
from .api import Violation


def collision_threshold(interp: Interpretation, params: Params) -> tuple[Any, bool]:
    """(threshold, strict): the gap is unsafe when gap <= threshold (strict=False) or < (strict=True); the
    predicate is ``claims.safety.collision`` (the ``safe`` reading is resolved there)."""
    pred = safety.collision(interp, params)
    return pred.threshold, pred.strict


@dataclass
class Tracker:
    """Collects violations (one per run of violated steps) and the worst margin per property."""

    violations: list[Violation] = field(default_factory=list)
    worst: dict[str, dict[str, Any]] = field(default_factory=dict)
    _active: set[tuple[str, int]] = field(default_factory=set)

    def observe(self, prop: str, step: int, vehicle: int, margin: Any, violated: bool, detail: str = "") -> None:
        best = self.worst.get(prop)
        if best is None or _below(margin, best["margin"]):
            self.worst[prop] = {"margin": margin, "step": step, "vehicle": vehicle}
        key = (prop, vehicle)
        if violated:
            if key not in self._active:
                self._active.add(key)
                self.violations.append(Violation(prop, step, vehicle, margin, detail))
        else:
            self._active.discard(key)

    def event(self, prop: str, step: int, vehicle: int, margin: Any, detail: str = "") -> None:
        """A one-off event (MPC infeasible, HV rule broken, lane change started unsafely)."""
        self.observe(prop, step, vehicle, margin, True, detail)
        self._active.discard((prop, vehicle))

    def summary(self) -> dict[str, dict[str, Any]]:
        return {k: {"margin": float(v["margin"]), "step": v["step"], "vehicle": v["vehicle"]}
                for k, v in self.worst.items()}


def _below(a: Any, b: Any) -> bool:
    """a < b, by the floats when enclosures (``ball.Ball``) overlap: only the worst-margin summary uses it."""
    try:
        return bool(a < b)
    except Undecided:
        return float(a) < float(b)


FLOAT_TOL = 1e-7
"""Float mode only: the invariant, the MPC feasibility test and the HV rule accept margins >= -FLOAT_TOL [m]
(solver and rounding noise); exact mode uses no tolerance. Collision and min-gap never use one."""


def gap_properties(tracker: Tracker, step: int, vehicle: int, gap: Any, distance: Any, *, threshold: Any,
                   strict: bool, d_min: Any, tol: Any = 0) -> None:
    """Observe collision, min-gap and invariant (with tolerance *tol*) for one follower at one step."""
    col = gap - threshold
    tracker.observe("collision", step, vehicle, col, col < 0 if strict else col <= 0, "gap below the safe reading")
    mg = gap - d_min
    tracker.observe("min-gap", step, vehicle, mg, mg < 0, "gap < d_min")
    inv = gap - distance
    tracker.observe("invariant", step, vehicle, inv, inv < -tol, "gap < rule distance")
