"""The exact replay of a certify counterexample: the claim's full state at a cell point, re-checked on the
original claim (with concrete parameters) in exact rational arithmetic."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from ..compile import exact_function
from ..params import fstr
from .margins import Problem


def replay(problem: Problem, point: tuple[Fraction, ...], label: str) -> dict[str, Any] | None:
    """The claim's full state at a cell point, re-checked on the original claim in exact arithmetic.

    Returns the counterexample record, or None when the replay does not confirm it.
    """
    names = list(problem.names)
    state: dict[str, Fraction] = {}
    for var, expr in problem.state.items():
        val = exact_function(expr, names)(*point)
        if not isinstance(val, Fraction):
            return None
        state[var] = val
    claim = problem.replay
    vnames = [s.name for s in claim.variables]  # type: ignore[attr-defined]
    args = [state[n] for n in vnames]
    for b in claim.constraints:
        val = exact_function(b.expr, vnames)(*args)
        if not isinstance(val, Fraction) or val < 0 or (b.strict and val == 0):
            return None
    margin = exact_function(claim.margins[label], vnames)(*args)
    if not isinstance(margin, Fraction) or margin >= 0:
        return None
    return {"state": {k: fstr(v) for k, v in state.items()},
            "state_float": {k: float(v) for k, v in state.items()},
            "margin": label, "value": fstr(margin), "value_float": float(margin),
            "replayed": "exact rational replay on the claim: every constraint holds and the margin is < 0"}
