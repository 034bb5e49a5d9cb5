"""The reference simulator (Sections II-IV of the paper): single lane, platoons, multi-lane lane changes.

Public entry point: ``run(scenario, protocol, params, interpretation=None, *, exact=False, iv_move=None,
hv_policy=None) -> Trace`` (types in ``provesafe.sim.api``). Scenarios with more than one lane or a
lane-change request run on the multi-lane engine; the others on the single-lane engine.
"""

from __future__ import annotations

from typing import Any

from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from .api import PROPERTIES, Scenario, Segment, Trace, VehicleSpec, Violation
from .controllers import IVMove, MoveContext
from .drivers import HVContext, HVPolicy


def is_multilane(scenario: Scenario) -> bool:
    """More than one lane, or any lane-change request."""
    return len({s.lane for s in scenario.vehicles}) > 1 or any(s.target_lane is not None for s in scenario.vehicles)


def run(scenario: Scenario, protocol: Protocol, params: Params, interpretation: Interpretation | None = None, *,
        exact: bool = False, iv_move: IVMove | None = None, hv_policy: HVPolicy | None = None,
        **options: Any) -> Trace:
    """Simulate *scenario* under *protocol* and *params* (one reading of the ambiguities).

    exact: run in ``fractions.Fraction`` (positions, speeds, decisions and monitors exact; on the
    multi-lane engine the pose of a turning vehicle, eq. (1), is carried as rigorous ball enclosures,
    ``provesafe.ball``; an undecidable comparison ends the replay at ``trace.meta['exact_until']``).
    iv_move / hv_policy: adversary callbacks
    (``MoveContext`` -> speed, ``HVContext`` -> acceleration). options: ``solver`` (a FastMPC),
    ``reference=True`` (per-vehicle cvxpy solves).
    """
    if is_multilane(scenario):
        from .multilane import run_multilane

        return run_multilane(scenario, protocol, params, interpretation, exact=exact, iv_move=iv_move,
                             hv_policy=hv_policy, **options)
    from .engine import run_single_lane

    return run_single_lane(scenario, protocol, params, interpretation, exact=exact, iv_move=iv_move,
                           hv_policy=hv_policy, **options)


__all__ = ["PROPERTIES", "HVContext", "HVPolicy", "IVMove", "MoveContext", "Scenario", "Segment", "Trace",
           "VehicleSpec", "Violation", "is_multilane", "run"]
