"""Benchmark: rigorous interval cells per second vs per-state cvxpy/Clarabel solves of MPC (5), side by side.

On the paper's parameters, braking-feasible for single.iv.follower-iv (10 horizon margins, gap at D0), a
uniform n x n grid of cells over (v, vL) in [0, v_max]^2 with exact rational edges:

1. the engine's first stage (``certify.grid``): monotonicity of every margin proved per region between the
   clip thresholds (exact rational arithmetic; timed separately as "setup", with the symbolic caches
   cleared first), then every cell's lower bound from one outward-rounded corner value -- on one core;
2. for reference, the previous first stage (``bounds.margin_bounds``: per-cell case split and outward-rounded
   interval arithmetic) over the same cells;
3. the same states decided one by one by cvxpy + Clarabel (a random sample of the cell centres, gap at the
   hypothesis bound D0(v, vL)): MPC (5) as a pure feasibility problem (zero objective), and MPC (5) with the
   Table I follow objective; the per-state time is extrapolated to the grid (labelled so).

Ratios: cells/s of (1) divided by states/s of (3). Prints a table, writes benchmarks/results/certify.json.

Usage: PYTHONPATH=. python benchmarks/certify.py [--cells-per-axis 512 1024] [--solves 40] [--repeats 3]

``--defaults`` (issue 16): instead, the command ``provesafe certify`` with no options on the paper's parameters
(every claim, 32 cells, depth 8, cross-check, the default total budget), timed end to end in a fresh
interpreter (wall and CPU seconds, the load average before and after), beside the baseline in the same run:
the same command with ``--total-budget 0`` (no budget: what the command did before), stopped after
``--baseline-cap`` seconds (default 300) if it has not finished; with ``--baseline TREE``, also the default
command in another checkout (e.g. ``git worktree add --detach ../base REV``). Writes
benchmarks/results/certify_defaults.json.

``--repaired [--baseline TREE]`` (issue 13 item 5): ``provesafe certify`` on lmk-repaired's braking-feasible and
recursive-feasibility problems of the follower-iv / follower-hv rows at the report's budget (24 cells, depth 4,
default reading, no cross-check, no time budget), in this tree and, with ``--baseline``, in another checkout
(e.g. ``git worktree add --detach ../base main``); CPU seconds and the certified volume per obligation. Writes
benchmarks/results/certify_repaired.json.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import statistics
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from provesafe.catalog import get_protocol
from provesafe.certify import bounds, grid
from provesafe.certify.cells import enclosure, root_grid, uniform_edges
from provesafe.certify.margins import build_problem
from provesafe.compile import exact_function
from provesafe.interpretations import Interpretation
from provesafe.mpc import MPCState, Objective, build_model, solve_feasibility_cvxpy, solve_mpc_cvxpy
from provesafe.params import load_params
from provesafe.verdict import write_json_atomic


def _clear_caches() -> None:
    grid._PLANS.clear()
    for fn in (grid._term_poly, bounds.case_expr, bounds.case_nodes, bounds.decision_expr):
        fn.cache_clear()


def _grid_run(problem: Any, n: int, repeats: int) -> dict[str, Any]:
    edges = [uniform_edges(lo, hi, n) for lo, hi in problem.box]
    _clear_caches()
    t0 = time.perf_counter()
    plan = grid.plan_for(problem)
    setup = time.perf_counter() - t0
    times, lows = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        lows = grid.lower_bounds(plan, edges)
        times.append(time.perf_counter() - t0)
    assert lows is not None
    worst = np.minimum.reduce(list(lows.values()))
    t = statistics.median(times)
    cells = n * n
    return {"cells_per_axis": n, "cells": cells, "setup_seconds": setup, "seconds": t, "seconds_all": times,
            "cells_per_second": cells / t, "cells_per_second_with_setup": cells / (t + setup),
            "certified": int((worst >= 0).sum()), "negative_lower_bound": int(((worst < 0) & np.isfinite(worst)).sum()),
            "no_proof": int(np.isinf(worst).sum())}


def _previous_run(problem: Any, n: int) -> dict[str, Any]:
    cells = root_grid([uniform_edges(lo, hi, n) for lo, hi in problem.box])
    env = enclosure(cells, problem.names)
    t0 = time.perf_counter()
    ok = np.ones(len(cells), dtype=bool)
    for m in problem.margins.values():
        ok &= bounds.margin_bounds(m, env).lo >= 0
    t = time.perf_counter() - t0
    return {"cells": len(cells), "seconds": t, "cells_per_second": len(cells) / t, "certified": int(ok.sum()),
            "note": "symbolic case pieces warm from the grid run (as in the session-1 benchmark)"}


def _solver_run(problem: Any, protocol: Any, params: Any, n: int, solves: int) -> dict[str, Any]:
    model = build_model(protocol, "single.iv.follower-iv", Interpretation(), params, params.horizon)
    gap_of = exact_function(problem.state["gap"], ["v", "vL"])
    edges = uniform_edges(Fraction(0), params.iv.v_max, n)
    rng = np.random.default_rng(0)
    picks = rng.integers(0, n, size=(solves, 2))
    states = []
    for i, j in picks:
        v, vL = (edges[i] + edges[i + 1]) / 2, (edges[j] + edges[j + 1]) / 2
        states.append(MPCState(float(v), float(vL), float(gap_of(v, vL))))
    out: dict[str, Any] = {"sample": solves}
    for name, solve in (("feasibility", lambda s: solve_feasibility_cvxpy(model, s)),
                        ("follow", lambda s: solve_mpc_cvxpy(model, Objective("follow"), s))):
        solve(MPCState(10.0, 10.0, 12.0))  # compile the DPP problem once, not timed
        statuses: dict[str, int] = {}
        t0 = time.perf_counter()
        for s in states:
            label = solve(s).status.label
            statuses[label] = statuses.get(label, 0) + 1
        per = (time.perf_counter() - t0) / solves
        out[name] = {"seconds_per_state": per, "states_per_second": 1.0 / per, "statuses": statuses}
    return out


def _command(extra: list[str], cap: float | None, root: Path | None = None) -> dict[str, Any]:
    """``provesafe certify --format json`` + *extra* in a subprocess (the tree *root*, default this one): wall/CPU
    seconds, verdicts, notes, and per obligation its verdict and certified volume fraction."""
    import json
    import resource
    import subprocess
    import sys

    root = root or Path(__file__).resolve().parents[1]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-c", "import sys; from provesafe.cli import main; sys.exit(main())",
                               "certify", "--format", "json", *extra], capture_output=True, text=True, timeout=cap,
                              cwd=root, env={**os.environ, "PYTHONPATH": str(root)}, check=False)
    except subprocess.TimeoutExpired:
        return {"finished": False, "wall_s": round(time.perf_counter() - t0, 1), "cap_s": cap}
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    rec: dict[str, Any] = {"finished": True, "exit_code": proc.returncode, "wall_s": round(wall, 1),
                           "cpu_s": round(after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, 1)}
    try:
        doc = json.loads(proc.stdout)
    except ValueError:
        rec["error"] = proc.stderr[-500:]
        return rec
    rec["counts"] = doc.get("counts")
    rec["distinct_problems"] = doc["meta"].get("distinct_problems")
    rec["solving_s"] = round(float(doc["meta"].get("seconds", 0)), 1)
    rec["obligations_with_budget_note"] = sum(1 for o in doc["obligations"]
                                              if any("budget" in n for n in o["evidence"].get("notes", [])))
    rec["obligations"] = {o["id"].split("[")[0]: {"verdict": o["verdict"], "certified_volume": o["evidence"].get(
        "volume_fraction", {}).get("certified")} for o in doc["obligations"]}
    return rec


REPAIRED = ["--variant", "lmk-repaired", "--interpretation", "default", "--cells", "24", "--depth", "4",
            "--claim", "recursive-feasibility", "--claim", "braking-feasible", "--rule", "single.iv.follower-hv",
            "--rule", "single.iv.follower-iv", "--no-crosscheck", "--total-budget", "0"]
"""Issue 13 item 5: lmk-repaired's follower-iv / follower-hv problems at the report's budget (24 cells, depth 4)."""


def repaired(baseline: Path | None) -> None:
    """The ``--repaired`` benchmark: the REPAIRED command in this tree, and in the *baseline* tree beside it."""
    out: dict[str, Any] = {"benchmark": "certify-repaired", "date": datetime.datetime.now(datetime.UTC).isoformat(
        timespec="minutes"), "machine": platform.platform(), "cores": os.cpu_count(), "command": REPAIRED,
        "load_before": os.getloadavg()}
    if baseline is not None:
        out["baseline"] = {"tree": str(baseline), **_command(REPAIRED, None, baseline)}
        print("baseline:", out["baseline"])
    out["this tree"] = _command(REPAIRED, None)
    print("this tree:", out["this tree"])
    out["load_after"] = os.getloadavg()
    write_json_atomic(Path(__file__).parent / "results" / "certify_repaired.json", out)


def defaults(cap: float, base: Path | None = None) -> None:
    """The ``--defaults`` benchmark (see the module docstring)."""
    out: dict[str, Any] = {"benchmark": "certify-defaults", "date": datetime.datetime.now(datetime.UTC).isoformat(
        timespec="minutes"), "machine": platform.platform(), "cores": os.cpu_count(), "target_s": 120,
        "load_before": os.getloadavg()}
    out["provesafe certify (defaults)"] = _command([], None)
    print("provesafe certify (defaults):", out["provesafe certify (defaults)"])
    if base is not None:
        key = f"baseline tree {base}: provesafe certify (defaults)"
        out[key] = _command([], cap, base.resolve())
        print(key + ":", out[key])
    out["baseline: --total-budget 0"] = _command(["--total-budget", "0"], cap)
    print("baseline --total-budget 0:", out["baseline: --total-budget 0"])
    out["load_after"] = os.getloadavg()
    write_json_atomic(Path(__file__).parent / "results" / "certify_defaults.json", out)


def main() -> None:
    import sys

    if "--repaired" in sys.argv:
        base = Path(sys.argv[sys.argv.index("--baseline") + 1]) if "--baseline" in sys.argv else None
        repaired(base)
        return
    if "--defaults" in sys.argv:
        cap = float(sys.argv[sys.argv.index("--baseline-cap") + 1]) if "--baseline-cap" in sys.argv else 300.0
        base = Path(sys.argv[sys.argv.index("--baseline") + 1]) if "--baseline" in sys.argv else None
        defaults(cap, base)
        return
    ap = argparse.ArgumentParser()
    ap.add_argument("--cells-per-axis", type=int, nargs="+", default=[512, 1024])
    ap.add_argument("--solves", type=int, default=40)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    protocol, params = get_protocol("lmk"), load_params("paper")
    problem = build_problem(protocol, params, "braking-feasible", "single.iv.follower-iv", Interpretation(), None)
    runs = [_grid_run(problem, n, args.repeats) for n in args.cells_per_axis]
    previous = _previous_run(problem, args.cells_per_axis[0])
    solver = _solver_run(problem, protocol, params, args.cells_per_axis[0], args.solves)
    base = solver["feasibility"]["states_per_second"]
    for r in runs:
        r["ratio_vs_cvxpy_feasibility"] = r["cells_per_second"] / base
        r["ratio_vs_cvxpy_feasibility_with_setup"] = r["cells_per_second_with_setup"] / base
        r["ratio_vs_cvxpy_follow"] = r["cells_per_second"] / solver["follow"]["states_per_second"]
        r["cvxpy_extrapolated_seconds_for_all_cells"] = r["cells"] * solver["feasibility"]["seconds_per_state"]
    out = {"benchmark": "certify", "date": datetime.date.today().isoformat(), "machine": platform.platform(),
           "cpus": os.cpu_count(), "params": "paper", "claim": "braking-feasible", "rule": "single.iv.follower-iv",
           "margins": len(problem.margins), "grid": runs, "previous_first_stage": previous, "cvxpy": solver}
    print(f"{'measure':58s} {'value':>12s}")
    for r in runs:
        n = r["cells_per_axis"]
        print(f"{f'grid {n}^2: rigorous cells / s (one core, setup excluded)':58s} {r['cells_per_second']:>12.4g}")
        print(f"{f'grid {n}^2: region proofs (setup, once per problem) [s]':58s} {r['setup_seconds']:>12.3g}")
        print(f"{f'grid {n}^2: rigorous cells / s including the setup':58s} {r['cells_per_second_with_setup']:>12.4g}")
        print(f"{f'grid {n}^2: certified / negative bound / no proof':58s} "
              f"{r['certified']:>6d}/{r['negative_lower_bound']}/{r['no_proof']}")
        print(f"{f'grid {n}^2: ratio vs cvxpy feasibility (with setup)':58s} "
              f"{r['ratio_vs_cvxpy_feasibility']:>8.4g} ({r['ratio_vs_cvxpy_feasibility_with_setup']:.4g})")
        print(f"{f'grid {n}^2: ratio vs cvxpy follow objective':58s} {r['ratio_vs_cvxpy_follow']:>12.4g}")
    print(f"{'previous first stage (margin_bounds), cells / s':58s} {previous['cells_per_second']:>12.4g}")
    for name in ("feasibility", "follow"):
        s = solver[name]
        print(f"{f'cvxpy/Clarabel MPC (5) {name}: solves / s':58s} {s['states_per_second']:>12.4g}  {s['statuses']}")
    write_json_atomic(Path(__file__).parent / "results" / "certify.json", out)


if __name__ == "__main__":
    main()
