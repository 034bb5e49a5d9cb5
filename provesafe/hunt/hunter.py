"""The hunter: Hypothesis-driven adversarial search for violations of the monitored properties.

``hunt`` runs, per property, the phases of ``phases.PHASES``: the stored counterexamples of the
protocol are replayed first (exactly); then the protocol-derived corner examples are screened; then
Hypothesis generates scenarios from ``ScenarioSpace``,
``hypothesis.target()`` climbs towards the smallest margin of the property, a failing scenario is
shrunk, the shrunk scenario is replayed in exact rational arithmetic, and only a confirmed
violation is written as a counterexample file.

Determinism: Hypothesis runs with ``database=None`` (the durable record is the JSON file) and a
fixed seed, so the same seed and ``max_examples`` give the same result. A wall-clock ``budget_s``
stops the search early and makes the result depend on the machine's speed (reported as
``deterministic = False``). The hunter never says "safe": when it finds nothing it says how much it
searched.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..errors import ProvesafeError, UnknownName, did_you_mean
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..sim.api import PROPERTIES, Segment, Trace
from .corners import corner_cases
from .counterexample import Counterexample, Found, ReplayResult, check_exact, first_violation, write_counterexample
from .mixture import HypothesisChooser
from .phases import ReplayPhase, replay_stored
from .score import batch_guides, batch_scores, guides, property_scores
from .space import ScenarioSpace
from .terms import DEFAULT_KINDS, MULTI_LANE_KINDS, Case

DEFAULT_PROPERTIES = ("collision", "min-gap", "invariant", "mpc-infeasible", "hv-rule")
"""The properties the single-lane scenario kinds can break (``lane-change`` needs multi-lane kinds: a
hunt over multi-lane kinds adds it)."""
DEFAULT_MAX_EXAMPLES = 200
DEFAULT_SHRINK_LIMIT = 300
EXACT_CANDIDATES = 6


def simulate(case: Case, protocol: Protocol, interp: Interpretation, *, exact: bool = False) -> Trace:
    """Run one case through the reference simulator (``provesafe.sim.run``)."""
    from .. import sim

    return sim.run(case.scenario, protocol, case.params, interp, exact=exact)


@dataclass
class Evaluation:
    """One float screening run of a case: per-property scores [m] and search guides, the properties
    its monitors saw violated, and which path ran it (``batch``: ``provesafe.sim.batch``;
    ``reference``: ``provesafe.sim.run``). Screening only: a violation counts once the exact replay
    confirms it."""

    case: Case
    path: str
    scores: dict[str, float]
    guides: dict[str, float]
    violated: frozenset[str]
    trace: Trace | None = None
    first_step: dict[str, int] = field(default_factory=dict)

    def violates(self, prop: str) -> bool:
        return prop in self.violated


def _clip_segments(segs: tuple[Segment, ...], steps: int) -> tuple[Segment, ...]:
    out: list[Segment] = []
    used = 0
    for seg in segs:
        if used >= steps:
            break
        out.append(Segment(seg.accel, min(seg.slots, steps - used)))
        used += seg.slots
    return tuple(out)


def truncated(case: Case, ev: Evaluation, prop: str) -> Case:
    """The case cut just after the first (float) violation of *prop*: the run up to that step is the
    same (the simulator is deterministic and causal), so the exact replay is shorter and the file
    smaller; segments are clipped to the new length."""
    step = ev.first_step.get(prop)
    sc = case.scenario
    if step is None or step + 1 >= sc.steps:
        return case
    steps = step + 1
    new = replace(sc, steps=steps, leader={k: _clip_segments(v, steps) for k, v in sc.leader.items()},
                  hv_actions={k: _clip_segments(v, steps) for k, v in sc.hv_actions.items()})
    return replace(case, scenario=new)


def batchable(case: Case) -> bool:
    """The case's kind and IV choice run on the batch path (solver-free choices, single lane)."""
    from ..sim.batch import supports

    return supports(case.scenario)


