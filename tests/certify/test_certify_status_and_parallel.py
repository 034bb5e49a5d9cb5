"""Solver statuses never certify; Dask execution gives the local result."""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import numpy as np

from provesafe import mpc
from provesafe.catalog import get_protocol
from provesafe.certify import crosscheck
from provesafe.certify.margins import build_problem
from provesafe.certify.run import certify, solve
from provesafe.interpretations import Interpretation
from provesafe.mpc import Outcome, SolveStatus, classify
from provesafe.params import load_params
from provesafe.verdict import Verdict

BOX = {"v": (Fraction(0), Fraction(2)), "vL": (Fraction(0), Fraction(2))}


def test_optimal_inaccurate_is_unknown():
    """optimal_inaccurate maps to unknown in the one status table."""
    assert Outcome.UNKNOWN == classify("optimal_inaccurate").outcome


def test_mocked_inaccurate_solver_never_certifies(monkeypatch):
    """With every solve optimal_inaccurate, the cross-check counts unknowns and changes no verdict."""
    def fake(model, objective, state):
        return mpc.MPCResult(SolveStatus(Outcome.UNKNOWN, "optimal_inaccurate", "mock"), np.zeros(model.horizon))

    monkeypatch.setattr(mpc, "solve_mpc_cvxpy", fake)
    protocol, params = get_protocol("lmk"), load_params("paper")
    problem = build_problem(protocol, params, "braking-feasible", "single.iv.follower-iv", Interpretation(), None, BOX)
    o = solve(problem, 2, 2)
    report = crosscheck.crosscheck_outcome(protocol, params, o)
    assert report["states"] == report["solver_unknown"] > 0
    assert Verdict.REFUTED == o.verdict  # decided by exact arithmetic, not by the solver


def test_dask_local_cluster_gives_the_local_result():
    """A dask.distributed LocalCluster (1 worker, threads) decides the same as local execution."""
    from dask.distributed import Client, LocalCluster

    from provesafe.parallel import executor

    protocol, params = get_protocol("lmk"), load_params("paper")
    kw: dict[str, Any] = {"claims": ["prediction-sound"], "rule_keys": ["single.iv.follower-iv"], "cells": 4,
                          "depth": 2, "crosscheck": False}
    local = certify(protocol, params, Interpretation(), **kw)
    with LocalCluster(n_workers=1, processes=False, threads_per_worker=1, dashboard_address=":0") as cluster, \
            Client(cluster) as client, executor(scheduler=client) as mapper:
        remote = certify(protocol, params, Interpretation(), mapper=mapper, **kw)
    assert [(r.id, r.verdict, r.evidence["cells"]) for r in local.results] == \
        [(r.id, r.verdict, r.evidence["cells"]) for r in remote.results]


def test_two_local_workers_give_the_serial_result_and_report_progress():
    """certify(workers=2): groups of problems on two processes decide exactly what one process decides (no time
    budget: deterministic), and the progress callback hears of every problem."""
    protocol, params = get_protocol("lmk"), load_params("paper")
    kw: dict[str, Any] = {"claims": ["prediction-sound", "braking-feasible"],
                          "rule_keys": ["single.iv.follower-iv", "single.iv.follower-hv"], "cells": 4, "depth": 2,
                          "crosscheck": False, "box": BOX}
    serial = certify(protocol, params, Interpretation(), **kw)
    seen: list[tuple[int, int]] = []
    parallel = certify(protocol, params, Interpretation(), workers=2, progress=lambda i, n, *_: seen.append((i, n)), **kw)
    assert len({r.evidence["fingerprint"] for r in serial.results}) > 2  # several problems, several groups
    assert [(r.id, r.verdict, r.reason, r.evidence["cells"]) for r in serial.results] == \
        [(r.id, r.verdict, r.reason, r.evidence["cells"]) for r in parallel.results]
    n = serial.meta["distinct_problems"]
    assert seen and seen[-1] == (n - 1, n) and all(b == n for _, b in seen)
