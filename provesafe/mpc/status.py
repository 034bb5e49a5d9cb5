"""The one place where solver statuses become outcomes (DESIGN.md: "Solver statuses map onto these in one place").

An ``optimal`` answer is ``optimal`` (a feasible point was found), ``infeasible`` is ``infeasible``;
everything else -- ``optimal_inaccurate``, ``infeasible_inaccurate``, iteration limits, numerical
errors, statuses never seen before -- is ``unknown``. An inaccurate or failed solve is never read as
feasible nor as infeasible. Both cvxpy's status strings and Clarabel's native ``SolverStatus`` names
are understood.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from enum import Enum
from typing import Any


class Outcome(Enum):
    """What a solve tells us about the problem."""

    OPTIMAL = "optimal"        # solved: the returned point is (numerically) feasible and optimal
    INFEASIBLE = "infeasible"  # the solver proved primal infeasibility
    UNKNOWN = "unknown"        # anything else: inaccurate, failed, limits, unrecognised

    @property
    def feasible(self) -> bool:
        return self is Outcome.OPTIMAL


_TABLE: dict[str, Outcome] = {
    # cvxpy (cvxpy.settings status strings)
    "optimal": Outcome.OPTIMAL,
    "infeasible": Outcome.INFEASIBLE,
    # Clarabel native statuses (str(clarabel.SolverStatus.X))
    "solved": Outcome.OPTIMAL,
    "primalinfeasible": Outcome.INFEASIBLE,
}


@dataclass(frozen=True)
class SolveStatus:
    """A solver answer classified: ``outcome`` plus the solver's own status text (``raw``)."""

    outcome: Outcome
    raw: str
    solver: str = ""

    @property
    def feasible(self) -> bool:
        return self.outcome.feasible

    @property
    def label(self) -> str:
        """Short text for traces: ``optimal``, ``infeasible`` or ``unknown(<raw>)``."""
        if self.outcome is Outcome.UNKNOWN:
            return f"unknown({self.raw})"
        return self.outcome.value


def classify(status: Any, solver: str = "") -> SolveStatus:
    """Classify a cvxpy status string or a Clarabel ``SolverStatus`` (anything unrecognised: unknown)."""
    raw = str(status)
    key = raw.rsplit(".", 1)[-1].strip().lower()
    return SolveStatus(_TABLE.get(key, Outcome.UNKNOWN), raw, solver)


def solve_quietly(problem: Any, **options: Any) -> None:
    """``problem.solve(**options)`` for a cvxpy problem, without cvxpy's "Solution may be inaccurate" warning.

    An ``*_inaccurate`` status is mapped to UNKNOWN by :func:`classify` and every plan is re-checked, so the
    warning says nothing the result does not, and would only be noise on the user's terminal.
    """
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Solution may be inaccurate", category=UserWarning)
        problem.solve(**options)
