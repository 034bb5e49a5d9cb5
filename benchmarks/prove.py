"""Benchmark of `provesafe prove` on the paper's parameters: time per obligation and in total,
beside z3 deciding the same claims (when z3-solver is installed).

Per obligation: one process, obligations in the default order (caches shared as in a full run).
Then the whole run in a fresh state with 1 and with 2 worker processes (``run_prove(jobs=...)``), and the
command ``provesafe prove`` itself (a fresh interpreter, imports included). With ``--baseline REV`` the same
whole runs are timed, in the same run, on the tree of git revision REV (exported to a temporary folder), and
the verdicts of both trees are compared (``benchmarks/verdicts_same.py``). The machine's load average is
recorded before and after.

The symbolic run (``prove --symbolic``, every admissible parameter set, 2 workers) is timed beside the per-set
runs unless ``--no-symbolic``.

Run: PYTHONPATH=. python benchmarks/prove.py [--no-z3] [--no-per-obligation] [--no-symbolic] [--baseline REV]
(writes benchmarks/results/prove.json; with --no-per-obligation, prove-whole-symbolic.json)
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from provesafe.catalog import get_protocol
from provesafe.interpretations import readings
from provesafe.params import load_params
from provesafe.prove import SPECS, memo, run_prove, z3check
from provesafe.prove.engine import build_parts, effective_deps
from provesafe.verdict import write_json_atomic

ROOT = Path(__file__).resolve().parents[1]


def _whole_run(jobs: int, root: Path = ROOT) -> dict[str, float]:
    """Wall and CPU time [s] of the whole run in a fresh interpreter (no warm caches), on the tree *root*."""
    code = ("import time, resource; from provesafe.params import load_params; "
            "from provesafe.catalog import get_protocol; from provesafe.prove import run_prove; "
            "t = time.perf_counter(); c = time.process_time(); "
            f"run_prove(get_protocol('lmk'), load_params('paper'), jobs={jobs}); "
            "ch = resource.getrusage(resource.RUSAGE_CHILDREN); "
            "print(time.perf_counter() - t, time.process_time() - c + ch.ru_utime + ch.ru_stime)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root,
                         env={**os.environ, "PYTHONPATH": str(root)})
    wall, cpu = out.stdout.strip().splitlines()[-1].split()
    return {"wall_s": round(float(wall), 2), "cpu_s": round(float(cpu), 2)}


def _symbolic_run(jobs: int, root: Path = ROOT) -> dict[str, Any]:
    """Wall and CPU time [s] of ``prove --symbolic`` (every obligation, every admissible parameter set) in a fresh
    interpreter, on the tree *root*, with its outcome counts."""
    code = ("import time, resource, collections; from provesafe.catalog import get_protocol; "
            "from provesafe.prove.parametric.run import run_prove_symbolic; "
            "t = time.perf_counter(); c = time.process_time(); "
            f"r = run_prove_symbolic(get_protocol('lmk'), jobs={jobs}); "
            "ch = resource.getrusage(resource.RUSAGE_CHILDREN); "
            "n = collections.Counter(x.evidence.get('outcome', x.verdict.value) for x in r.results); "
            "print(' '.join(f'{k}={v}' for k, v in sorted(n.items()))); "
            "print(time.perf_counter() - t, time.process_time() - c + ch.ru_utime + ch.ru_stime)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root,
                         env={**os.environ, "PYTHONPATH": str(root)})
    *_, outcomes, times = out.stdout.strip().splitlines()
    wall, cpu = times.split()
    return {"wall_s": round(float(wall), 2), "cpu_s": round(float(cpu), 2), "outcomes": outcomes}


def _command(jobs: int, root: Path, dest: Path) -> float:
    """Wall time [s] of ``provesafe prove --format json --workers JOBS`` (imports included); output in *dest*."""
    t = time.perf_counter()
    with dest.open("w") as fh:
        subprocess.run([sys.executable, "-c", "import sys; from provesafe.cli import main; sys.exit(main())",
                        "prove", "--format", "json", "--workers", str(jobs)], stdout=fh, check=False, cwd=root,
                       env={**os.environ, "PYTHONPATH": str(root)})
    return round(time.perf_counter() - t, 2)


def _export(rev: str, dest: Path) -> Path:
    """The tree of git revision *rev* exported into *dest* (no checkout of the work tree is touched)."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def whole_runs(baseline: str | None, symbolic: bool = True) -> dict[str, Any]:
    """The whole runs of this tree (and of *baseline*'s, side by side), with the command's verdicts compared;
    with *symbolic*, the symbolic run (every parameter set) of this tree beside them."""
    import tempfile

    out: dict[str, Any] = {"load_before": os.getloadavg()}
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": ROOT}
        if baseline:
            (Path(tmp) / "base").mkdir()
            trees[f"baseline {baseline}"] = _export(baseline, Path(tmp) / "base")
        for name, root in trees.items():
            rec: dict[str, Any] = {}
            for j in (1, 2):
                rec[f"run_prove_{j}_worker"] = _whole_run(j, root)
            rec["command_2_workers_wall_s"] = _command(2, root, Path(tmp) / f"{len(out)}-2.json")
            if symbolic and name == "this tree":
                rec["symbolic_2_workers"] = _symbolic_run(2, root)
            out[name] = rec
            print(f"{name:24s} " + ", ".join(f"{k} {v}" for k, v in rec.items()))
        if baseline:
            same = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "verdicts_same.py"),
                                   str(Path(tmp) / "2-2.json"), str(Path(tmp) / "1-2.json")],
                                  capture_output=True, text=True, check=False)
            out["verdicts_identical_to_baseline"] = same.returncode == 0
            out["verdicts_check"] = same.stdout.strip().splitlines()[-1]
            print("verdicts vs baseline:", out["verdicts_check"])
    out["load_after"] = os.getloadavg()
    return out


