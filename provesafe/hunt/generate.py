"""The generate phase: Hypothesis draws the first scenarios of a property's search.

Every numeric field comes from the boundary/uniform mixture (``mixture.HypothesisChooser``); every drawn
case is kept with its genome (``genome.RecordingChooser``) as a seed of the margin climb (``climb``).
A violation found here is shrunk by Hypothesis, as before the climb existed.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from ..errors import ProvesafeError
from ..interpretations import Interpretation
from ..protocol import Protocol
from .climb import Individual, margin_of
from .evaluation import evaluate, truncated
from .genome import RecordingChooser
from .mixture import HypothesisChooser
from .outcome import PropertyHunt, count_simulation
from .space import ScenarioSpace
from .terms import Case

EXACT_CANDIDATES = 6
"""Failing cases kept for the exact re-check (the most shrunk last)."""


class _Violated(Exception):
    """Raised inside the Hypothesis test when the property is violated (Hypothesis shrinks it)."""


@dataclass
class _State:
    outcome: PropertyHunt
    deadline: float | None
    shrink_limit: int
    failures: list[Case] = field(default_factory=list)
    failing_keys: set[str] = field(default_factory=set)
    since_failure: int = 0
    stopping: str | None = None
    batch: bool = True
    pool: list[Individual] = field(default_factory=list)


@contextlib.contextmanager
def _no_local_constants() -> Iterator[None]:
    """Switch off Hypothesis' pool of constants mined from "local" modules for the hunt's own runs.

    Recent Hypothesis versions mix literals found in the source of every imported module outside
    site-packages into generation. For a seeded hunt that made the search depend on where provesafe
    is installed (a source checkout is local, an installed copy is not) and on which modules happened
    to be imported before (another report stage in the same process): same seed, different scenarios.
    The hunt's scenario space is defined by ``ScenarioSpace``, not by our source's literals, so the pool
    is emptied while the hunt runs and restored after. This uses a private Hypothesis name; where it
    does not exist (other versions), nothing is changed.
    """
    try:
        from hypothesis.internal.conjecture import providers as hp
    except ImportError:  # pragma: no cover - Hypothesis is a core dependency
        yield
        return
    original = getattr(hp, "_get_local_constants", None)
    local = getattr(hp, "_local_constants", None)
    cache: Any = getattr(getattr(hp, "CONSTANTS_CACHE", None), "cache", None)
    if original is None or local is None or not hasattr(cache, "clear"):
        yield
        return
    empty = type(local)(**{f: type(getattr(local, f))(**_sorted_set_key(getattr(local, f)))
                           for f in ("integers", "floats", "bytes", "strings")})
    cache.clear()
    hp._get_local_constants = lambda: empty  # type: ignore[attr-defined]
    try:
        yield
    finally:
        hp._get_local_constants = original  # type: ignore[attr-defined]
        cache.clear()


def _sorted_set_key(sorted_set: Any) -> dict[str, Any]:
    key = getattr(sorted_set, "key", None)
    return {} if key is None else {"key": key}



def _probe(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation, state: _State,
           data: Any) -> None:
    out = state.outcome
    recorder = RecordingChooser(HypothesisChooser(data))
    case = space.draw(recorder)
    if state.stopping is None and state.deadline is not None and time.perf_counter() > state.deadline:
        state.stopping = "wall-clock budget reached"
    if state.stopping is None and state.failures:
        state.since_failure += 1
        if state.since_failure > state.shrink_limit:
            state.stopping = f"shrink limit of {state.shrink_limit} simulations reached"
    if state.stopping is not None:
        # keep Hypothesis' view consistent: the same draws, no simulation; known failures still fail
        out.stopped = state.stopping
        if repr(case.scenario) in state.failing_keys:
            raise _Violated(prop)
        return
    out.examples += 1
    try:
        ev = evaluate(case, protocol, interp, batch=state.batch)
    except ProvesafeError as exc:
        out.errors += 1
        out.first_error = out.first_error or exc.paragraph()
        return
    except (ValueError, ArithmeticError, RuntimeError) as exc:
        out.errors += 1
        out.first_error = out.first_error or f"{exc.__class__.__name__}: {exc}"
        return
    count_simulation(out, case, ev, prop)
    if not state.failures:
        state.pool.append(Individual(tuple(recorder.genes), case, ev, margin_of(ev, prop)))
    if ev.violates(prop):
        if out.first_hit is None:
            out.first_hit = out.simulations
            out.first_hit_seconds = time.perf_counter() - out.started
        state.failures.append(truncated(case, ev, prop))
        state.failing_keys.add(repr(case.scenario))
        del state.failures[:-EXACT_CANDIDATES]
        raise _Violated(prop)




def hypothesis_examples(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation,
                        out: PropertyHunt, *, max_examples: int, seed: int, deadline: float | None,
                        shrink_limit: int, shrink: bool, batch: bool) -> tuple[list[Case], list[Individual]]:
    """One seeded Hypothesis run of at most *max_examples* scenarios for *prop* (generate, and shrink after
    a violation), counted into *out*; returns the failing cases (most shrunk last) and every screened
    case before the first failure with its genome (the climb's seeds)."""
    from hypothesis import HealthCheck, Phase, Verbosity, given, settings
    from hypothesis import seed as hseed
    from hypothesis import strategies as st
    from hypothesis.errors import HypothesisException

    state = _State(out, deadline, shrink_limit, batch=batch)
    phases = [Phase.generate] + ([Phase.shrink] if shrink else [])

    def test(data: Any) -> None:
        _probe(space, prop, protocol, interp, state, data)

    run = settings(database=None, max_examples=max_examples, phases=phases, deadline=None, derandomize=False,
                   report_multiple_bugs=False, print_blob=False, verbosity=Verbosity.quiet,
                   suppress_health_check=list(HealthCheck))(hseed(seed)(given(st.data())(test)))
    out.phases.append("generate")
    try:
        with _no_local_constants():
            run()
    except _Violated:
        if shrink:
            out.phases.append("shrink")
    except HypothesisException as exc:  # e.g. Flaky after an early stop: keep what was found
        out.stopped = (out.stopped or "") + f" (Hypothesis: {exc.__class__.__name__})"
        if state.failures and shrink:
            out.phases.append("shrink")
    return list(state.failures), state.pool
