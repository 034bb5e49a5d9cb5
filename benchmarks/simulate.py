"""Benchmark of the simulator: the Fig. 4 sweep with the fast MPC path (batched interior point, all
shares in lockstep) against the per-vehicle cvxpy reference, side by side in one run.

* Fast: the full sweep (IV share 0..100 % in 10 % steps, 12 vehicles, 1000 slots), exactly as
  ``scenarios.fig4`` runs it (lockstep threads sharing one ``FastMPC``), timed end to end.
* Reference: the same 11 scenarios SHORTENED to ``--ref-steps`` slots, every MPC (5) solved by
  ``certify.mpc.solve_mpc_cvxpy`` one vehicle at a time; its cost per solve (simulator included) is
  extrapolated to the number of solves of the full sweep. The fast path runs the same shortened
  scenarios too (like-for-like ratio and the trajectory difference max |x_fast - x_ref|).
* Two-vehicle solver-free throughput (iv_choice brake / max-feasible) in floats and exact rationals.

Run: PYTHONPATH=. python benchmarks/simulate.py [--quick] [--ref-steps N]. Prints a table, writes
benchmarks/results/simulate.json.
"""

from __future__ import annotations

import argparse
import datetime
import functools
import json
import os
import platform
import subprocess
import time
from dataclasses import replace
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from provesafe.params import load_params
from provesafe.protocols import get_protocol
from provesafe.sim import run
from provesafe.sim.fastmpc import FastMPC, run_lockstep
from provesafe.sim.scenarios import fig4_scenario, throughput, two_vehicle
from provesafe.verdict import write_json_atomic


def machine() -> dict[str, Any]:
    """nproc, CPU model, load average and date of the run."""
    try:
        nproc = int(subprocess.run(["nproc"], capture_output=True, text=True, check=True).stdout.strip())
    except (OSError, subprocess.CalledProcessError, ValueError):
        nproc = os.cpu_count() or 0
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": nproc, "cpu_model": model, "load_average": list(os.getloadavg()),
            "python": platform.python_version(), "numpy": np.__version__,
            "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")}


def sweep(protocol: Any, params: Any, shares: list[float], steps: int, solver: FastMPC) -> tuple[list[Any], float]:
    """The fig4 driver's lockstep sweep with an explicit solver (to read its counters)."""
    scenarios = [fig4_scenario(s, n=12, steps=steps) for s in shares]
    for sc in scenarios:
        run(replace(sc, steps=0), protocol, params)
    t = time.perf_counter()
    jobs = [functools.partial(_one, sc, protocol, params) for sc in scenarios]
    traces = run_lockstep(jobs, solver)
    return traces, time.perf_counter() - t


def _one(sc: Any, protocol: Any, params: Any, solver: Any) -> Any:
    return run(sc, protocol, params, solver=solver)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shares 0, 50, 100 % only")
    ap.add_argument("--ref-steps", type=int, default=40, help="slots of the shortened reference runs")
    args = ap.parse_args()
    protocol, params = get_protocol("lmk"), load_params("paper")
    shares = [0.0, 0.5, 1.0] if args.quick else [k / 10 for k in range(11)]
    run(fig4_scenario(1.0, n=12, steps=3), protocol, params)  # compile models and lambdified functions
    run(fig4_scenario(1.0, n=12, steps=3), protocol, params, reference=True)
    rows: list[tuple[str, str, str]] = []

    fast = FastMPC()
    traces, t_sweep = sweep(protocol, params, shares, 1000, fast)
    solves = sum(tr.meta["counts"]["solves"] for tr in traces)
    points = []
    for s, tr in zip(shares, traces, strict=True):
        q, sp, v, formed = throughput(tr, float(Fraction(5, 2)))
        points.append({"share": s, "throughput": q, "spacing": sp, "speed": v, "formed": formed})
    rows.append(("fig4 sweep, fast (lockstep IPM)", f"{t_sweep:.1f} s",
                 f"{len(shares)} shares x 12 veh x 1000 slots; {solves} MPC solves, {fast.fallbacks} Clarabel "
                 f"fallbacks, {fast.ipm_iterations / max(fast.problems, 1):.1f} IPM iterations/solve"))

    short_fast = FastMPC()
    s_traces, t_fast_short = sweep(protocol, params, shares, args.ref_steps, short_fast)
    t = time.perf_counter()
    r_traces = [run(fig4_scenario(s, n=12, steps=args.ref_steps), protocol, params, reference=True) for s in shares]
    t_ref_short = time.perf_counter() - t
    ref_solves = sum(tr.meta["counts"]["solves"] for tr in r_traces)
    diff = max(float(np.abs(a.x - b.x).max()) for a, b in zip(s_traces, r_traces, strict=True))
    vdiff = max(float(np.abs(a.v - b.v).max()) for a, b in zip(s_traces, r_traces, strict=True))
    ref_per_solve = t_ref_short / max(ref_solves, 1)
    ref_full = ref_per_solve * solves
    rows.append((f"same, {args.ref_steps} slots: per-vehicle cvxpy reference", f"{t_ref_short:.1f} s",
                 f"{ref_solves} solves, {1e3 * ref_per_solve:.2f} ms/solve incl. simulator"))
    rows.append((f"same, {args.ref_steps} slots: fast", f"{t_fast_short:.2f} s",
                 f"{1e3 * t_fast_short / max(ref_solves, 1):.3f} ms/solve; ratio {t_ref_short / t_fast_short:.1f}x"))
    rows.append(("reference extrapolated to the full sweep", f"{ref_full:.0f} s",
                 f"{ref_per_solve * 1e3:.2f} ms x {solves} solves (EXTRAPOLATED, not run)"))
    rows.append(("speed-up: extrapolated reference / fast sweep", f"{ref_full / t_sweep:.1f}x",
                 f"max |x_fast - x_ref| = {diff:.2e} m, |v| {vdiff:.2e} m/s over {args.ref_steps} slots"))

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
        print(f"{name:<{width}}  {value:>12}  {note}")
    out = {"machine": machine(), "fig4_sweep_seconds": t_sweep, "fig4_shares": shares, "fig4_points": points,
           "fig4_solves": solves, "fallbacks": fast.fallbacks, "ipm_calls": fast.ipm_calls,
           "ipm_iterations_per_solve": fast.ipm_iterations / max(fast.problems, 1),
           "reference": {"steps": args.ref_steps, "seconds": t_ref_short, "solves": ref_solves,
                         "seconds_per_solve": ref_per_solve, "extrapolated_full_sweep_seconds": ref_full,
                         "fast_seconds_same_runs": t_fast_short, "fast_fallbacks_same_runs": short_fast.fallbacks},
           "speedup_vs_extrapolated_reference": ref_full / t_sweep,
           "speedup_same_short_runs": t_ref_short / t_fast_short,
           "max_position_difference": diff, "max_speed_difference": vdiff,
           "two_vehicle_slots_per_second": rates, "rows": rows}
    Path("benchmarks/results").mkdir(parents=True, exist_ok=True)
    write_json_atomic("benchmarks/results/simulate.json", json.loads(json.dumps(out, default=float)))


if __name__ == "__main__":
    main()
