"""Output safety: no user file or folder is overwritten, renamed or lost; wrong output paths fail before the work;
interrupting a report stops its workers, removes its temporary folder and keeps the previous report."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from .conftest import cli, params_file, snapshot, write

ROOT = Path(__file__).resolve().parents[2]
SMALL_CX = ROOT / "counterexamples" / "lmk" / "invariant" / "e08d86d44d56.json"


def _user_folder(tmp_path: Path) -> Path:
    d = tmp_path / "mine"
    write(d / "thesis.tex", "\\documentclass{article}\n")
    write(d / "data" / "runs.csv", "1,2,3\n")
    return d


@pytest.mark.parametrize("command", [["report"], ["audit", "d0-margin"]])
def test_a_non_empty_folder_that_is_not_a_report_is_refused(capsys, tmp_path, command):
    mine = _user_folder(tmp_path)
    before = snapshot(tmp_path)
    run = cli(capsys, *command, "--out", mine, "--stages", "prove")
    assert 2 == run.code and "--force" in run.err and "key --out" in run.err
    assert before == snapshot(tmp_path)


@pytest.mark.parametrize("command", [["report"], ["audit", "d0-margin"]])
def test_a_file_is_never_replaced_nor_renamed(capsys, tmp_path, command):
    f = write(tmp_path / "notes.txt", "my notes\n")
    before = snapshot(tmp_path)
    for extra in ([], ["--force"]):
        run = cli(capsys, *command, "--out", f, "--stages", "prove", *extra)
        assert 2 == run.code and "is a file" in run.err
    assert before == snapshot(tmp_path)
    assert [] == [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no hidden backup


def test_a_report_is_not_an_audit(tmp_path):
    """A previous report may be replaced by a report, not by an audit (and the other way round)."""
    from provesafe.errors import UsageError
    from provesafe.report.build import AUDIT_KIND, REPORT_KIND, check_out_dir

    rep = write(tmp_path / "r" / "verdicts.json", json.dumps({"schema": "provesafe.verdicts/1"})).parent
    check_out_dir(rep, REPORT_KIND)
    with pytest.raises(UsageError):
        check_out_dir(rep, AUDIT_KIND)
    aud = write(tmp_path / "a" / "audit.json", json.dumps({"schema": "provesafe.audit/1"})).parent
    check_out_dir(aud, AUDIT_KIND)
    with pytest.raises(UsageError):
        check_out_dir(aud, REPORT_KIND)
    bad = write(tmp_path / "b" / "verdicts.json", "[" * 10_000).parent  # a malformed verdicts.json
    with pytest.raises(UsageError):
        check_out_dir(bad, REPORT_KIND)
    check_out_dir(bad, REPORT_KIND, force=True)
    check_out_dir(tmp_path / "new", REPORT_KIND)
    (tmp_path / "empty").mkdir()
    check_out_dir(tmp_path / "empty", REPORT_KIND)


def test_a_malformed_verdicts_file_of_another_report_does_not_crash(tmp_path, monkeypatch):
    """reports/lmk-repaired-<params>/verdicts.json in the working folder is read for a comparison; malformed, it
    is said so and the report goes on."""
    from provesafe.catalog import get_protocol
    from provesafe.params import load_params
    from provesafe.report.build import _repairs
    from provesafe.report.verdicts import Row

    monkeypatch.chdir(tmp_path)
    rows = [Row("prove", "thm1.invariance", "claim", {}, "refuted", "why", "")]
    path = tmp_path / "reports" / "lmk-repaired-paper" / "verdicts.json"
    for text in (b"[" * 10_000, b"[]", b'{"verdicts": [1, 2]}', b'{"verdicts": [{"engine": "prove"}]}', b"\xff\xfe"):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(text)
        lines = _repairs(get_protocol("lmk"), load_params("paper"), rows)
        assert any("cannot be read" in line for line in lines), lines


def _under_a_file(tmp_path: Path) -> Path:
    f = write(tmp_path / "a-file", "x")
    return f / "sub"


def test_wrong_output_paths_fail_before_any_work(capsys, tmp_path):
    """hunt --out, certify --out, prove --write-proofs, replay --plot, simulate --out/--plot under a file: exit 2
    at once (nothing computed, so nothing lost), the option named."""
    bad = _under_a_file(tmp_path)
    p = params_file(tmp_path)
    cases = [
        (["hunt", "--max-examples", "1", "--out", bad], "--out"),
        (["certify", "--claim", "prediction-sound", "--rule", "single.hv", "--out", bad], "--out"),
        (["prove", "--params", p, "--write-proofs", bad], "--write-proofs"),
        (["replay", SMALL_CX, "--plot", bad], "--plot"),  # refused before the (slow) replay
        (["simulate", "two-vehicle", "--short", "--out", bad], "--out"),
        (["simulate", "two-vehicle", "--short", "--plot", bad / "f.png"], "--plot"),
        (["simulate", "two-vehicle", "--short", "--plot", tmp_path], "--plot"),
        (["report", "--out", bad / "r"], "--out"),
    ]
    before = snapshot(tmp_path)
    for args, flag in cases:
        t0 = time.perf_counter()
        run = cli(capsys, *args)
        assert 2 == run.code, (args, run.err)
        assert f"key {flag}" in run.err, run.err
        assert time.perf_counter() - t0 < 10, args
    assert before == snapshot(tmp_path)


def test_replace_atomic_leaves_nothing_on_failure(tmp_path):
    from provesafe.safeio import replace_atomic

    target = write(tmp_path / "f.png", "old")
    with pytest.raises(RuntimeError), replace_atomic(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError
    assert "old" == target.read_text() and ["f.png"] == [p.name for p in tmp_path.iterdir()]
    with replace_atomic(target) as tmp:
        tmp.write_text("new")
    assert "new" == target.read_text() and ["f.png"] == [p.name for p in tmp_path.iterdir()]


# -- interruption ---------------------------------------------------------------------------------------------
def _children(pid: int) -> set[int]:
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[0] != "Z"


def _wait(cond, timeout: float) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if cond():
            return True
        time.sleep(0.1)
    return cond()


def _start_report(tmp_path: Path, *, early: bool = False) -> tuple[subprocess.Popen[str], Path, set[int]]:
    """A report (prove stage: minutes of work) into a folder holding a previous report; returns once its stage
    worker runs (early: as soon as its temporary folder exists, before the workers start)."""
    out = tmp_path / "r"
    write(out / "verdicts.json", json.dumps({"schema": "provesafe.verdicts/1", "verdicts": []}))
    write(out / "report.md", "the previous report\n")
    proc = subprocess.Popen([sys.executable, "-m", "provesafe.cli", "report", "--stages", "prove", "--workers", "1",
                             "--out", str(out)], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    workers: set[int] = set()

    def started() -> bool:
        if proc.poll() is not None:
            return True
        for c in _children(proc.pid):
            try:
                if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text():
                    workers.add(c)
            except OSError:
                continue
        return (early or bool(workers)) and any(p.name.startswith(".r.tmp-") for p in tmp_path.iterdir())

    assert _wait(started, 120) and proc.poll() is None, "the report never started its stage worker"
    return proc, out, workers


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_interrupting_a_report_stops_its_workers_and_cleans_up(tmp_path):
    """SIGINT to the main process (not to its group): the workers stop, the previous report stays, no temporary
    folder is left (SIGTERM takes the same path: test_sigterm_takes_the_interrupt_path)."""
    sig = signal.SIGINT
    proc, out, workers = _start_report(tmp_path)
    before = snapshot(out)
    t0 = time.monotonic()
    os.kill(proc.pid, sig)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 10, "the report did not stop promptly"
    assert 128 + sig == proc.returncode, err
    assert "Traceback" not in err and "interrupted" in err
    assert _wait(lambda: not any(_alive(w) for w in workers), 5), "a stage worker kept computing"
    assert before == snapshot(out)  # the previous report is untouched
    assert [] == [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]  # no temporary folder left


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_killed_report_workers_exit_and_the_next_run_removes_the_temporary_folder(tmp_path):
    from provesafe.report.build import remove_stale_temporaries

    proc, out, workers = _start_report(tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    assert _wait(lambda: not any(_alive(w) for w in workers), 10), "workers of a killed report kept computing"
    assert [p for p in tmp_path.iterdir() if p.name.startswith(".r.tmp-")]
    remove_stale_temporaries(out)
    assert [] == [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert "the previous report\n" == (out / "report.md").read_text()


SECOND_SIGINT = """
import sys, time
from provesafe.report.build import interruptible
with interruptible():
    try:
        print("ready", flush=True)
        time.sleep(60)
    except KeyboardInterrupt:
        print("cleaning up", flush=True)
        time.sleep(60)  # a slow clean-up: a second SIGINT must not wait for it
