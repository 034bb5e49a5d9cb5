"""Benchmark of the simulator: Fig. 4 sweep (fast path vs the per-vehicle cvxpy reference) and the
solver-free single-lane two-vehicle throughput (slots per second) for iv_choice brake / max-feasible.

Run: PYTHONPATH=. python benchmarks/simulate.py [--quick]. Prints a table, writes
benchmarks/results/simulate.json.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from dataclasses import replace
from pathlib import Path

from provesafe.params import load_params
from provesafe.protocols import get_protocol
from provesafe.sim import run
from provesafe.sim.scenarios import fig4, fig4_scenario, two_vehicle
from provesafe.verdict import write_json_atomic


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller sweep")
    args = ap.parse_args()
    protocol, params = get_protocol("lmk"), load_params("paper")
    rows = []
    # warm up compilation caches (models, lambdify) so that timings measure simulation
    run(fig4_scenario(0.5, n=4, steps=5), protocol, params)
    t = time.perf_counter()
    points = fig4(protocol, params, shares=[0.0, 0.5, 1.0] if args.quick else None)
    sweep = time.perf_counter() - t
    rows.append(("fig4 sweep (fast path)", f"{sweep:.1f} s", f"{len(points)} shares, 12 vehicles, 1000 slots"))
    # side by side on one scenario: fast vs per-vehicle cvxpy reference (same horizon)
    sc = fig4_scenario(1.0, n=6, steps=100)
    t = time.perf_counter()
    fast = run(sc, protocol, params)
    t_fast = time.perf_counter() - t
    t = time.perf_counter()
    ref = run(sc, protocol, params, reference=True)
    t_ref = time.perf_counter() - t
    diff = float(abs(fast.x - ref.x).max())
    n_solves = fast.meta["counts"]["solves"]
    rows.append(("fig4 100% IV, 6 veh, 100 slots: fast", f"{t_fast:.2f} s", f"{1e3 * t_fast / n_solves:.3f} ms/solve"))
    rows.append(("same, per-vehicle cvxpy reference", f"{t_ref:.2f} s", f"{1e3 * t_ref / n_solves:.3f} ms/solve"))
    rows.append(("speed-up (reference / fast)", f"{t_ref / t_fast:.1f}x", f"max |x_fast - x_ref| = {diff:.2e} m"))
    rates = {}
    for choice in ("brake", "max-feasible"):
        sc2 = two_vehicle(gap=30, v=20, vL=20, lead_accel=-3, lead_slots=300, steps=1000, iv_choice=choice)
        run(replace(sc2, steps=5), protocol, params)
        t = time.perf_counter()
        run(sc2, protocol, params)
        rates[choice] = 1000 / (time.perf_counter() - t)
        rows.append((f"two vehicles, 1000 slots, {choice} (float)", f"{rates[choice]:.0f} slots/s", ""))
        t = time.perf_counter()
        run(replace(sc2, steps=100), protocol, params, exact=True)
        rows.append((f"two vehicles, 100 slots, {choice} (exact)", f"{100 / (time.perf_counter() - t):.0f} slots/s",
                     ""))
    width = max(len(r[0]) for r in rows)
    for name, value, note in rows:
        print(f"{name:<{width}}  {value:>14}  {note}")
    out = {"machine": {"python": platform.python_version(), "cpus": 2}, "fig4_sweep_seconds": sweep,
           "fig4_points": [p.__dict__ for p in points], "fast_seconds": t_fast, "reference_seconds": t_ref,
           "speedup": t_ref / t_fast, "max_position_difference": diff, "solves": n_solves,
           "two_vehicle_slots_per_second": rates, "rows": rows}
    Path("benchmarks/results").mkdir(parents=True, exist_ok=True)
    write_json_atomic("benchmarks/results/simulate.json", json.loads(json.dumps(out, default=float)))


if __name__ == "__main__":
    main()
