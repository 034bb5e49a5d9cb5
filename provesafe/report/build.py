"""``provesafe report``: run the engines and the scenarios, write one report folder atomically.

Stages (each with a progress line): prove, certify, hunt, scenarios, render. The folder is built in
a temporary sibling and renamed into place, so an interrupted run leaves the previous report (or
nothing), never a half-written one.
"""

from __future__ import annotations

import importlib.metadata
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..verdict import write_atomic, write_json_atomic
from . import stages
from .findings import analyse
from .render import Section, context, render_html, render_markdown
from .settings import STAGES, Settings
from .verdicts import Row, summary_sentences, verdicts_document


@dataclass
class ReportResult:
    out_dir: Path
    rows: list[Row]
    summary: list[str]
    counts: dict[str, int]
    seconds: dict[str, float] = field(default_factory=dict)
    document: dict[str, Any] = field(default_factory=dict)

    @property
    def refuted(self) -> bool:
        return any(r.verdict == "refuted" for r in self.rows)


def versions() -> dict[str, str]:
    out = {}
    for name in ("provesafe", "sympy", "cvxpy", "clarabel", "numpy", "hypothesis", "python-flint", "z3-solver"):
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            if name == "provesafe":
                from .._version import __version__

                out[name] = __version__
    out["python"] = sys.version.split()[0]
    return out


def default_out_dir(protocol: Protocol, params: Params) -> Path:
    return Path("reports") / f"{protocol.id}-{params.name}"


