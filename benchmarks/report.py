"""Benchmark: the end-to-end `provesafe report` on the paper's parameters with the default budgets.

Target (issue 7): < 3 minutes on 2 cores. Runs the real command in a subprocess into a temporary folder,
prints a table (total and per stage) and writes benchmarks/results/report.json.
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

ROOT = Path(__file__).resolve().parents[1]


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "report"
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "provesafe.cli", "report", "--out", str(out)], env=env,
                              capture_output=True, text=True, check=False)
        total = time.perf_counter() - t0
        stages = json.loads((out / "timings.json").read_text()) if (out / "timings.json").exists() else {}
    result = {"benchmark": "report", "date": date.today().isoformat(), "cpus": os.cpu_count(),
              "machine": platform.platform(), "python": platform.python_version(), "exit_code": proc.returncode,
              "total_seconds": round(total, 1), "stage_seconds": stages, "target_seconds": 180}
    print(f"{'stage':12s} {'seconds':>8s}")
    for k, v in stages.items():
        print(f"{k:12s} {v:8.1f}")
    print(f"{'total':12s} {total:8.1f}   (target < 180 s; stages run on 2 worker processes side by side)")
    path = ROOT / "benchmarks" / "results" / "report.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(result, indent=2) + "\n")
    return 0 if proc.returncode in (0, 1) else proc.returncode


if __name__ == "__main__":
    raise SystemExit(main())
