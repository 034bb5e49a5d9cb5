"""Benchmark: the end-to-end `provesafe report` on the paper's parameters with the default budgets.

Target (issue 16 item 4): < 2 minutes on 2 cores (issue 7: < 3). Runs the real command in a subprocess into a
temporary folder, prints a table (total and per stage) and writes benchmarks/results/report.json. With
``--baseline REV`` the same command is run first on the tree of git revision REV (exported to a temporary
folder, nothing checked out), then on this tree, in the same run; the machine's load average is recorded
before and after each.

Run: python benchmarks/report.py [--baseline REV]
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from datetime import date
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]


def _export(rev: str, dest: Path) -> Path:
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev], capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    return dest


def _one(tree: Path, tmp: Path) -> dict[str, Any]:
    """The report command on *tree* (its own code on PYTHONPATH, its own reports/ for the known repairs)."""
    out = tmp / "report"
    env = dict(os.environ, PYTHONPATH=str(tree))
    load = os.getloadavg()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "provesafe.cli", "report", "--out", str(out)], env=env, cwd=tree,
                          capture_output=True, text=True, check=False)
    total = time.perf_counter() - t0
    stages = json.loads((out / "timings.json").read_text()) if (out / "timings.json").exists() else {}
    return {"exit_code": proc.returncode, "total_seconds": round(total, 1), "stage_seconds": stages,
            "load_before": load, "load_after": os.getloadavg()}


def main() -> int:
    baseline = sys.argv[sys.argv.index("--baseline") + 1] if "--baseline" in sys.argv else None
    runs: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        if baseline:
            (Path(tmp) / "base").mkdir()
            (Path(tmp) / "b").mkdir()
            base = _export(baseline, Path(tmp) / "base")
            runs[f"baseline {baseline}"] = _one(base, Path(tmp) / "b")
        (Path(tmp) / "t").mkdir()
        runs["this tree"] = _one(ROOT, Path(tmp) / "t")
    result = {"benchmark": "report", "date": date.today().isoformat(), "cpus": os.cpu_count(),
              "machine": platform.platform(), "python": platform.python_version(), "target_seconds": 120,
              "runs": runs}
    for name, r in runs.items():
        print(f"{name}: total {r['total_seconds']:.1f} s (exit {r['exit_code']}, load {r['load_before'][0]:.2f} -> "
              f"{r['load_after'][0]:.2f}); " + ", ".join(f"{k} {v:.1f} s" for k, v in r["stage_seconds"].items()))
    path = ROOT / "benchmarks" / "results" / "report.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2) + "\n")
    return 0 if all(r["exit_code"] in (0, 1) for r in runs.values()) else 2


if __name__ == "__main__":
    raise SystemExit(main())
