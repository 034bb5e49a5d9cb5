"""``provesafe report``: run the engines and the scenarios, write one report folder atomically.

Stages (each with a progress line): prove, certify, hunt, scenarios, render. The folder is built in
a temporary sibling and renamed into place, so an interrupted run leaves the previous report (or
nothing), never a half-written one.

Output safety: ``check_out_dir`` refuses (before any work) a path that is a file, or a non-empty folder that is
not a previous report of the same kind, unless ``force``; a user's file is never renamed or removed.
Interruption: SIGINT and SIGTERM stop the stage workers (terminated, not waited for), remove the temporary
folder and leave the previous report in place; a second SIGINT exits at once. Workers ignore SIGINT (the main
process decides) and exit by themselves when the main process dies (even by SIGKILL); temporary folders of a
run that died are removed by the next run into the same folder.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import os
import re
import shutil
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .. import parallel
from ..errors import UsageError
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


REPORT_KIND = "report"
AUDIT_KIND = "audit"


def previous_kind(folder: Path) -> str | None:
    """``report`` / ``audit`` when *folder* holds a previous provesafe report / audit, else None."""
    from ..safeio import load_json
    from .verdicts import SCHEMA

    def fail(msg: str) -> Exception:
        return UsageError(msg)

    for name, kind, schema in (("verdicts.json", REPORT_KIND, SCHEMA), ("audit.json", AUDIT_KIND, AUDIT_SCHEMA)):
        path = folder / name
        if path.is_file():
            try:
                doc = load_json(path, fail, max_bytes=200_000_000)  # type: ignore[arg-type]
            except UsageError:
                return None
            if isinstance(doc, dict) and doc.get("schema") == schema:
                return kind
    return None


AUDIT_SCHEMA = "provesafe.audit/1"


def check_out_dir(out: Path, kind: str, *, force: bool = False, field: str = "--out") -> None:
    """Refuse, before any work, an output path that would destroy something that is not ours.

    A file is never replaced; a non-empty folder only when it holds a previous provesafe *kind* (``report`` or
    ``audit``), or with ``force``. The parent folder must be writable.
    """
    from ..safeio import writable_dir

    if out.exists() and not out.is_dir():
        raise UsageError("is a file: a report is a folder, and provesafe never replaces or renames a file of yours",
                         field=field, value=str(out), hint="Give the path of a folder (new, empty, or a previous "
                         "report).")
    writable_dir(out.parent if str(out.parent) else Path("."), field=field)
    if out.is_dir() and not force and any(p for p in out.iterdir() if not _ours_temporary(p.name)):
        found = previous_kind(out)
        if found != kind:
            what = f"a previous {found}, not a {kind}" if found else f"not a previous provesafe {kind}"
            raise UsageError(f"is a non-empty folder and {what}: writing the {kind} there would delete what it holds",
                             field=field, value=str(out),
                             hint="Choose a new or empty folder, or pass --force to replace the folder.")


_TMP = re.compile(r"^\.(?P<name>.+)\.tmp-(?P<pid>\d+)-[A-Za-z0-9_]+$")


def _ours_temporary(name: str) -> bool:
    return bool(_TMP.match(name))


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temporaries(out: Path) -> None:
    """Remove temporary siblings ``.<name>.tmp-<pid>-*`` of *out* left by a run whose process is gone."""
    if not out.parent.is_dir():
        return
    for p in out.parent.iterdir():
        m = _TMP.match(p.name)
        if m and m["name"] == out.name and p.is_dir() and not _alive(int(m["pid"])):
            shutil.rmtree(p, ignore_errors=True)


def temporary_sibling(out: Path) -> Path:
    """A new temporary folder beside *out* named after this process (so a later run can tell it is stale)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(out)
    return Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-{os.getpid()}-", dir=out.parent))


def build_report(protocol: Protocol, params: Params, *, out_dir: str | Path | None = None,
                 interpretation: Interpretation | None = None, settings: Settings | None = None,
                 progress: Callable[[str], None] | None = None, force: bool = False) -> ReportResult:
    """Run every stage and write the report folder (default ``reports/<protocol>-<params>/``).

    The folder is refused before any work when it is a file or a non-empty folder that is not a previous
    report (``check_out_dir``; ``force`` replaces such a folder)."""
    from ..safeio import require_component

    settings = settings or Settings()
    require_component(protocol.id, what="the protocol id", field="--variant")
    require_component(params.name, what="the params name", field="--params")
    out = Path(out_dir) if out_dir else default_out_dir(protocol, params)
    check_out_dir(out, REPORT_KIND, force=force)
    with interruptible():
        return _build(protocol, params, out, interpretation, settings, progress)


def _build(protocol: Protocol, params: Params, out: Path, interpretation: Interpretation | None, settings: Settings,
           progress: Callable[[str], None] | None) -> ReportResult:
    tmp = temporary_sibling(out)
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
        analysis = analyse(rows, params, repaired_documents(protocol, params))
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


REPAIRED: dict[str, tuple[str, ...]] = {"lmk": ("lmk-safe", "lmk-repaired")}
"""The shipped variants built as repairs of a protocol, most complete first (each with a committed report)."""

def _repair_path(repaired: str, params: Params) -> Path:
    return Path("reports") / f"{repaired}-{params.name}" / "verdicts.json"