def evaluate_reference(case: Case, protocol: Protocol, interp: Interpretation) -> Evaluation:
    """Screen a case on the reference simulator (float mode)."""
    trace = simulate(case, protocol, interp)
    first: dict[str, int] = {}
    for w in trace.violations:
        first[w.property] = min(first.get(w.property, int(w.step)), int(w.step))
    return Evaluation(case, "reference", property_scores(trace, case.params, interp),
                      guides(trace, case.params, interp), frozenset(v.property for v in trace.violations), trace,
                      first)


def evaluate_many(cases: Sequence[Case], protocol: Protocol, interp: Interpretation, *,
                  batch: bool = True) -> list[Evaluation | None]:
    """Screen the batchable *cases* together on the batch path (grouped by params); the others are
    left as None for the caller to run on the reference simulator (``evaluate_reference``) when it
    needs them. batch=False: every entry is None."""
    from ..sim.batch import run_batch

    out: list[Evaluation | None] = [None] * len(cases)
    if not batch:
        return out
    by_params: dict[int, list[int]] = {}
    for k, case in enumerate(cases):
        if batchable(case):
            by_params.setdefault(id(case.params), []).append(k)
    for idx in by_params.values():
        p = cases[idx[0]].params
        res = run_batch([cases[k].scenario for k in idx], protocol, p, interp)
        for k, o in zip(idx, res.outcomes, strict=True):
            out[k] = Evaluation(cases[k], "batch", batch_scores(o, p, interp), batch_guides(o, p, interp),
                                frozenset(o.first), None, {q: w.step for q, w in o.first.items()})
    return out


SINGLE_CASE_BATCH_CHOICES = ("max-feasible",)
"""IV choices for which ONE case runs faster on the batch path than on the reference engine (measured in
benchmarks/hunt.py: at batch size 1 numpy's per-call overhead makes ``brake`` / ``min-feasible`` slower
than the engine's scalar float loop, while ``max-feasible`` gains from the grid-search shortcut)."""


def evaluate(case: Case, protocol: Protocol, interp: Interpretation, *, batch: bool = True) -> Evaluation:
    """Screen one case (inside Hypothesis): on the batch path when it supports the case and is the faster
    one for a single case (``SINGLE_CASE_BATCH_CHOICES``), else on the reference simulator."""
    use = batch and case.scenario.iv_choice in SINGLE_CASE_BATCH_CHOICES
    ev = evaluate_many([case], protocol, interp, batch=use)[0]
    return ev if ev is not None else evaluate_reference(case, protocol, interp)


@dataclass
class PropertyHunt:
    """The hunt for one property.

    status: ``new`` (a confirmed counterexample not stored before), ``known`` (a stored one
    reproduces, or the same one was re-found), ``none`` (nothing found within the budget),
    ``float-only`` (float runs violated it but no exact replay confirmed it).
    examples: scenarios Hypothesis generated (test calls, shrinking included); simulations, slots:
    simulator runs (batch_simulations of them on the batch screening path) and slots simulated;
    first_hit: the simulation count at the first (float) violation; best_margin: the smallest score
    reached [m].
    """

    property: str
    status: str = "none"
    examples: int = 0
    simulations: int = 0
    batch_simulations: int = 0
    slots: int = 0
    errors: int = 0
    first_error: str | None = None
    first_hit: int | None = None
    first_hit_seconds: float | None = None
    started: float = field(default_factory=time.perf_counter, repr=False)
    best_margin: float = math.inf
    best_kind: str | None = None
    counterexample: Counterexample | None = None
    replay: ReplayResult | None = None
    file: str | None = None
    phases: list[str] = field(default_factory=list)
    stopped: str | None = None
    seconds: float = 0.0
    message: str = ""

    def to_dict(self) -> dict[str, Any]:
        cx = self.counterexample
        return {"property": self.property, "status": self.status, "examples": self.examples,
                "simulations": self.simulations, "batch_simulations": self.batch_simulations, "slots": self.slots,
                "errors": self.errors,
                "first_error": self.first_error, "first_hit": self.first_hit,
                "first_hit_seconds": None if self.first_hit_seconds is None else round(self.first_hit_seconds, 3),
                "best_margin": self.best_margin if math.isfinite(self.best_margin) else None,
                "best_kind": self.best_kind, "file": self.file, "phases": self.phases, "stopped": self.stopped,
                "seconds": round(self.seconds, 3), "message": self.message,
                "counterexample": None if cx is None else cx.to_dict(self.replay)}