sys.exit(0)
"""


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_sigterm_in_the_first_moments_stops_the_report(tmp_path):
    """SIGTERM while the report is still starting its workers: it stops promptly, cleans up, exit 143."""
    proc, out, _ = _start_report(tmp_path, early=True)
    before = snapshot(out)
    t0 = time.monotonic()
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert time.monotonic() - t0 < 10
    assert 128 + signal.SIGTERM == proc.returncode, err
    assert "Traceback" not in err
    assert before == snapshot(out)
    assert _wait(lambda: not [c for c in _children(proc.pid)], 5)
    assert [] == [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_an_audit_appears_complete_or_not_at_all(tmp_path, monkeypatch):
    """An audit that fails half-way (after its baseline report) leaves the previous audit untouched and no
    temporary folder."""
    from provesafe.catalog import get_protocol
    from provesafe.params import load_params
    from provesafe.report import audit as audit_module

    out = tmp_path / "a"
    write(out / "audit.json", json.dumps({"schema": "provesafe.audit/1"}))
    write(out / "audit.md", "the previous audit\n")
    before = snapshot(out)

    def half(variant, baseline, params, root, interpretation, settings):  # type: ignore[no-untyped-def]
        write(root / "baseline" / "verdicts.json", "{}")
        raise KeyboardInterrupt

    monkeypatch.setattr(audit_module, "_audit_into", half)
    with pytest.raises(KeyboardInterrupt):
        audit_module.audit(get_protocol("d0-margin"), get_protocol("lmk"), load_params("paper"), out_dir=out)
    assert before == snapshot(out)
    assert [] == [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]


DEFERRED_SIGTERM = """
import multiprocessing, os, signal, sys
from provesafe.parallel import signals_deferred
from provesafe.report.build import Interrupted, interruptible
if __name__ == "__main__":
    with interruptible():
        pool = None
        try:
            with signals_deferred():
                os.kill(os.getpid(), signal.SIGTERM)  # arrives while the worker is being spawned
                pool = multiprocessing.get_context("spawn").Pool(1)
                print("spawned", flush=True)
        except Interrupted as exc:
            print("interrupted after the block" if pool is not None else "interrupted inside", exc.signum, flush=True)
            pool.terminate()
            pool.join()
            sys.exit(3)
    sys.exit(0)
