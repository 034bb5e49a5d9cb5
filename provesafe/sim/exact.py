"""Exact replay: re-run a scenario in ``fractions.Fraction`` and compare it with a float run.

A violation seen only in floats is not a counterexample (COMMON rules); ``replay_exact`` re-runs the
whole simulation exactly (positions, speeds, IV and HV decisions, monitors) and ``confirm`` says which
of the float run's violated properties the exact run confirms.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from .api import Scenario, Trace, Violation


@dataclass
class Replay:
    """An exact trace and, when a float trace was given, the comparison with it.

    confirmed: properties violated in the exact run; float_only: violated in floats but not exactly;
    max_position_difference: max |x_float - x_exact| over the run [m]."""

    exact: Trace
    confirmed: list[str] = field(default_factory=list)
    float_only: list[str] = field(default_factory=list)
    max_position_difference: float | None = None

    @property
    def violations(self) -> list[Violation]:
        return self.exact.violations


def replay_exact(scenario: Scenario, protocol: Protocol, params: Params, interpretation: Interpretation | None = None,
                 *, float_trace: Trace | None = None, **callbacks: Any) -> Replay:
    """Run *scenario* exactly; compare with *float_trace* if given. callbacks: iv_move, hv_policy."""
    from . import run

    trace = run(scenario, protocol, params, interpretation, exact=True, **callbacks)
    out = Replay(trace)
    exact_props = sorted({v.property for v in trace.violations})
    out.confirmed = exact_props
    if float_trace is not None:
        float_props = sorted({v.property for v in float_trace.violations})
        out.float_only = [p for p in float_props if p not in exact_props]
        diff = 0.0
        for row_f, row_e in zip(float_trace.x, trace.x, strict=True):
            for a, b in zip(row_f, row_e, strict=True):
                diff = max(diff, abs(float(a) - float(Fraction(b))))
        out.max_position_difference = diff
    return out