def build_report(protocol: Protocol, params: Params, *, out_dir: str | Path | None = None,
                 interpretation: Interpretation | None = None, settings: Settings | None = None,
                 progress: Callable[[str], None] | None = None) -> ReportResult:
    """Run every stage and write the report folder (default ``reports/<protocol>-<params>/``)."""
    settings = settings or Settings()
    out = Path(out_dir) if out_dir else default_out_dir(protocol, params)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    try:
        (tmp / "figures").mkdir()
        rows: list[Row] = []
        sections: list[Section] = []
        repairs: list[str] = []
        seconds: dict[str, float] = {}
        for name, (outcome, secs) in _run_stages(protocol, params, interpretation, settings, tmp, progress).items():
            seconds[name] = secs
            rows += outcome.rows
            sections += outcome.sections
            repairs += outcome.repairs
        repairs += _repairs(protocol, params, rows)
        summary = summary_sentences(rows)
        counts: dict[str, int] = {}
        for r in rows:
            counts[r.verdict] = counts.get(r.verdict, 0) + 1
        counts = dict(sorted(counts.items()))
        proto_info = {"id": protocol.id, "hash": protocol.hash(), "title": protocol.title,
                      "extends": protocol.extends}
        vers = versions()
        analysis = analyse(rows, params, repaired_document(protocol, params))
        doc = verdicts_document(protocol=proto_info, params=params.to_dict(), rows=rows,
                                settings=settings.to_dict(), versions=vers, findings=analysis.to_json())
        write_json_atomic(tmp / "verdicts.json", doc)
        ctx = context(root=tmp, protocol=proto_info, params=params.to_dict(), rows=rows, summary=summary,
                      counts=counts, sections=sections, versions=vers, settings=settings.to_dict(), repairs=repairs,
                      analysis=analysis)
        write_atomic(tmp / "report.md", render_markdown(ctx))
        write_atomic(tmp / "index.html", render_html(ctx))
        write_json_atomic(tmp / "timings.json", {k: round(v, 3) for k, v in seconds.items()})
        _swap_into_place(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return ReportResult(out, rows, summary, counts, seconds, doc)


REPAIRED = {"lmk": "lmk-repaired"}


def repaired_document(protocol: Protocol, params: Params) -> dict[str, Any] | None:
    """The committed report of the protocol's shipped repair (id, description, verdicts), if there is one."""
    import json

    repaired = REPAIRED.get(protocol.id)
    path = Path("reports") / f"{repaired}-{params.name}" / "verdicts.json"
    if not repaired or not path.exists():
        return None
    from ..catalog import get_protocol

    doc = json.loads(path.read_text())
    return {"id": repaired, "description": get_protocol(repaired).description, "verdicts": doc.get("verdicts", [])}


def _repairs(protocol: Protocol, params: Params, rows: list[Row]) -> list[str]:
    """For a protocol with a shipped repaired variant: which refuted obligations its committed report decides."""
    repaired = REPAIRED.get(protocol.id)
    if not repaired:
        return []
    path = Path("reports") / f"{repaired}-{params.name}" / "verdicts.json"
    refuted = sorted({r.id for r in rows if r.verdict == "refuted" and r.engine == "prove"})
    lines = [f"The shipped variant `{repaired}` (provesafe/data/variants/{repaired}.toml) is a candidate minimal "
             "strengthening built from these findings: D0_s and D1_s with floors d_min - a h^2/2, the sign of D1_s's "
             "(a_h - a_i) term flipped, and the leader predicted with a^i_min."]
    if not path.exists() or not refuted:
        return lines
    import json

    other = json.loads(path.read_text())
    verdict: dict[str, set[str]] = {}
    for r in other.get("verdicts", []):
        if r["engine"] == "prove":
            verdict.setdefault(r["id"], set()).add(r["verdict"])
    fixed = [i for i in refuted if verdict.get(i) and verdict[i] <= {"proved", "certified"}]
    still = [i for i in refuted if verdict.get(i) and "refuted" in verdict[i]]
    lines.append(f"In its committed report ({path.parent.as_posix()}/), the same engines prove " +
                 (", ".join(f"`{i}`" for i in fixed) if fixed else "none") + " of the obligations refuted here"
                 + (f"; still refuted there: {', '.join(f'`{i}`' for i in still)}." if still else "."))
    return lines


def _timed_stage(name: str, protocol: Protocol, params: Params, interp: Interpretation | None, settings: Settings,
                 root: Path) -> tuple[stages.StageOutcome, float]:
    t0 = time.perf_counter()
    outcome = stages.run_stage(name, protocol, params, interp, settings, root)
    return outcome, time.perf_counter() - t0


def _run_stages(protocol: Protocol, params: Params, interp: Interpretation | None, settings: Settings, root: Path,
                progress: Callable[[str], None] | None) -> dict[str, tuple[stages.StageOutcome, float]]:
    """Run the stages (on ``settings.workers`` processes) and return them in stage order.

    Stages write into disjoint sub-folders of *root*, so running them side by side is safe; the
    result does not depend on the order in which they finish.
    """
    names = [n for n in STAGES if n in settings.stages]
    done: dict[str, tuple[stages.StageOutcome, float]] = {}
    bar = _Bar(names) if sys.stderr.isatty() else None
    import concurrent.futures as cf
    import multiprocessing

    # Every stage runs in a fresh spawned process (max_tasks_per_child=1), whatever the number of workers:
    # a stage's output then depends only on its inputs, not on which stage ran before it in the same process
    # (engines keep caches whose float round-off can steer a Hypothesis search), so a report is reproducible
    # with any --workers. The longest stage goes first; the others queue behind on the second worker.
    order = sorted(names, key=lambda n: 0 if n == "prove" else 1)
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=max(1, settings.workers), mp_context=ctx,
                                max_tasks_per_child=1) as pool:
        futures = {pool.submit(_timed_stage, n, protocol, params, interp, settings, root): n for n in order}
        for fut in cf.as_completed(futures):
            name = futures[fut]
            if progress:
                progress(name)
            done[name] = fut.result()
            if bar:
                bar.finish(name, done[name][1])
    if bar:
        bar.close()
    return {n: done[n] for n in names}


class _Bar:
    """A rich progress display: one line per stage, ticked when it finishes."""

    def __init__(self, names: list[str]) -> None:
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self.progress = Progress(TextColumn("{task.description}"), BarColumn(), TimeElapsedColumn(),
                                 transient=False)
        self.progress.start()
        self.tasks = {n: self.progress.add_task(f"report: {n}", total=1) for n in names}

    def finish(self, name: str, seconds: float) -> None:
        self.progress.update(self.tasks[name], completed=1, description=f"report: {name} ({seconds:.1f} s)")

    def close(self) -> None:
        self.progress.stop()


def _swap_into_place(tmp: Path, out: Path) -> None:
    """Replace *out* by *tmp* with renames (the old report stays until the new one is complete)."""
    old = None
    if out.exists():
        old = out.with_name(f".{out.name}.old-{time.time_ns()}")
        out.rename(old)
    tmp.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