"""


def test_a_signal_while_workers_spawn_is_held_until_they_have_started(tmp_path):
    """The early-SIGTERM path without timing luck: a SIGTERM sent while a worker is spawned is handled when the
    spawn is done, so the worker never reads a cut start-up pickle (a traceback in the user's terminal)."""
    script = tmp_path / "deferred.py"
    script.write_text(DEFERRED_SIGTERM)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=60, cwd=tmp_path)
    assert 3 == proc.returncode, proc.stderr
    assert ["spawned", f"interrupted after the block {int(signal.SIGTERM)}"] == proc.stdout.split("\n")[:2]
    assert "Traceback" not in proc.stderr


def test_sigterm_takes_the_interrupt_path(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", SECOND_SIGINT], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    assert proc.stdout is not None
    assert "ready" == proc.stdout.readline().strip()
    os.kill(proc.pid, signal.SIGTERM)
    assert "cleaning up" == proc.stdout.readline().strip()  # raised as an interrupt: the clean-up runs
    os.kill(proc.pid, signal.SIGTERM)
    proc.wait(timeout=10)
    assert 128 + signal.SIGTERM == proc.returncode


def test_a_second_sigint_exits_at_once(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", SECOND_SIGINT], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    assert proc.stdout is not None
    assert "ready" == proc.stdout.readline().strip()
    os.kill(proc.pid, signal.SIGINT)
    assert "cleaning up" == proc.stdout.readline().strip()
    t0 = time.monotonic()
    os.kill(proc.pid, signal.SIGINT)
    proc.wait(timeout=10)
    assert time.monotonic() - t0 < 5
    assert 130 == proc.returncode


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_sigint_to_certify_on_two_workers_prints_partial_results(tmp_path):
    """``provesafe certify`` (two worker processes by default) interrupted while its workers decide: exit 130, the
    partial result on stdout, no traceback, the workers gone."""
    proc = subprocess.Popen([sys.executable, "-m", "provesafe.cli", "certify", "--claim", "braking-feasible",
                             "--rule", "single.iv.follower-iv", "--total-budget", "0", "--workers", "2",
                             "--no-crosscheck"], cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    workers: set[int] = set()

    def started() -> bool:
        if proc.poll() is not None:
            return True
        for c in _children(proc.pid):
            try:
                if "spawn_main" in Path(f"/proc/{c}/cmdline").read_text():
                    workers.add(c)
            except OSError:
                continue
        return len(workers) >= 2

    assert _wait(started, 120) and proc.poll() is None, "certify never started its workers"
    os.kill(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert 130 == proc.returncode, err
    assert "Traceback" not in err and "Traceback" not in out
    assert "INTERRUPTED: partial results" in out
    assert _wait(lambda: not any(_alive(w) for w in workers), 10), "a certify worker kept computing"
