"""Benchmark of the simulator: the Fig. 4 sweep with the fast MPC path against the per-vehicle cvxpy
reference, side by side in one run.

* Fast: the full sweep (IV share 0..100 % in 10 % steps, 12 vehicles, 1000 slots), exactly as
  ``scenarios.fig4`` runs it (lockstep threads sharing one ``FastMPC``; each vehicle's solve warm-started
  from its previous slot's active set, every answer KKT-checked), timed end to end. Also timed: the same
  sweep with the warm start switched off (batched interior point only), for the contribution of each part.
* Reference: the SAME 11 scenarios (by default the full 1000 slots; ``--ref-steps`` shortens both sides),
  every MPC (5) solved by ``mpc.solve_mpc_cvxpy`` (cvxpy DPP problem compiled once per model and
  objective shape, Clarabel, tolerance 1e-10), one vehicle at a time, one scenario after the other, with
  the same simulator around it. Ratio = reference wall time / fast wall time on the same runs; the
  trajectory difference is max |x_fast - x_ref| and max |v_fast - v_ref| over every vehicle and slot.
* Two-vehicle solver-free throughput (iv_choice brake / max-feasible) in floats and exact rationals.

Run: PYTHONPATH=. python benchmarks/simulate.py [--quick] [--ref-steps N]. Prints a table, writes
benchmarks/results/simulate.json. A default run takes about 5 minutes on 2 cores (the reference ~4.5).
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

from provesafe.catalog import get_protocol
from provesafe.mpc import FastMPC, Outcome, run_lockstep, solve_mpc_cvxpy
from provesafe.params import load_params
from provesafe.sim import run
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
    """The fig4 driver's lockstep sweep with an explicit solver (to read its counters). Not timed, like the
    reference's one-time cvxpy compilation: the solver's one-time compilation (models, templates), by a
    3-slot warm-up run of every share with the same solver, whose counters are then reset."""
    scenarios = [fig4_scenario(s, n=12, steps=steps) for s in shares]
    run_lockstep([functools.partial(_one, replace(sc, steps=3), protocol, params) for sc in scenarios], solver)
    solver.reset_counters()
    t = time.perf_counter()
    jobs = [functools.partial(_one, sc, protocol, params) for sc in scenarios]
    traces = run_lockstep(jobs, solver)
    return traces, time.perf_counter() - t


class SampledFastMPC(FastMPC):
    """``FastMPC`` that keeps the requests and answers of every ``every``-th call (references only) for an
    open-loop comparison with the reference on the fast run's own states."""

    def __init__(self, every: int = 20) -> None:
        super().__init__()
        self.every = every
        self.calls = 0
        self.samples: list[tuple[Any, Any]] = []

    def reset_counters(self) -> None:
        super().reset_counters()
        self.calls = 0
        self.samples = []

    def solve_batch(self, requests: Any, keys: Any = None) -> Any:
        out = super().solve_batch(requests, keys)
        if self.calls % self.every == 0:
            self.samples += list(zip(requests, out, strict=True))
        self.calls += 1
        return out


def open_loop(samples: list[tuple[Any, Any]]) -> dict[str, Any]:
    """Each sampled request solved again by ``solve_mpc_cvxpy``: max |first move difference| over the answers
    cvxpy reports accurate, and how many it does not."""
    worst, inaccurate = 0.0, 0
    paths: dict[str, int] = {}
    for (model, obj, state), fast in samples:
        ref = solve_mpc_cvxpy(model, obj, state)
        paths[fast.status.solver] = paths.get(fast.status.solver, 0) + 1
        if ref.status.outcome is Outcome.UNKNOWN or ref.first is None or fast.first is None:
            inaccurate += 1
            continue
        worst = max(worst, abs(ref.first - fast.first))
    return {"samples": len(samples), "max_first_move_difference": worst, "reference_inaccurate": inaccurate,
            "fast_paths": paths}


def _first_inaccurate(trace: Any) -> int:
    """The first slot at which some reference solve was not accurate (the run's length if none)."""
    for t in range(trace.status.shape[0]):
        if any("unknown" in str(s) or "disagrees" in str(s) for s in trace.status[t]):
            return t
    return int(trace.status.shape[0] - 1)


def reference(protocol: Any, params: Any, shares: list[float], steps: int) -> tuple[list[Any], float]:
    """The same scenarios with every MPC (5) solved by the per-vehicle cvxpy reference, one run after another."""
    t = time.perf_counter()
    traces = [run(fig4_scenario(s, n=12, steps=steps), protocol, params, reference=True) for s in shares]
    return traces, time.perf_counter() - t


