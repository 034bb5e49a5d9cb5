"""Run a grid report: every set's report folder, then the index. An interrupted run keeps the finished sets.

Each set is one task (``parallel.as_completed``): in this process (``workers=1``), on local processes, or on a
Dask cluster (``scheduler``). A task runs the set's stages one after another in its worker
(``Settings.in_process``) and writes the set's folder atomically (``build.build_report``); the main process
then records it (``OUT/done/<set>.json``, with its resume key). The index is written only when every set is
finished, from the set folders on disk, so it is the same whichever way the sets ran. The workers must see the
output folder (one machine, or a shared file system) and the same working directory.
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing
import os
import shutil
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ...interpretations import Interpretation
from ...params import Params
from ...protocol import Protocol
from ...verdict import write_json_atomic
from ..settings import Settings
from .plan import GridPlan

INDEX_FILES = ("index.json", "index.md", "index.html")


@dataclass(frozen=True)
class SetJob:
    """One set to report: what ``build_report`` needs (picklable, sent to a worker)."""

    protocol: Protocol
    params: Params
    out: str
    interpretation: Interpretation | None
    settings: Settings
    force: bool


@dataclass
class SetOutcome:
    """A finished set: its folder, verdict counts and wall time [s] (``resumed``: kept from an earlier run)."""

    name: str
    out: str
    counts: dict[str, int]
    seconds: float
    refuted: bool
    stage_seconds: dict[str, float] = field(default_factory=dict)
    resumed: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "out": self.out, "counts": self.counts, "seconds": round(self.seconds, 3),
                "refuted": self.refuted, "stage_seconds": {k: round(v, 3) for k, v in self.stage_seconds.items()}}


@dataclass
class GridResult:
    plan: GridPlan
    outcomes: list[SetOutcome]
    index: dict[str, Any]
    seconds: float

    @property
    def refuted(self) -> bool:
        return any(o.refuted for o in self.outcomes)


def run_set(job: SetJob) -> SetOutcome:
    """Report one set (in the calling worker, stages one after another)."""
    from ..build import build_report

    t0 = time.perf_counter()
    try:
        res = build_report(job.protocol, job.params, out_dir=job.out, interpretation=job.interpretation,
                           settings=job.settings, force=job.force)
    except KeyboardInterrupt:
        # a local pool worker being stopped (the grid's main process terminates the pool on an interrupt):
        # build_report has removed its temporary folder; leave without a traceback on the terminal
        if multiprocessing.parent_process() is not None and threading.current_thread() is threading.main_thread():
            os._exit(1)
        raise
    return SetOutcome(job.params.name, job.out, res.counts, time.perf_counter() - t0, res.refuted,
                      dict(res.seconds))


def _record_path(plan: GridPlan, name: str) -> Path:
    return plan.out / "done" / f"{name}.json"


def stored_outcome(plan: GridPlan, i: int) -> tuple[SetOutcome | None, str]:
    """The finished set *i* of an earlier run if its record carries this run's key and its folder is a report
    (else None and why not)."""
    from ...errors import UsageError
    from ...safeio import load_json
    from ..build import REPORT_KIND, previous_kind

    params, folder, key = plan.sets[i], plan.set_dirs[i], plan.keys[i]
    path = _record_path(plan, params.name)
    if not path.is_file():
        return None, "not finished"
    try:
        rec = load_json(path, lambda m: UsageError(m), max_bytes=1_000_000)
    except UsageError as exc:
        return None, f"its record cannot be read ({exc.message})"
    if not isinstance(rec, dict) or rec.get("key") != key:
        return None, "it was reported with other parameter values, protocol, readings, stages or budgets"
    if previous_kind(folder) != REPORT_KIND:
        return None, "its report folder is missing or not a report"
    counts: dict[str, int] = rec["counts"] if isinstance(rec.get("counts"), dict) else {}
    return SetOutcome(params.name, str(folder), dict(counts), float(rec.get("seconds") or 0.0),
                      bool(rec.get("refuted")), resumed=True), ""


def run_grid(plan: GridPlan, *, workers: int = 1, scheduler: Any = None, resume: bool = False,
             force: bool = False, progress: Any = None) -> GridResult:
    """Report every set of *plan* not already finished (``resume``), then write the index and figures."""
    from ...parallel import executor

    with contextlib.ExitStack() as stack:
        if scheduler is not None:  # connect before anything is written: a wrong address leaves no trace
            scheduler = stack.enter_context(executor(scheduler=scheduler)).client  # type: ignore[attr-defined]
        return _run(plan, workers, scheduler, resume, force, progress)


def _run(plan: GridPlan, workers: int, scheduler: Any, resume: bool, force: bool, progress: Any) -> GridResult:
    from ...parallel import as_completed
    from ..build import interruptible
    from .index import write_index

    t0 = time.perf_counter()
    plan.out.mkdir(parents=True, exist_ok=True)
    for name in INDEX_FILES:  # the index of an earlier run would describe other sets while this one runs
        (plan.out / name).unlink(missing_ok=True)
    shutil.rmtree(plan.out / "figures", ignore_errors=True)
    write_json_atomic(plan.out / "grid.json", plan.to_dict())
    outcomes: dict[int, SetOutcome] = {}
    todo: list[int] = []
    for i, params in enumerate(plan.sets):
        if resume:
            got, why = stored_outcome(plan, i)
            if got is not None:
                outcomes[i] = got
                continue
            if why != "not finished":
                sys.stderr.write(f"provesafe: report --resume: recomputing {params.name}: {why}\n")
        _record_path(plan, params.name).unlink(missing_ok=True)
        todo.append(i)
    settings = dataclasses.replace(plan.settings, in_process=True, workers=1)
    jobs = [SetJob(plan.protocol, plan.sets[i], str(plan.set_dirs[i]), plan.interpretation, settings, force)
            for i in todo]
    with interruptible():
        for j, outcome in as_completed(run_set, jobs, workers, scheduler):
            i = todo[j]
            outcomes[i] = outcome
            write_json_atomic(_record_path(plan, plan.sets[i].name),
                              {"key": plan.keys[i], **outcome.to_dict()})
            if progress:
                progress(outcome)
    ordered = [outcomes[i] for i in range(len(plan.sets))]
    index = write_index(plan, ordered)
    return GridResult(plan, ordered, index, time.perf_counter() - t0)
