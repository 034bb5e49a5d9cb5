"""Benchmark (issue 17): ``provesafe report --grid`` on a 12-set grid, three ways side by side in one run.

The grid: the paper's parameters with h in {0.01, 0.05, 0.1} s x d_min in {0, 1, 2, 3} m (12 sets), the cheap
prove stage with a few obligations (``--stages prove --obligation ...``), no stored counterexamples. Each way is
the command end to end in a fresh interpreter (imports included), timed wall clock and CPU (the command's own
process and its children; a Dask cluster's workers run in the benchmark's process tree, so their CPU is the
benchmark's, reported apart):

1. ``--workers 1``: the sets one after another in the command's process;
2. ``--workers 2``: two sets side by side on two spawned local processes;
3. ``--scheduler ADDR``: a ``dask.distributed.LocalCluster`` of 2 worker processes (1 thread each) started by this
   script before the command (its start-up timed apart).

Per-set seconds come from each run's ``OUT/timings.json`` (a set's wall time inside its worker). The three runs
must write the same index and the same per-set verdicts (checked; a difference fails the benchmark). Writes
benchmarks/results/grid.json; prints a table.

Usage: PYTHONPATH=. nice python benchmarks/grid.py [--obligation ID ...] [--keep DIR]
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from provesafe.verdict import write_json_atomic

ROOT = Path(__file__).resolve().parents[1]
GRID = """# benchmarks/grid.py: 3 x 4 = 12 parameter sets around the paper's
name = "bench"
h = [0.01, 0.05, 0.1]
d_min = [0, 1, 2, 3]
horizon = 10
lane_width = 3.7

[iv]
a_min = -8
a_max = 4
v_max = 42

[hv]
a_min = -6
a_max = 4
v_max = 42
"""
OBLIGATIONS = ("d0.floor", "thm1.min-gap", "thm3.ds-min-gap")


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def run_once(grid: Path, out: Path, obligations: list[str], extra: list[str]) -> dict[str, Any]:
    cmd = [sys.executable, "-m", "provesafe.cli", "report", "--grid", str(grid), "--out", str(out), "--stages",
           "prove", "--known", "none", "--format", "json", *[a for o in obligations for a in ("--obligation", o)],
           *extra]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cpu0, t0 = _children_cpu(), time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, check=False)
    wall, cpu = time.perf_counter() - t0, _children_cpu() - cpu0
    if proc.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(cmd)} exited {proc.returncode}: {proc.stderr[-2000:]}")
    timings = json.loads((out / "timings.json").read_text())
    per_set = [v["seconds"] for v in timings.values()]
    return {"command": " ".join(cmd[1:]), "wall_s": round(wall, 2), "cpu_s": round(cpu, 2),
            "per_set_s": {"mean": round(statistics.mean(per_set), 3), "median": round(statistics.median(per_set), 3),
                          "min": round(min(per_set), 3), "max": round(max(per_set), 3),
                          "sum": round(sum(per_set), 2)},
            "sets": len(per_set)}


def _outputs(out: Path) -> dict[str, str]:
    files = {"index.json": (out / "index.json").read_text()}
    for d in sorted(out.glob("lmk-*")):
        files[f"{d.name}/verdicts.json"] = (d / "verdicts.json").read_text()
    return files


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--obligation", action="append", default=None)
    ap.add_argument("--keep", metavar="DIR", default=None, help="write the three grid reports here (default: temp)")
    args = ap.parse_args()
    obligations = args.obligation or list(OBLIGATIONS)
    from dask.distributed import LocalCluster

    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(args.keep) if args.keep else Path(tmp)
        base.mkdir(parents=True, exist_ok=True)
        grid = base / "bench-grid.toml"
        grid.write_text(GRID)
        runs: dict[str, Any] = {}
        runs["1 worker"] = run_once(grid, base / "one", obligations, ["--workers", "1"])
        runs["2 local workers"] = run_once(grid, base / "two", obligations, ["--workers", "2"])
        t0 = time.perf_counter()
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            startup = time.perf_counter() - t0
            dask = run_once(grid, base / "dask", obligations, ["--scheduler", cluster.scheduler_address])
        dask["cluster_startup_s"] = round(startup, 2)
        dask["note"] = ("cpu_s is the command's process only; the cluster's 2 worker processes are this script's "
                        "children and not counted")
        runs["LocalCluster (2 processes)"] = dask
        same = _outputs(base / "one") == _outputs(base / "two") == _outputs(base / "dask")
    load_after = os.getloadavg()
    if not same:
        raise SystemExit("the three runs wrote different index or verdict files")
    doc = {"benchmark": "grid", "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
           "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "platform": platform.platform()},
           "load_average_before": [round(x, 2) for x in load_before],
           "load_average_after": [round(x, 2) for x in load_after],
           "grid": "h in {0.01, 0.05, 0.1} x d_min in {0, 1, 2, 3} (12 sets), paper's other values",
           "stages": ["prove"], "obligations": obligations, "same_outputs": same, "runs": runs}
    write_json_atomic(ROOT / "benchmarks" / "results" / "grid.json", doc)
    print(f"report --grid, 12 sets, prove stage ({', '.join(obligations)}); load before {load_before[0]:.2f}, "
          f"after {load_after[0]:.2f}; identical outputs: {same}")
    print(f"{'way':28s} {'wall s':>8s} {'cpu s':>8s} {'per set s (mean/median/max)':>30s}")
    for name, r in runs.items():
        p = r["per_set_s"]
        print(f"{name:28s} {r['wall_s']:8.2f} {r['cpu_s']:8.2f} {p['mean']:10.3f} {p['median']:9.3f} {p['max']:9.3f}")
    print(f"LocalCluster start-up: {dask['cluster_startup_s']:.2f} s (not in its wall time)")


if __name__ == "__main__":
    main()