@dataclass
class HuntResult:
    """Everything a hunt did, per property, and the files it wrote."""

    protocol: str
    protocol_hash: str
    params: list[str]
    interpretation: str
    seed: int
    max_examples: int
    budget_s: float | None
    deterministic: bool
    scenario_kinds: tuple[str, ...]
    properties: dict[str, PropertyHunt]
    stored: ReplayPhase
    files_written: list[str]
    seconds: float
    phases_run: list[str]

    @property
    def examples(self) -> int:
        return sum(p.examples for p in self.properties.values())

    @property
    def simulations(self) -> int:
        return sum(p.simulations for p in self.properties.values())

    @property
    def slots(self) -> int:
        return sum(p.slots for p in self.properties.values())

    @property
    def new_violations(self) -> list[PropertyHunt]:
        return [p for p in self.properties.values() if p.status == "new"]

    @property
    def known_violations(self) -> list[PropertyHunt]:
        return [p for p in self.properties.values() if p.status == "known"]

    def to_dict(self) -> dict[str, Any]:
        return {"engine": "hunt", "protocol": self.protocol, "protocol_hash": self.protocol_hash,
                "params": self.params, "interpretation": self.interpretation, "seed": self.seed,
                "max_examples": self.max_examples, "budget_s": self.budget_s, "deterministic": self.deterministic,
                "scenario_kinds": list(self.scenario_kinds), "examples": self.examples,
                "simulations": self.simulations, "slots": self.slots, "seconds": round(self.seconds, 3),
                "phases_run": self.phases_run, "files_written": self.files_written,
                "stored": [s.to_dict() for s in self.stored.stored],
                "new": [p.property for p in self.new_violations], "known": [p.property for p in self.known_violations],
                "properties": {k: p.to_dict() for k, p in self.properties.items()}}

    def text(self) -> str:
        """A readable report; 'nothing found' always says how much was searched, never 'safe'."""
        lines = [f"hunt {self.protocol} (hash {self.protocol_hash}), params {', '.join(self.params)}, "
                 f"interpretation {self.interpretation}, seed {self.seed}, max {self.max_examples} examples per "
                 f"property" + (f", budget {self.budget_s:g} s (wall clock: not deterministic)"
                                if self.budget_s is not None else " (deterministic)")]
        if self.stored.stored:
            rep = sum(1 for s in self.stored.stored if s.result is not None and s.result.reproduces)
            bad = sum(1 for s in self.stored.stored if s.error)
            lines.append(f"replayed {len(self.stored.stored)} stored counterexample(s): {rep} reproduce"
                         + (f", {bad} malformed" if bad else ""))
        for p in self.properties.values():
            searched = (f"{p.examples} examples, {p.simulations} simulations, {p.slots:,} slots, kinds "
                        f"{', '.join(self.scenario_kinds)}")
            if p.status == "new":
                lines.append(f"  {p.property}: NEW violation, exactly replayed: {p.message} -> {p.file}")
            elif p.status == "known":
                lines.append(f"  {p.property}: known violation reproduces: {p.message}")
            elif p.status == "float-only":
                lines.append(f"  {p.property}: float runs violated it but the exact replay did not confirm it "
                             f"(not written); {searched}")
            else:
                best = f"{p.best_margin:.6g} m" if math.isfinite(p.best_margin) else "n/a"
                lines.append(f"  {p.property}: no violation found in {searched}; smallest margin reached {best}. "
                             "This is a bounded search, not evidence of safety.")
            if p.errors:
                lines.append(f"    {p.errors} scenario(s) could not be simulated; first: {p.first_error}")
            if p.stopped:
                lines.append(f"    stopped early: {p.stopped}")
        lines.append(f"{self.simulations} simulations ({self.slots:,} slots) in {self.seconds:.1f} s; files written: "
                     f"{len(self.files_written)}")
        return "\n".join(lines)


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