def main() -> None:
    use_z3 = "--no-z3" not in sys.argv
    baseline = sys.argv[sys.argv.index("--baseline") + 1] if "--baseline" in sys.argv else None
    protocol, params = get_protocol("lmk"), load_params("paper")
    rows: list[dict[str, Any]] = []
    t_all = time.perf_counter()
    load0 = os.getloadavg()
    for oid, spec in ({} if "--no-per-obligation" in sys.argv else SPECS).items():
        t0 = time.perf_counter()
        res = run_prove(protocol, params, obligations=[oid])
        dt = time.perf_counter() - t0
        z3_time = 0.0
        agree = disagree = z3_unknown = 0
        if use_z3 and z3check.available() and spec.build is not None:
            for interp, ob in zip(readings(effective_deps(spec, protocol, params)), res.results, strict=True):
                for part, ev in zip(build_parts(spec, protocol, params, interp), ob.evidence["parts"], strict=True):
                    claim = memo.substituted(part.claim, params.subs(part.cls))
                    t1 = time.perf_counter()
                    z = z3check.check(claim, strict=part.strict, timeout_ms=5000)
                    z3_time += time.perf_counter() - t1
                    exact = {"proved": "holds", "refuted": "violated"}.get(ev["status"])
                    if z not in ("holds", "violated") or exact is None:
                        z3_unknown += 1
                    elif z == exact:
                        agree += 1
                    else:
                        disagree += 1
        rows.append({"obligation": oid, "readings": len(res.results), "seconds": round(dt, 3),
                     "counts": res.counts(), "z3_seconds": round(z3_time, 3), "z3_agree": agree,
                     "z3_disagree": disagree, "z3_unknown_or_skipped": z3_unknown})
        print(f"{oid:30s} {len(res.results):3d} readings {dt:8.2f} s   z3 {z3_time:7.2f} s "
              f"agree {agree:3d} disagree {disagree:2d} unknown {z3_unknown:3d}")
    total = time.perf_counter() - t_all
    exact_total = sum(float(r["seconds"]) for r in rows)
    z3_total = sum(float(r["z3_seconds"]) for r in rows)
    print(f"{'total (exact + z3)':30s} {total:8.2f} s   exact {exact_total:.2f} s, z3 {z3_total:.2f} s")
    whole = whole_runs(baseline, symbolic="--no-symbolic" not in sys.argv)
    import datetime

    out = {"benchmark": "prove", "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="minutes"),
           "machine": platform.platform(), "cores": os.cpu_count(),
           "python": platform.python_version(), "load_average_at_start": load0, "total_seconds": round(total, 3),
           "exact_seconds": round(exact_total, 3), "z3_seconds": round(z3_total, 3),
           "whole_runs": whole, "rows": rows}
    # a run without the per-obligation table keeps the full table's file as it is
    name = "prove-whole-symbolic.json" if not rows else "prove.json"
    path = Path(__file__).resolve().parent / "results" / name
    write_json_atomic(path, out)


if __name__ == "__main__":
    main()