def repaired_documents(protocol: Protocol, params: Params) -> list[dict[str, Any]]:
    """The committed reports of the protocol's shipped repairs (id, description, verdicts), most complete first;
    a repair whose report is not committed (or cannot be read) is left out."""
    from ..catalog import get_protocol
    from ..safeio import load_json

    out = []
    for repaired in REPAIRED.get(protocol.id, ()):
        path = _repair_path(repaired, params)
        if not path.exists():
            continue
        try:
            doc = load_json(path, lambda m: UsageError(m), max_bytes=200_000_000)
            verdicts = list(doc["verdicts"])
        except (UsageError, AttributeError, TypeError, KeyError):
            continue
        if not all(isinstance(r, dict) and isinstance(r.get("id"), str) and isinstance(r.get("verdict"), str)
                   and isinstance(r.get("engine"), str) for r in verdicts):
            continue  # not a verdicts file of this provesafe: not compared (``_repairs`` says so)
        out.append({"id": repaired, "description": get_protocol(repaired).description, "verdicts": verdicts})
    return out


def _repairs(protocol: Protocol, params: Params, rows: list[Row]) -> list[str]:
    """For a protocol with shipped repaired variants: which refuted obligations their committed reports decide."""
    refuted = sorted({r.id for r in rows if r.verdict == "refuted" and r.engine == "prove"})
    docs = {d["id"]: d for d in repaired_documents(protocol, params)}
    from ..catalog import get_protocol

    lines = []
    for repaired in REPAIRED.get(protocol.id, ()):
        lines.append(f"The shipped variant `{repaired}` (provesafe/data/variants/{repaired}.toml, built from these "
                     f"findings; its header motivates each change): {get_protocol(repaired).description}.")
        path = _repair_path(repaired, params)
        if not refuted:
            continue
        if repaired not in docs:
            if path.exists():
                lines.append(f"Its committed report ({path.as_posix()}) cannot be read (not a verdicts file of this "
                             "provesafe), so it is not compared here.")
            continue
        verdict: dict[str, set[str]] = {}
        for r in docs[repaired]["verdicts"]:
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
    result does not depend on the order in which they finish. SIGINT / SIGTERM terminate the workers at once
    (see the module docstring).
    """
    names = [n for n in STAGES if n in settings.stages]
    done: dict[str, tuple[stages.StageOutcome, float]] = {}
    if settings.in_process:  # one after another, in stage order (a grid report: one set per worker)
        for name in names:
            done[name] = _timed_stage(name, protocol, params, interp, settings, root)
            if progress:
                progress(name)
        return done
    bar = _Bar(names) if sys.stderr.isatty() else None
    import multiprocessing

    # Every stage runs in a fresh spawned process (maxtasksperchild=1), whatever the number of workers:
    # a stage's output then depends only on its inputs, not on which stage ran before it in the same process
    # (engines keep caches whose float round-off can steer a Hypothesis search), so a report is reproducible
    # with any --workers. The longest stage goes first; the others queue behind on the second worker.
    order = sorted(names, key=lambda n: 0 if n == "prove" else 1)
    ctx = multiprocessing.get_context("spawn")
    with interruptible():
        pool = None
        try:
            with parallel.signals_deferred():  # a signal now would cut a worker's start-up pickle
                pool = ctx.Pool(processes=max(1, min(settings.workers, len(order) or 1)), maxtasksperchild=1,
                                initializer=_worker_init, initargs=(os.getpid(),))
            pending = {n: pool.apply_async(_timed_stage, (n, protocol, params, interp, settings, root))
                       for n in order}
            while pending:
                finished = [n for n, r in pending.items() if r.ready()]
                if not finished:
                    time.sleep(0.1)  # short waits: a signal is handled at once
                    continue
                for name in finished:
                    done[name] = pending.pop(name).get()
                    if progress:
                        progress(name)
                    if bar:
                        bar.finish(name, done[name][1])
            pool.close()
        except BaseException:
            if pool is not None:
                pool.terminate()  # stop the workers now; never wait for a running stage
            raise
        finally:
            if pool is not None:
                pool.join()
            if bar:
                bar.close()
    return {n: done[n] for n in names}


def _worker_init(parent: int) -> None:
    """In each stage worker: ignore SIGINT (the main process stops the workers), and exit when the main
    process is gone (killed by SIGKILL, say) instead of computing on for nobody."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    def watch() -> None:
        while True:
            time.sleep(0.5)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, daemon=True).start()


class Interrupted(KeyboardInterrupt):
    """SIGINT or SIGTERM: the run stops (``signum`` says which)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


_SIGNALS = {"depth": 0, "hits": 0}


@contextlib.contextmanager
def interruptible() -> Any:
    """SIGINT and SIGTERM raise ``Interrupted`` in the main thread (so the caller stops its workers and removes
    its temporary folder); a second signal while that cleanup runs exits the process at once. Re-entrant: the
    outermost block installs the handlers and restores the previous ones."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    if _SIGNALS["depth"]:
        _SIGNALS["depth"] += 1
        try:
            yield
        finally:
            _SIGNALS["depth"] -= 1
        return

    def handler(signum: int, frame: Any) -> None:
        _SIGNALS["hits"] += 1
        if _SIGNALS["hits"] > 1:
            os._exit(128 + signum)
        raise Interrupted(signum)

    _SIGNALS.update(depth=1, hits=0)
    old = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        _SIGNALS.update(depth=0, hits=0)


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
    """Replace the folder *out* (a previous report, checked by ``check_out_dir``) by *tmp* with renames: the old
    report stays until the new one is complete, then is removed. Never called on a file."""
    old = None
    if out.is_dir():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-{os.getpid()}-", dir=out.parent))
        os.rmdir(old)
        out.rename(old)
    elif out.exists():  # pragma: no cover - check_out_dir refuses files before any work
        raise UsageError("is a file", field="--out", value=str(out))
    tmp.rename(out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
