"""The hunter: adversarial search for violations of the monitored properties, steered by their margins.

``hunt`` runs, per property, the phases of ``phases.PHASES``: the stored counterexamples of the
protocol are replayed first (exactly); then a few protocol-derived corner examples are screened; then
Hypothesis generates scenarios from ``ScenarioSpace`` (``generate``); from those, the margin climb
(``climb``) draws neighbours of the scenarios that came closest to violating the property; a failing
scenario is shrunk (by Hypothesis when Hypothesis found it, by ``shrink`` otherwise), replayed in
exact rational arithmetic, and only a confirmed violation is written as a counterexample file.

Budget (``max_examples`` screening runs per property, shrinking apart): ``CORNER_SHARE`` of it for the
corners, ``SEED_SHARE`` for Hypothesis' examples, the rest for the climb.

Determinism: Hypothesis runs with ``database=None`` (the durable record is the JSON file) and a
fixed seed, and the climb's random choices come from the same seed, so the same seed and
``max_examples`` give the same result. A wall-clock ``budget_s`` stops the search early and makes the
result depend on the machine's speed (reported as ``deterministic = False``). The hunter never says
"safe": when it finds nothing it says how much it searched.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import ProvesafeError, UnknownName, did_you_mean
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..sim.api import PROPERTIES
from .climb import Individual, climb, margin_of
from .corners import corner_draws
from .counterexample import Counterexample, Found, check_exact, first_violation, write_counterexample
from .evaluation import evaluate_many, evaluate_reference, truncated
from .generate import EXACT_CANDIDATES, hypothesis_examples
from .outcome import HuntResult, PropertyHunt, count_simulation, merge
from .phases import ReplayPhase, replay_stored
from .shrink import shrink_hit
from .space import ScenarioSpace
from .terms import DEFAULT_KINDS, IV_CHOICES, MULTI_LANE_KINDS, Case

DEFAULT_PROPERTIES = ("collision", "min-gap", "invariant", "mpc-infeasible", "hv-rule")
"""The properties the single-lane scenario kinds can break (``lane-change`` needs multi-lane kinds: a
hunt over multi-lane kinds adds it)."""
DEFAULT_MAX_EXAMPLES = 200
DEFAULT_SHRINK_LIMIT = 300
CORNER_SHARE = 1 / 30
"""The share of ``max_examples`` spent on the corner examples (at least one)."""
SEED_SHARE = 1 / 10
"""The share of ``max_examples`` spent on Hypothesis' examples before the climb (at least eight)."""


def run_corners(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation, out: PropertyHunt,
                limit: int, *, batch: bool = True) -> tuple[Case | None, list[Individual]]:
    """Screen the first *limit* corner cases in order (batchable ones together), counting simulations
    into *out* up to and including the first violation of *prop*; returns that case (None: no hit) and
    the screened corners with their genomes (seeds of the climb)."""
    draws = corner_draws(space)[:limit]
    screened = evaluate_many([c for _, c in draws], protocol, interp, batch=batch)
    seen: list[Individual] = []
    for (genes, case), ev in zip(draws, screened, strict=True):
        out.examples += 1
        if ev is None:
            try:
                ev = evaluate_reference(case, protocol, interp)
            except (ProvesafeError, ValueError, ArithmeticError, RuntimeError) as exc:
                out.errors += 1
                out.first_error = out.first_error or f"{exc.__class__.__name__}: {exc}"
                continue
        count_simulation(out, case, ev, prop)
        if ev.violates(prop):
            out.first_hit = out.simulations
            out.first_hit_seconds = time.perf_counter() - out.started
            return truncated(case, ev, prop), seen
        seen.append(Individual(genes, case, ev, margin_of(ev, prop)))
    return None, seen


def budget_split(max_examples: int, n_corners: int) -> tuple[int, int, int]:
    """(corners, Hypothesis examples, climb) screening runs for a budget of *max_examples*."""
    corners = min(n_corners, max(1, round(max_examples * CORNER_SHARE)), max_examples)
    seeds = min(max_examples - corners, max(8, round(max_examples * SEED_SHARE)))
    return corners, seeds, max_examples - corners - seeds