def _count(out: PropertyHunt, case: Case, ev: Any, prop: str) -> None:
    """Count one simulation of *case* into *out*: simulations, batch share, slots, smallest margin."""
    out.simulations += 1
    out.batch_simulations += ev.path == "batch"
    out.slots += case.scenario.steps
    score = ev.scores.get(prop, math.inf)
    if score < out.best_margin:
        out.best_margin, out.best_kind = score, case.kind


def _probe(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation, state: _State,
           data: Any) -> None:
    from hypothesis import target

    out = state.outcome
    case = space.draw(HypothesisChooser(data))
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
    _count(out, case, ev, prop)
    guide = ev.guides.get(prop)
    if guide is not None and math.isfinite(guide):
        target(guide, label=prop)
    if ev.violates(prop):
        if out.first_hit is None:
            out.first_hit = out.simulations
            out.first_hit_seconds = time.perf_counter() - out.started
        state.failures.append(truncated(case, ev, prop))
        state.failing_keys.add(repr(case.scenario))
        del state.failures[:-EXACT_CANDIDATES]
        raise _Violated(prop)


def run_corners(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation, out: PropertyHunt,
                limit: int, *, batch: bool = True) -> Case | None:
    """Screen the first *limit* corner cases in order (batchable ones together), counting simulations
    into *out* up to and including the first violation of *prop*; returns that case (None: no hit)."""
    cases = corner_cases(space)[:limit]
    screened = evaluate_many(cases, protocol, interp, batch=batch)
    for case, ev in zip(cases, screened, strict=True):
        out.examples += 1
        if ev is None:
            try:
                ev = evaluate_reference(case, protocol, interp)
            except (ProvesafeError, ValueError, ArithmeticError, RuntimeError) as exc:
                out.errors += 1
                out.first_error = out.first_error or f"{exc.__class__.__name__}: {exc}"
                continue
        _count(out, case, ev, prop)
        if ev.violates(prop):
            out.first_hit = out.simulations
            out.first_hit_seconds = time.perf_counter() - out.started
            return truncated(case, ev, prop)
    return None


