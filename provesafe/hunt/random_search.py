"""The baseline: uniform random search over the hunter's scenario space, with the same simulator.

Every choice of ``ScenarioSpace.draw`` is made uniformly at random (``RandomChooser``), so the
baseline explores exactly the space the hunter explores, without targeting or shrinking. Used by
``benchmarks/hunt.py`` to measure how many simulations each needs to reach a first violation.
"""

from __future__ import annotations

import math
import random
import time
from dataclasses import dataclass

from ..interpretations import Interpretation
from ..protocol import Protocol
from .hunter import simulate
from .score import property_scores, violated
from .strategies import Case, RandomChooser, ScenarioSpace


@dataclass
class RandomSearchResult:
    """first_hit: the number of simulations up to and including the first violation (None: none in
    ``simulations``); seconds: wall-clock time to the first violation (or of the whole search)."""

    property: str
    simulations: int
    slots: int
    first_hit: int | None
    seconds: float
    best_margin: float
    case: Case | None = None


def random_search(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation | None = None, *,
                  max_simulations: int = 1000, seed: int = 0) -> RandomSearchResult:
    """Draw scenarios uniformly until *prop* is violated (float run) or *max_simulations* are spent."""
    interp = interp or Interpretation()
    chooser = RandomChooser(random.Random(seed))
    t0 = time.perf_counter()
    best = math.inf
    slots = 0
    for n in range(1, max_simulations + 1):
        case = space.draw(chooser)
        trace = simulate(case, protocol, interp)
        slots += case.scenario.steps
        best = min(best, property_scores(trace, case.params, interp).get(prop, math.inf))
        if violated(trace, prop):
            return RandomSearchResult(prop, n, slots, n, time.perf_counter() - t0, best, case)
    return RandomSearchResult(prop, max_simulations, slots, None, time.perf_counter() - t0, best)
