"""Benchmark of the exact multi-lane replay (Fractions, turning poses as ball enclosures) beside the float run.

On the paper's Fig. 5 world (six vehicles, three lane changes, 800 slots) and on a multi-lane counterexample:
wall time of the float run and of the exact replay, how many steps the replay covers, the first step with an
enclosure, the widest enclosure of a position, and the largest float-vs-exact difference of the positions.

Run: PYTHONPATH=. python benchmarks/multilane_exact.py  (writes benchmarks/results/multilane_exact.json)
"""

from __future__ import annotations

import json
import platform
import time
from pathlib import Path
from typing import Any

from provesafe.ball import Ball
from provesafe.catalog import get_protocol
from provesafe.hunt.counterexample import load_counterexample
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.sim import Scenario, run
from provesafe.sim.scenarios import fig5_scenario
from provesafe.verdict import write_json_atomic

ROOT = Path(__file__).resolve().parents[1]
FILES = ["counterexamples/lmk/hv-rule/0daa12cb0366.json"]


def compare(name: str, scenario: Scenario, params: Any, interp: Interpretation) -> dict[str, Any]:
    protocol = get_protocol("lmk")
    run(scenario, protocol, params, interp)  # compile once (models, lambdified functions), not timed
    t = time.perf_counter()
    flt = run(scenario, protocol, params, interp)
    t_float = time.perf_counter() - t
    t = time.perf_counter()
    ex = run(scenario, protocol, params, interp, exact=True)
    t_exact = time.perf_counter() - t
    rows = min(len(flt.times), len(ex.times))
    n = len(scenario.vehicles)
    diff = max(abs(float(flt.x[k][i]) - float(ex.x[k][i])) for k in range(rows) for i in range(n))
    widths = [z.width for k in range(rows) for i in range(n) for z in (ex.x[k][i], ex.y[k][i]) if isinstance(z, Ball)]
    return {"scenario": name, "slots": scenario.steps, "vehicles": n, "float_seconds": t_float,
            "exact_seconds": t_exact, "ratio": t_exact / t_float, "exact_until": ex.meta["exact_until"],
            "interval_from": ex.meta["interval_from"], "undecided": ex.meta["undecided"],
            "max_enclosure_width_m": max(widths, default=0.0), "max_float_vs_exact_m": diff,
            "lane_changes": len(ex.meta["lane_changes"]),
            "violations_float": len(flt.violations), "violations_exact": len(ex.violations)}


def main() -> None:
    params = load_params("paper")
    results = [compare("fig5 (800 slots)", fig5_scenario(steps=800), params, Interpretation())]
    for rel in FILES:
        cx = load_counterexample(ROOT / rel)
        results.append(compare(rel, cx.scenario, cx.params, cx.interpretation))
    head = ("scenario", "float s", "exact s", "ratio", "covered", "balls from", "max width m", "max |dx| m")
    print("  ".join(f"{h:>14}" for h in head))
    for r in results:
        cells = (r["scenario"][-14:], f"{r['float_seconds']:.2f}", f"{r['exact_seconds']:.2f}", f"{r['ratio']:.1f}x",
                 f"{r['exact_until']}/{r['slots']}", str(r["interval_from"]), f"{r['max_enclosure_width_m']:.1e}",
                 f"{r['max_float_vs_exact_m']:.1e}")
        print("  ".join(f"{c:>14}" for c in cells))
    out = {"machine": {"platform": platform.platform(), "python": platform.python_version(),
                       "date": time.strftime("%Y-%m-%d")}, "results": results}
    write_json_atomic(ROOT / "benchmarks/results/multilane_exact.json", json.loads(json.dumps(out, default=str)))


if __name__ == "__main__":
    main()