def search_property(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation, *,
                    max_examples: int, seed: int, deadline: float | None = None,
                    shrink_limit: int = DEFAULT_SHRINK_LIMIT, shrink: bool = True,
                    batch: bool = True, corners: bool = True) -> tuple[PropertyHunt, list[Case]]:
    """The corner examples, Hypothesis' examples, then the margin climb for *prop*, within *max_examples*
    screening runs (``budget_split``); returns the outcome and the last failing cases (most shrunk last;
    a corner hit is returned as it is: corners are readable already). batch: screen batchable cases on
    ``provesafe.sim.batch``."""
    out = PropertyHunt(prop)
    n_corners, n_seeds, n_climb = budget_split(max_examples, len(corner_draws(space)) if corners else 0)
    pool: list[Individual] = []
    if n_corners:
        hit, pool = run_corners(space, prop, protocol, interp, out, n_corners, batch=batch)
        out.phases = ["corners"]
        if hit is not None:
            return out, [hit]
    failures, seeds = hypothesis_examples(space, prop, protocol, interp, out, max_examples=max(1, n_seeds),
                                          seed=seed, deadline=deadline, shrink_limit=shrink_limit, shrink=shrink,
                                          batch=batch)
    if failures or n_climb <= 0:
        return out, failures
    out.phases.append("climb")
    res = climb(space, prop, protocol, interp, out, pool + seeds, n_climb, seed, batch=batch,
                stop=None if deadline is None else (lambda: time.perf_counter() > deadline))
    if deadline is not None and time.perf_counter() > deadline:
        out.stopped = "wall-clock budget reached"
    if res.hit is None:
        return out, []
    out.first_hit = out.simulations
    out.first_hit_seconds = time.perf_counter() - out.started
    if not shrink or shrink_limit <= 0:
        return out, [truncated(res.hit.case, res.hit.ev, prop)]
    out.phases.append("shrink")
    found = shrink_hit(space, prop, protocol, interp, out, res.hit, shrink_limit, batch=batch)
    return out, found[:1] + found[1:][-(EXACT_CANDIDATES - 1):]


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
         write: bool = True, plot: bool = True, batch: bool = True,
         iv_choices: Sequence[str] = IV_CHOICES, scheduler: Any = None) -> HuntResult:
    """Hunt for violations of *properties* of *protocol* under *params* and *interpretation*.

    max_examples: generated scenarios per property (the deterministic budget); budget_s: a
    wall-clock cap [s] shared by the properties (then not deterministic); seed: Hypothesis seed;
    out_dir: where counterexamples are read (replay phase) and written (None: neither);
    scenario_kinds: subset of ``strategies.KINDS``; shrink_limit: simulations allowed after the first
    failure; rehunt_known: also search properties whose stored counterexample reproduces; batch:
    screen the cases the vectorised float path supports (``provesafe.sim.batch``: solver-free IV
    choices, single lane) on it, the others on the reference simulator. Either way a failing case
    is written only after its exact (Fraction) replay on the reference engine confirms it.
    iv_choices: the IVs' choices among feasible MPC solutions the space draws from (``terms.IV_CHOICES``).
    scheduler: a Dask scheduler address or ``Client``: one task per property there (``hunt_property``), the same
    searches as in this process (the default); found counterexamples are written by this process either way.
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
    ScenarioSpace(protocol, tuple(plist), interp, kinds, iv_choices=tuple(iv_choices))  # bad kinds: fail now
    phases_run: list[str] = []
    stored = ReplayPhase()
    if out_dir is not None and replay_known:
        stored = replay_stored(protocol, plist, interp, out_dir, props)
        phases_run.append("replay")
    deadline = None if budget_s is None else t0 + budget_s
    results: dict[str, PropertyHunt] = {}
    todo = []
    for prop in props:
        known = stored.known(prop)
        if known and not rehunt_known:
            ph = PropertyHunt(prop, status="known", phases=["replay"], file=known[0].path,
                              message=known[0].result.message if known[0].result else "")
            ph.counterexample, ph.replay = known[0].counterexample, known[0].result
            results[prop] = ph
            continue
        todo.append(prop)

    def job(prop: str, share_s: float | None) -> PropertyJob:
        return PropertyJob(protocol, tuple(plist), interp, kinds, tuple(iv_choices), max_steps, prop, max_examples,
                           seed, share_s, shrink_limit, batch)

    if scheduler is None:  # one property after another, each with its share of the time left
        for n, prop in enumerate(todo):
            share = None if deadline is None else max(0.0, deadline - time.perf_counter()) / (len(todo) - n)
            results[prop] = hunt_property(job(prop, share))
    else:  # one task per property on the Dask cluster; the same searches, each with an equal share of the time
        from ..parallel import executor

        share = None if budget_s is None else budget_s / max(1, len(todo))
        with executor(scheduler=scheduler) as mapper:
            for prop, ph in zip(todo, mapper(hunt_property, [job(p, share) for p in todo]), strict=True):
                results[prop] = ph
    for prop in todo:  # found counterexamples are written here, by this process, in property order
        _store(results[prop], protocol, out_dir if write else None, plot)
    results = {p: results[p] for p in props}
    for ph in results.values():
        for phase in ph.phases:
            if phase not in phases_run:
                phases_run.append(phase)
    return HuntResult(protocol.id, protocol.hash(), [p.name for p in plist], interp.name, seed, max_examples, budget_s,
                      budget_s is None, kinds, results, stored, [p.file for p in results.values()
                                                                  if p.status == "new" and p.file],
                      time.perf_counter() - t0, phases_run)


@dataclass(frozen=True)
class PropertyJob:
    """The hunt for one property: everything ``hunt_property`` needs (picklable: a Dask task)."""

    protocol: Protocol
    params: tuple[Params, ...]
    interpretation: Interpretation
    kinds: tuple[str, ...]
    iv_choices: tuple[str, ...]
    max_steps: int | None
    property: str
    max_examples: int
    seed: int
    budget_s: float | None
    """Wall-clock seconds for this property from its start (None: none; then deterministic)."""
    shrink_limit: int
    batch: bool


def hunt_property(job: PropertyJob) -> PropertyHunt:
    """Search one property and confirm a failure exactly; writes nothing (``_store`` does, in the caller)."""
    t1 = time.perf_counter()
    space = ScenarioSpace(job.protocol, job.params, job.interpretation, job.kinds, iv_choices=job.iv_choices)
    if job.max_steps:
        space.max_steps = job.max_steps
    prop, interp, protocol = job.property, job.interpretation, job.protocol
    deadline = None if job.budget_s is None else t1 + job.budget_s
    ph, failures = search_property(space, prop, protocol, interp, max_examples=job.max_examples, seed=job.seed,
                                   deadline=deadline, shrink_limit=job.shrink_limit, batch=job.batch)
    if failures:
        _confirm(ph, failures, protocol, interp, job.seed)
    if ph.status == "float-only" and "generate" not in ph.phases and ph.examples < job.max_examples:
        # a corner hit the exact replay did not confirm (e.g. a float rounding at the boundary): search on
        # with Hypothesis for the rest of the budget, then confirm again
        more, failures = search_property(space, prop, protocol, interp, max_examples=job.max_examples - ph.examples,
                                         seed=job.seed, deadline=deadline, shrink_limit=job.shrink_limit,
                                         batch=job.batch, corners=False)
        merge(ph, more)
        if failures:
            _confirm(ph, failures, protocol, interp, job.seed)
    ph.seconds = time.perf_counter() - t1
    return ph


def _confirm(ph: PropertyHunt, failures: list[Case], protocol: Protocol, interp: Interpretation, seed: int,
             out_dir: str | Path | None = None, plot: bool = False, phases_run: list[str] | None = None) -> None:
    """Exact re-check of the failing cases, most shrunk first; the first confirmed one becomes the property's
    counterexample (status ``new`` until ``_store`` finds it stored already). With *out_dir*, it is stored at
    once (``_store``) and the phases are added to *phases_run*."""
    _check_exact(ph, failures, protocol, interp, seed)
    if out_dir is not None:
        _store(ph, protocol, out_dir, plot)
    if phases_run is not None:
        phases_run += [p for p in dict.fromkeys(ph.phases) if p not in phases_run]


def _check_exact(ph: PropertyHunt, failures: list[Case], protocol: Protocol, interp: Interpretation,
                 seed: int) -> None:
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
        ph.status = "new"
        return
    ph.status = "float-only"
    ph.message = f"{len(failures)} failing float scenario(s) were not confirmed by the exact replay"


def _store(ph: PropertyHunt, protocol: Protocol, out_dir: str | Path | None, plot: bool) -> None:
    """Write a newly confirmed counterexample to *out_dir* (None: nothing written, it stays ``new``); the same
    file stored already makes it ``known``."""
    cx = ph.counterexample
    if ph.status != "new" or cx is None or out_dir is None or ph.file is not None:
        return
    path = Path(out_dir) / cx.relative_path()
    if path.exists():
        ph.status, ph.file = "known", str(path)
        ph.message += " (the same counterexample is already stored)"
        return
    wr = write_counterexample(cx, out_dir, protocol=protocol, checked=ph.replay, plot=plot)
    ph.phases.append("write")
    ph.status, ph.file = "new", str(wr.path)


def _protocol_file(protocol: Protocol) -> str | None:
    """The variant file to record for a protocol that is neither built in nor shipped (else None)."""
    from ..protocols import BUILTIN, shipped_variants

    if protocol.id in BUILTIN or protocol.id in shipped_variants():
        return None
    return protocol.origin
