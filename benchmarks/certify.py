"""Benchmark: rigorous interval cells per second vs per-state cvxpy/Clarabel feasibility solves.

On the paper's parameters, braking-feasible for single.iv.follower-iv (10 horizon margins, gap at
D0): (1) the vectorised outward-rounded interval bounds of every margin over a uniform grid of
cells (case split per cell, as the engine's first stage); (2) MPC (5) solved by cvxpy + Clarabel at
a sample of the cell centres, one state at a time, extrapolated to the same number of states. The
ratio is (cells/s) / (states/s). Prints a table, writes benchmarks/results/certify.json.

Usage: PYTHONPATH=. python benchmarks/certify.py [--cells-per-axis 512] [--solves 40]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

from provesafe.certify.bounds import margin_bounds
from provesafe.certify.interval import Interval
from provesafe.certify.margins import build_problem
from provesafe.certify.mpc import MPCState, Objective, build_model, solve_mpc_cvxpy
from provesafe.compile import exact_function
from provesafe.interpretations import Interpretation
from provesafe.params import load_params
from provesafe.protocols import get_protocol
from provesafe.verdict import write_json_atomic


def grid_env(n: int, vmax: float) -> dict[str, Interval]:
    edges = np.linspace(0.0, vmax, n + 1)
    lo_e, hi_e = np.nextafter(edges[:-1], -np.inf), np.nextafter(edges[1:], np.inf)  # enclose i*vmax/n
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    return {"v": Interval(lo_e[i.ravel()], hi_e[i.ravel()]), "vL": Interval(lo_e[j.ravel()], hi_e[j.ravel()])}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cells-per-axis", type=int, default=512)
    ap.add_argument("--solves", type=int, default=40)
    args = ap.parse_args()
    protocol, params = get_protocol("lmk"), load_params("paper")
    problem = build_problem(protocol, params, "braking-feasible", "single.iv.follower-iv", Interpretation(), None)
    n = args.cells_per_axis
    env = grid_env(n, float(params.iv.v_max))
    cells = n * n
    for m in problem.margins.values():  # warm the symbolic caches (case pieces), not timed
        margin_bounds(m, grid_env(64, float(params.iv.v_max)))
    t0 = time.perf_counter()
    certified = np.ones(cells, dtype=bool)
    for m in problem.margins.values():
        certified &= margin_bounds(m, env).lo >= 0
    t_cells = time.perf_counter() - t0
    cells_per_s = cells / t_cells

    model = build_model(protocol, "single.iv.follower-iv", Interpretation(), params, params.horizon)
    gap_of = exact_function(problem.state["gap"], ["v", "vL"])
    rng = np.random.default_rng(0)
    idx = rng.choice(cells, size=args.solves, replace=False)
    solve_mpc_cvxpy(model, Objective("follow"), MPCState(10.0, 10.0, float(gap_of(Fraction(10), Fraction(10)))))
    t0 = time.perf_counter()
    statuses: dict[str, int] = {}
    for k in idx:
        v = (float(env["v"].lo[k]) + float(env["v"].hi[k])) / 2
        vL = (float(env["vL"].lo[k]) + float(env["vL"].hi[k])) / 2
        gap = float(gap_of(Fraction(v), Fraction(vL)))
        res = solve_mpc_cvxpy(model, Objective("follow"), MPCState(v, vL, gap))
        statuses[res.status.label] = statuses.get(res.status.label, 0) + 1
    t_solve = (time.perf_counter() - t0) / args.solves
    states_per_s = 1.0 / t_solve
    out = {
        "benchmark": "certify", "date": datetime.date.today().isoformat(), "machine": platform.platform(),
        "cpus": os.cpu_count(), "params": "paper", "claim": "braking-feasible", "rule": "single.iv.follower-iv",
        "margins": len(problem.margins), "cells": cells, "cells_seconds": t_cells,
        "rigorous_cells_per_second": cells_per_s, "certified_at_first_stage": int(certified.sum()),
        "cvxpy_sample": args.solves, "cvxpy_seconds_per_state": t_solve, "cvxpy_states_per_second": states_per_s,
        "cvxpy_statuses": statuses, "ratio": cells_per_s / states_per_s,
        "cvxpy_extrapolated_seconds_for_all_cells": t_solve * cells,
    }
    print(f"{'measure':44s} {'value':>14s}")
    print(f"{'cells (one core, all 10 margins)':44s} {cells:>14d}")
    print(f"{'rigorous interval cells / s':44s} {cells_per_s:>14.4g}")
    print(f"{'cvxpy/Clarabel MPC (5) solves / s':44s} {states_per_s:>14.4g}")
    print(f"{'ratio':44s} {out['ratio']:>14.4g}")
    extrapolated = out["cvxpy_extrapolated_seconds_for_all_cells"]
    print(f"{'cvxpy time for all cells, extrapolated [s]':44s} {extrapolated:>14.4g}")
    write_json_atomic(Path(__file__).parent / "results" / "certify.json", out)


if __name__ == "__main__":
    main()
