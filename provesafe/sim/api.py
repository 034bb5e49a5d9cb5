"""The simulator's data contract: scenarios in, traces out.

Shared by the simulator (``provesafe.sim``), the hunter (``provesafe.hunt``) and the reports. A
``Scenario`` is everything needed to replay a run: parameters are given separately. Exact values
are ``Fraction``; the simulator runs in floats (fast) or in exact rationals (``exact=True``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

PROPERTIES = (
    "collision",          # gap <= 0 (or <= vehicle_length / footprint overlap, per the 'safe' reading)
    "min-gap",            # gap < d_min
    "invariant",          # the protocol's own initial condition (gap >= rule distance) fails
    "mpc-infeasible",     # an IV's MPC has no feasible solution
    "hv-rule",            # an HV could not keep to its rule
    "lane-change",        # a lane change started while protocol (i)-(iv) / HV (i)-(ii) did not hold
)


@dataclass(frozen=True)
class Segment:
    """A run of ``slots`` slots with a constant commanded acceleration ``accel`` [m/s^2].

    The commanded acceleration is clipped into the admissible range of the vehicle (eqs. (3)-(4))
    and, for an HV, into what its rule allows.
    """

    accel: Fraction
    slots: int


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle at the start: class ``iv``/``hv``, position x [m], speed v during the previous
    slot [m/s], lane (1, 0, -1), optional target lane and the slot its lane-change request is made,
    optional platoon id (consecutive IVs with the same id form a platoon; the front one is head)."""

    cls: str
    x: Fraction
    v: Fraction
    lane: int = 0
    target_lane: int | None = None
    request_at: int | None = None
    platoon: str | None = None


@dataclass(frozen=True)
class Scenario:
    """A replayable run: vehicles, number of slots, disturbances, and the IVs' choice of solution.

    leader: acceleration segments of the front vehicle of each lane (lane -> segments; a front
    vehicle without segments keeps its speed). hv_actions: vehicle index -> segments an adversary
    commands to that HV (clipped into its rule). iv_choice: ``optimal`` (MPC optimum),
    ``brake`` (maximal braking), ``max-feasible`` (the largest feasible first move) or
    ``min-feasible``. objective: Table I objective of the IVs (``follow``, ``join``, ``split``).
    """

    name: str
    vehicles: tuple[VehicleSpec, ...]
    steps: int
    leader: dict[int, tuple[Segment, ...]] = field(default_factory=dict)
    hv_actions: dict[int, tuple[Segment, ...]] = field(default_factory=dict)
    iv_choice: str = "optimal"
    objective: str = "follow"
    platoon_spacing: Fraction | None = None
    desired_speed: Fraction | None = None


@dataclass
class Violation:
    """A monitored property broken at ``step`` by ``vehicle`` (index) with signed ``margin`` [m]."""

    property: str
    step: int
    vehicle: int
    margin: Any
    detail: str = ""


@dataclass
class Trace:
    """What a run produced. Arrays are indexed [step, vehicle]; step 0 is the initial state.

    x, v, y, theta, lane: positions [m], speeds during the slot ending at that step [m/s], lateral
    position [m], heading [rad], lane; fsm: 'free'/'wait'/'processing'; distance: the rule distance
    each vehicle kept [m]; margin: gap - distance [m]; status: MPC outcome per IV and step.
    """

    scenario: Scenario
    times: Any
    x: Any
    v: Any
    y: Any = None
    theta: Any = None
    lane: Any = None
    fsm: Any = None
    distance: Any = None
    margin: Any = None
    status: Any = None
    violations: list[Violation] = field(default_factory=list)
    exact: bool = False
    meta: dict[str, Any] = field(default_factory=dict)