def search_property(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation, *,
                    max_examples: int, seed: int, deadline: float | None = None,
                    shrink_limit: int = DEFAULT_SHRINK_LIMIT, shrink: bool = True,
                    batch: bool = True, corners: bool = True) -> tuple[PropertyHunt, list[Case]]:
    """The corner examples (``ScenarioSpace.corners``, at most half of *max_examples*), then one
    Hypothesis run (generate, target, shrink) for *prop* with the rest of the budget; returns the
    outcome and the last failing cases (most shrunk last; a corner hit is returned as it is: corners
    are readable already). batch: screen batchable cases on ``provesafe.sim.batch``."""
    from hypothesis import HealthCheck, Phase, Verbosity, given, settings
    from hypothesis import seed as hseed
    from hypothesis import strategies as st
    from hypothesis.errors import HypothesisException

    out = PropertyHunt(prop)
    n_corners = min(len(corner_cases(space)), max_examples // 2) if corners else 0
    if n_corners:
        hit = run_corners(space, prop, protocol, interp, out, n_corners, batch=batch)
        out.phases = ["corners"]
        if hit is not None:
            return out, [hit]
        max_examples = max(1, max_examples - n_corners)
    state = _State(out, deadline, shrink_limit, batch=batch)
    phases = [Phase.generate, Phase.target] + ([Phase.shrink] if shrink else [])

    def test(data: Any) -> None:
        _probe(space, prop, protocol, interp, state, data)

    run = settings(database=None, max_examples=max_examples, phases=phases, deadline=None, derandomize=False,
                   report_multiple_bugs=False, print_blob=False, verbosity=Verbosity.quiet,
                   suppress_health_check=list(HealthCheck))(hseed(seed)(given(st.data())(test)))
    out.phases += ["generate", "target"]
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
    return out, list(state.failures)


def _check_properties(properties: Sequence[str] | None) -> tuple[str, ...]:
    props = tuple(properties) if properties else DEFAULT_PROPERTIES
    for p in props:
        if p not in PROPERTIES:
            raise UnknownName(f"{p!r} is not a monitored property", field="property", value=p,
                              hint=did_you_mean(p, list(PROPERTIES)))
    return props


def hunt(protocol: Protocol, params: Params | Sequence[Params], interpretation: Interpretation | None = None, *,
         properties: Sequence[str] | None = None, max_examples: int = DEFAULT_MAX_EXAMPLES,
         budget_s: float | None = None, seed: int = 0, out_dir: str | Path | None = "counterexamples",
         scenario_kinds: Sequence[str] | None = None, max_steps: int | None = None,
         shrink_limit: int = DEFAULT_SHRINK_LIMIT, replay_known: bool = True, rehunt_known: bool = False,
         write: bool = True, plot: bool = True, batch: bool = True) -> HuntResult:
    """Hunt for violations of *properties* of *protocol* under *params* and *interpretation*.

    max_examples: generated scenarios per property (the deterministic budget); budget_s: a
    wall-clock cap [s] shared by the properties (then not deterministic); seed: Hypothesis seed;
    out_dir: where counterexamples are read (replay phase) and written (None: neither);
    scenario_kinds: subset of ``strategies.KINDS``; shrink_limit: simulations allowed after the first
    failure; rehunt_known: also search properties whose stored counterexample reproduces; batch:
    screen the cases the vectorised float path supports (``provesafe.sim.batch``: solver-free IV
    choices, single lane) on it, the others on the reference simulator. Either way a failing case
    is written only after its exact (Fraction) replay on the reference engine confirms it.
    """
    t0 = time.perf_counter()
    interp = interpretation or Interpretation()
    plist = [params] if isinstance(params, Params) else list(params)
    if not plist:
        raise UnknownName("no parameter set given", field="params")
    kinds = tuple(scenario_kinds) if scenario_kinds else DEFAULT_KINDS
    if not properties and any(k in MULTI_LANE_KINDS for k in kinds):
        properties = (*DEFAULT_PROPERTIES, "lane-change")
    props = _check_properties(properties)
    space = ScenarioSpace(protocol, tuple(plist), interp, kinds)
    if max_steps:
        space.max_steps = max_steps
    phases_run: list[str] = []
    stored = ReplayPhase()
    if out_dir is not None and replay_known:
        stored = replay_stored(protocol, plist, interp, out_dir, props)
        phases_run.append("replay")
    deadline = None if budget_s is None else t0 + budget_s
    results: dict[str, PropertyHunt] = {}
    for n, prop in enumerate(props):
        known = stored.known(prop)
        if known and not rehunt_known:
            ph = PropertyHunt(prop, status="known", phases=["replay"], file=known[0].path,
                              message=known[0].result.message if known[0].result else "")
            ph.counterexample, ph.replay = known[0].counterexample, known[0].result
            results[prop] = ph
            continue
        t1 = time.perf_counter()
        prop_deadline = None
        if deadline is not None:
            prop_deadline = t1 + max(0.0, deadline - t1) / (len(props) - n)
        ph, failures = search_property(space, prop, protocol, interp, max_examples=max_examples, seed=seed,
                                       deadline=prop_deadline, shrink_limit=shrink_limit, batch=batch)
        for phase in ph.phases:
            if phase not in phases_run:
                phases_run.append(phase)
        if failures:
            _confirm(ph, failures, protocol, interp, seed, out_dir if write else None, plot, phases_run)
        if ph.status == "float-only" and "generate" not in ph.phases and ph.examples < max_examples:
            # a corner hit the exact replay did not confirm (e.g. a float rounding at the boundary): search on
            # with Hypothesis for the rest of the budget, then confirm again
            more, failures = search_property(space, prop, protocol, interp, max_examples=max_examples - ph.examples,
                                             seed=seed, deadline=prop_deadline, shrink_limit=shrink_limit,
                                             batch=batch, corners=False)
            _merge(ph, more)
            for phase in more.phases:
                if phase not in phases_run:
                    phases_run.append(phase)
            if failures:
                _confirm(ph, failures, protocol, interp, seed, out_dir if write else None, plot, phases_run)
        ph.seconds = time.perf_counter() - t1
        results[prop] = ph
    return HuntResult(protocol.id, protocol.hash(), [p.name for p in plist], interp.name, seed, max_examples, budget_s,
                      budget_s is None, kinds, results, stored, [p.file for p in results.values()
                                                                  if p.status == "new" and p.file],
                      time.perf_counter() - t0, phases_run)


def _merge(ph: PropertyHunt, more: PropertyHunt) -> None:
    """Add a further search's counts to *ph* (the first hit stays the first one seen)."""
    for name in ("examples", "simulations", "batch_simulations", "slots", "errors"):
        setattr(ph, name, getattr(ph, name) + getattr(more, name))
    ph.first_error = ph.first_error or more.first_error
    if more.best_margin < ph.best_margin:
        ph.best_margin, ph.best_kind = more.best_margin, more.best_kind
    ph.phases += [p for p in more.phases if p not in ph.phases]
    ph.stopped = more.stopped or ph.stopped
    ph.status = "none"


def _confirm(ph: PropertyHunt, failures: list[Case], protocol: Protocol, interp: Interpretation, seed: int,
             out_dir: str | Path | None, plot: bool, phases_run: list[str]) -> None:
    """Exact re-check of the failing cases, most shrunk first; write the first confirmed one."""
    if "exact-check" not in phases_run:
        phases_run.append("exact-check")
    ph.phases.append("exact-check")
    for case in reversed(failures):
        rr = check_exact(protocol, case.params, interp, case.scenario, ph.property)
        if not rr.reproduces:
            continue
        hit = first_violation(rr.trace, ph.property) if rr.trace is not None else None
        cx = Counterexample(protocol.id, protocol.hash(), interp, case.params, ph.property, case.scenario,
                            rr.step or 0, rr.vehicle or 0, rr.margin, rr.margin_float or float("nan"),
                            hit.detail if hit else "",
                            Found("hunt", seed, "shrink" if "shrink" in ph.phases else "generate", ph.examples,
                                  case.kind), _protocol_file(protocol), margin_bounds=rr.margin_bounds)
        ph.counterexample, ph.replay, ph.message = cx, rr, rr.message
        if out_dir is None:
            ph.status = "new"
            return
        path = Path(out_dir) / cx.relative_path()
        if path.exists():
            ph.status, ph.file = "known", str(path)
            ph.message += " (the same counterexample is already stored)"
            return
        wr = write_counterexample(cx, out_dir, protocol=protocol, checked=rr, plot=plot)
        if "write" not in phases_run:
            phases_run.append("write")
        ph.phases.append("write")
        ph.status, ph.file = "new", str(wr.path)
        return
    ph.status = "float-only"
    ph.message = f"{len(failures)} failing float scenario(s) were not confirmed by the exact replay"


def _protocol_file(protocol: Protocol) -> str | None:
    """The variant file to record for a protocol that is neither built in nor shipped (else None)."""
    from ..protocols import BUILTIN, shipped_variants

    if protocol.id in BUILTIN or protocol.id in shipped_variants():
        return None
    return protocol.origin
