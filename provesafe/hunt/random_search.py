"""The baseline: uniform random search over the hunter's scenario space, with the same simulator.

Every dimension of ``ScenarioSpace.draw`` is drawn uniformly at random (``RandomChooser``: numbers
uniformly on their grid, never the hunter's special values; constructions such as "brake to rest"
replaced by the generic one), so the baseline samples exactly the space the hunter explores, without
corner examples, boundary preferences, targeting or shrinking. Used by
``benchmarks/hunt.py`` to measure how many simulations each needs to reach a first violation.

Draws are screened in chunks of ``batch_size``: the batchable ones together on the vectorised float
path (``provesafe.sim.batch``), the others one by one on the reference simulator, in draw order and
only up to the first violation, so the count of simulations to the first violation is exactly that
of a sequential search over the same draws. ``confirm=True`` replays the first violating draw in
exact rational arithmetic (a float screening hit is evidence of nothing by itself).
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass

from ..errors import ProvesafeError
from ..interpretations import Interpretation
from ..protocol import Protocol
from .choosers import RandomChooser
from .evaluation import Evaluation, evaluate_many, evaluate_reference
from .space import ScenarioSpace
from .terms import Case

DEFAULT_BATCH_SIZE = 64


@dataclass
class RandomSearchResult:
    """first_hit: the number of simulations up to and including the first violation (None: none in
    ``simulations``); seconds: wall-clock time to the first violation, exact confirmation excluded
    (or of the whole search);
    batch_simulations: how many of the simulations ran on the batch path; confirmed: the exact
    replay of the first hit reproduces it (None: not checked); errors: draws the simulator could
    not run (not counted as simulations, as in the hunter)."""

    property: str
    simulations: int
    slots: int
    first_hit: int | None
    seconds: float
    best_margin: float
    case: Case | None = None
    batch_simulations: int = 0
    confirmed: bool | None = None
    errors: int = 0
    first_error: str | None = None


def random_search(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation | None = None, *,
                  max_simulations: int = 1000, seed: int = 0, batch: bool = True,
                  batch_size: int = DEFAULT_BATCH_SIZE, confirm: bool = False) -> RandomSearchResult:
    """Draw scenarios uniformly until *prop* is violated (float screening) or *max_simulations* are spent."""
    interp = interp or Interpretation()
    chooser = RandomChooser(random.Random(seed))
    t0 = time.perf_counter()
    best = math.inf
    slots = 0
    n = 0
    on_batch = errors = 0
    first_error: str | None = None
    chunk = max(1, batch_size) if batch else 1
    while n < max_simulations:
        cases = [space.draw(chooser) for _ in range(min(chunk, max_simulations - n))]
        screened = evaluate_many(cases, protocol, interp, batch=batch)
        # the first batch hit bounds the reference runs needed in this chunk
        stop = next((k for k, ev in enumerate(screened) if ev is not None and ev.violates(prop)), len(cases))
        for k in range(stop + 1 if stop < len(cases) else len(cases)):
            ev: Evaluation | None = screened[k]
            if ev is None:
                try:
                    ev = evaluate_reference(cases[k], protocol, interp)
                except (ProvesafeError, ValueError, ArithmeticError, RuntimeError) as exc:
                    errors += 1
                    first_error = first_error or f"{exc.__class__.__name__}: {exc}"
                    continue
            else:
                on_batch += 1
            n += 1
            slots += cases[k].scenario.steps
            best = min(best, ev.scores.get(prop, math.inf))
            if ev.violates(prop):
                seconds = time.perf_counter() - t0  # to the first (float) hit, as the hunter's first_hit_seconds
                confirmed = _confirm(cases[k], prop, protocol, interp) if confirm else None
                return RandomSearchResult(prop, n, slots, n, seconds, best, cases[k], on_batch,
                                          confirmed, errors, first_error)
    return RandomSearchResult(prop, n, slots, None, time.perf_counter() - t0, best, None, on_batch, None, errors,
                              first_error)


def _confirm(case: Case, prop: str, protocol: Protocol, interp: Interpretation) -> bool:
    from .counterexample import check_exact

    return check_exact(protocol, case.params, interp, case.scenario, prop).reproduces
