"""Benchmark of `provesafe prove` on the paper's parameters: time per obligation and in total,
beside z3 deciding the same claims (when z3-solver is installed).

Run: PYTHONPATH=. python benchmarks/prove.py  (writes benchmarks/results/prove.json)
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

from provesafe.interpretations import readings
from provesafe.params import load_params
from provesafe.protocols import get_protocol
from provesafe.prove import SPECS, run_prove, z3check
from provesafe.prove.engine import effective_deps
from provesafe.verdict import write_json_atomic


def main() -> None:
    protocol, params = get_protocol("lmk"), load_params("paper")
    rows = []
    t_all = time.perf_counter()
    for oid, spec in SPECS.items():
        t0 = time.perf_counter()
        res = run_prove(protocol, params, obligations=[oid])
        dt = time.perf_counter() - t0
        z3_time = 0.0
        agree = disagree = z3_unknown = 0
        if z3check.available() and spec.build is not None:
            for interp, ob in zip(readings(effective_deps(spec, protocol, params)), res.results, strict=True):
                for part, ev in zip(spec.build(protocol, params, interp), ob.evidence["parts"], strict=True):
                    claim = part.claim.substituted(params.subs(part.cls))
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
    print(f"{'total':30s} {total:8.2f} s")
    out = {"benchmark": "prove", "machine": platform.platform(), "python": platform.python_version(),
           "total_seconds": round(total, 3), "rows": rows}
    path = Path(__file__).resolve().parent / "results" / "prove.json"
    write_json_atomic(path, out)


if __name__ == "__main__":
    main()
