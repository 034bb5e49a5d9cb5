"""The exact replay of a certify counterexample: the claim's full state at a cell point, re-checked on the
original claim (with concrete parameters) in exact rational arithmetic."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from ..compile import exact_function
from ..params import fstr
from .margins import Problem


class Replayer:
    """The exact evaluators ``replay`` needs for one problem, compiled once (the screen replays many points).

    Where every expression is polynomial with Max/Min/Abs (``exacteval.Batch``), the state, the constraints and
    the margins run as two straight-line programs in python-flint rationals (exact, like ``Fraction``, and about
    ten times faster); otherwise in ``compile.exact_function``'s ``Fraction`` closures. The record of a confirmed
    counterexample holds the same exact values either way (tests/certify/test_replay_batch.py)."""

    def __init__(self, problem: Problem) -> None:
        from ..exacteval import Batch

        names = list(problem.names)
        claim = problem.replay
        self.vnames = [s.name for s in claim.variables]  # type: ignore[attr-defined]
        self.state = [(var, exact_function(expr, names)) for var, expr in problem.state.items()]
        self.constraints = [(exact_function(b.expr, self.vnames), b.strict) for b in claim.constraints]
        self.margins = {k: exact_function(m, self.vnames) for k, m in claim.margins.items()}
        self._labels = list(claim.margins)
        self._state_batch = Batch.compile(list(problem.state.values()), names)
        self._claim_batch = Batch.compile([b.expr for b in claim.constraints] + list(claim.margins.values()),
                                          self.vnames)
        self._strict = [b.strict for b in claim.constraints]

    def __call__(self, point: tuple[Fraction, ...], label: str) -> dict[str, Any] | None:
        if self._state_batch is not None and self._claim_batch is not None:
            try:
                return self._batched(point, label)
            except ZeroDivisionError:  # a margin the closures would not reach (a constraint fails first)
                pass
        state: dict[str, Fraction] = {}
        for var, fn in self.state:
            val = fn(*point)
            if not isinstance(val, Fraction):
                return None
            state[var] = val
        args = [state[n] for n in self.vnames]
        for fn, strict in self.constraints:
            val = fn(*args)
            if not isinstance(val, Fraction) or val < 0 or (strict and val == 0):
                return None
        margin = self.margins[label](*args)
        if not isinstance(margin, Fraction) or margin >= 0:
            return None
        return _record(state, label, margin)

    def _batched(self, point: tuple[Fraction, ...], label: str) -> dict[str, Any] | None:
        assert self._state_batch is not None and self._claim_batch is not None
        state = dict(zip((var for var, _ in self.state), self._state_batch.values(*point), strict=True))
        vals = self._claim_batch.values(*(state[n] for n in self.vnames))
        for val, strict in zip(vals, self._strict, strict=False):
            if val < 0 or (strict and val == 0):
                return None
        margin = vals[len(self._strict) + self._labels.index(label)]
        if margin >= 0:
            return None
        return _record(state, label, margin)


def _record(state: dict[str, Fraction], label: str, margin: Fraction) -> dict[str, Any]:
    return {"state": {k: fstr(v) for k, v in state.items()},
            "state_float": {k: float(v) for k, v in state.items()},
            "margin": label, "value": fstr(margin), "value_float": float(margin),
            "replayed": "exact rational replay on the claim: every constraint holds and the margin is < 0"}


def replay(problem: Problem, point: tuple[Fraction, ...], label: str) -> dict[str, Any] | None:
    """The claim's full state at a cell point, re-checked on the original claim in exact arithmetic.

    Returns the counterexample record, or None when the replay does not confirm it.
    """
    return Replayer(problem)(point, label)
