"""Benchmark of `provesafe prove` on the paper's parameters: time per obligation and in total,
beside z3 deciding the same claims (when z3-solver is installed).

Per obligation: one process, obligations in the default order (caches shared as in a full run).
Then the whole run in a fresh state with 1 and with 2 worker processes (``run_prove(jobs=...)``).

Run: PYTHONPATH=. python benchmarks/prove.py [--no-z3]  (writes benchmarks/results/prove.json)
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


def _whole_run(jobs: int) -> float:
    """Wall time [s] of the whole run in a fresh interpreter (no warm caches)."""
    code = ("import time; from provesafe.params import load_params; from provesafe.catalog import get_protocol; "
            "from provesafe.prove import run_prove; t = time.perf_counter(); "
            f"run_prove(get_protocol('lmk'), load_params('paper'), jobs={jobs}); print(time.perf_counter() - t)")
    root = Path(__file__).resolve().parents[1]
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=root,
                         env={**os.environ, "PYTHONPATH": str(root)})
    return float(out.stdout.strip().splitlines()[-1])


def main() -> None:
    use_z3 = "--no-z3" not in sys.argv
    protocol, params = get_protocol("lmk"), load_params("paper")
    rows: list[dict[str, Any]] = []
    t_all = time.perf_counter()
    for oid, spec in SPECS.items():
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
    whole = {str(j): round(_whole_run(j), 3) for j in (1, 2)}
    print(f"whole run, fresh process: 1 worker {whole['1']:.2f} s, 2 workers {whole['2']:.2f} s")
    out = {"benchmark": "prove", "machine": platform.platform(), "cores": os.cpu_count(),
           "python": platform.python_version(), "total_seconds": round(total, 3),
           "exact_seconds": round(exact_total, 3), "z3_seconds": round(z3_total, 3),
           "whole_run_seconds_by_workers": whole, "rows": rows}
    path = Path(__file__).resolve().parent / "results" / "prove.json"
    write_json_atomic(path, out)


if __name__ == "__main__":
    main()