def _one(sc: Any, protocol: Any, params: Any, solver: Any) -> Any:
    return run(sc, protocol, params, solver=solver)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="shares 0, 50, 100 % only")
    ap.add_argument("--ref-steps", type=int, default=1000,
                    help="slots of the side-by-side runs (1000: the full sweep; fewer: both sides shortened)")
    args = ap.parse_args()
    protocol, params = get_protocol("lmk"), load_params("paper")
    shares = [0.0, 0.5, 1.0] if args.quick else [k / 10 for k in range(11)]
    for share in shares:  # one-time compilation (models, lambdified functions, cvxpy DPP problems), not timed
        run(fig4_scenario(share, n=12, steps=3), protocol, params)
        run(fig4_scenario(share, n=12, steps=3), protocol, params, reference=True)
    rows: list[tuple[str, str, str]] = []

    fast: FastMPC = SampledFastMPC()
    traces, t_sweep = sweep(protocol, params, shares, 1000, fast)
    solves = sum(tr.meta["counts"]["solves"] for tr in traces)
    points = []
    for s, tr in zip(shares, traces, strict=True):
        q, sp, v, formed = throughput(tr, float(Fraction(5, 2)))
        points.append({"share": s, "throughput": q, "spacing": sp, "speed": v, "formed": formed})
    rows.append(("fig4 sweep, fast (warm active set + IPM)", f"{t_sweep:.1f} s",
                 f"{len(shares)} shares x 12 veh x 1000 slots; {solves} MPC solves: {fast.active_set_hits} by the "
                 f"warm active set, {fast.ipm_solved} by the IPM "
                 f"({fast.ipm_calls} calls), {fast.fallbacks} Clarabel fallbacks"))
    cold = FastMPC(warm=False)
    c_traces, t_cold = sweep(protocol, params, shares, 1000, cold)
    cdiff = max(float(np.abs(a.x - b.x).max()) for a, b in zip(traces, c_traces, strict=True))
    rows.append(("fig4 sweep, fast without warm start (IPM only)", f"{t_cold:.1f} s",
                 f"{cold.ipm_iterations / max(cold.problems, 1):.1f} IPM iterations/solve, {cold.fallbacks} fallbacks; "
                 f"max |x_warm - x_cold| = {cdiff:.1e} m"))

    if args.ref_steps == 1000:
        s_traces, t_fast_same, same_fast = traces, t_sweep, fast
    else:
        same_fast = FastMPC()
        s_traces, t_fast_same = sweep(protocol, params, shares, args.ref_steps, same_fast)
    r_traces, t_ref = reference(protocol, params, shares, args.ref_steps)
    ref_solves = sum(tr.meta["counts"]["solves"] for tr in r_traces)
    fast_solves = sum(tr.meta["counts"]["solves"] for tr in s_traces)
    cut = [_first_inaccurate(tr) for tr in r_traces]
    pairs = list(zip(s_traces, r_traces, cut, strict=True))
    diff = max(float(np.abs(a.x[: c + 1] - b.x[: c + 1]).max()) for a, b, c in pairs)
    vdiff = max(float(np.abs(a.v[: c + 1] - b.v[: c + 1]).max()) for a, b, c in pairs)
    diff_all = max(float(np.abs(a.x - b.x).max()) for a, b in zip(s_traces, r_traces, strict=True))
    unknown = sum(tr.meta["counts"]["unknown"] + tr.meta["counts"]["solver-disagrees"] for tr in r_traces)
    ref_per_solve = t_ref / max(ref_solves, 1)
    label = "full sweep" if args.ref_steps == 1000 else f"sweep shortened to {args.ref_steps} slots"
    rows.append((f"{label}: per-vehicle cvxpy reference", f"{t_ref:.1f} s",
                 f"{ref_solves} solves, {1e3 * ref_per_solve:.2f} ms/solve incl. simulator; {unknown} inaccurate"))
    rows.append((f"{label}: fast, same runs", f"{t_fast_same:.2f} s",
                 f"{fast_solves} solves, {1e3 * t_fast_same / max(fast_solves, 1):.3f} ms/solve incl. simulator"))
    rows.append(("speed-up, measured side by side", f"{t_ref / t_fast_same:.1f}x", ""))
    rows.append(("max |x_fast - x_ref|, |v_fast - v_ref| while the reference is accurate", f"{diff:.1e} m",
                 f"{vdiff:.1e} m/s; compared up to the first inaccurate reference slot of each scenario: "
                 f"{cut} of {args.ref_steps}"))
    rows.append(("max |x_fast - x_ref| over the whole runs", f"{diff_all:.1e} m",
                 "after an inaccurate cvxpy answer the reference engine brakes (solver-disagrees), so it leaves "
                 "the optimal trajectory"))

    assert isinstance(fast, SampledFastMPC)
    ol = open_loop(fast.samples)
    rows.append(("open loop: the fast run's states (every 20th slot) re-solved by cvxpy",
                 f"{ol['max_first_move_difference']:.1e} m/s",
                 f"max |first move difference| over {ol['samples'] - ol['reference_inaccurate']} accurate cvxpy "
                 f"answers; {ol['reference_inaccurate']} of {ol['samples']} inaccurate; fast paths {ol['fast_paths']}"))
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
           "active_set_hits": fast.active_set_hits, "active_set_tries": fast.active_set_tries,
           "ipm_solved": fast.ipm_solved,
           "cold_sweep_seconds": t_cold, "cold_ipm_iterations_per_solve": cold.ipm_iterations / max(cold.problems, 1),
           "cold_fallbacks": cold.fallbacks, "max_position_difference_warm_cold": cdiff,
           "reference": {"steps": args.ref_steps, "seconds": t_ref, "solves": ref_solves,
                         "seconds_per_solve": ref_per_solve, "inaccurate": unknown,
                         "fast_seconds_same_runs": t_fast_same, "fast_solves_same_runs": fast_solves,
                         "fast_fallbacks_same_runs": same_fast.fallbacks},
           "speedup_side_by_side": t_ref / t_fast_same,
           "max_position_difference": diff, "max_speed_difference": vdiff, "compared_up_to_slot": cut,
           "max_position_difference_whole_runs": diff_all,
           "open_loop": ol, "two_vehicle_slots_per_second": rates, "rows": rows}
    Path("benchmarks/results").mkdir(parents=True, exist_ok=True)
    write_json_atomic("benchmarks/results/simulate.json", json.loads(json.dumps(out, default=float)))


if __name__ == "__main__":
    main()
