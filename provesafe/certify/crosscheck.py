"""Cross-check of the cell decisions with cvxpy/Clarabel (``mpc``): findings, never certificates.

For ``braking-feasible``: MPC (5) is solved at representative states of the cells (the cell
centres and the counterexample states, gap at the hypothesis bound D(v, vL)); the solver's answer
(through ``status``, the one status table) is compared with the exact braking-plan check at the
same exact state. MPC (5) is feasible iff the maximal-braking plan is (when the model is monotone,
``HorizonModel.monotone``), so every difference is reported as a solver disagreement with the state.
An ``unknown`` solver status is counted, never read as feasible or infeasible.
"""

from __future__ import annotations

from fractions import Fraction
from typing import TYPE_CHECKING, Any

from ..params import Params, fstr
from ..protocol import Protocol
from .margins import vehicle_class

if TYPE_CHECKING:
    from .run import Outcome

MAX_STATES = 6


def _points(outcome: Outcome) -> list[tuple[Fraction, ...]]:
    pts: list[tuple[Fraction, ...]] = []
    for c in outcome.cells:
        if c.point is not None:
            pts.append(c.point)
            if len(pts) >= MAX_STATES // 2:
                break
    step = max(1, len(outcome.cells) // MAX_STATES)
    for c in outcome.cells[::step]:
        pts.append(tuple((lo + hi) / 2 for lo, hi in c.bounds))
        if len(pts) >= MAX_STATES:
            break
    return pts


def crosscheck_outcome(protocol: Protocol, params: Params, outcome: Outcome) -> dict[str, Any]:
    """Solve MPC (5) at a few cell representatives and compare with the exact braking-plan check."""
    p = outcome.problem
    if p.claim != "braking-feasible":
        return {"skipped": "the solver cross-check applies to braking-feasible"}
    try:
        from .mpc import MPCState, Objective, build_model, solve_mpc_cvxpy
        from .status import Outcome as SolverOutcome
    except ImportError as exc:  # pragma: no cover - mpc.py is part of the package
        return {"skipped": f"mpc.py not available ({exc})"}
    from ..compile import exact_function

    try:
        model = build_model(protocol, p.rule_key, p.interpretation, params, params.horizon, vehicle_class(p.rule_key))
    except Exception as exc:  # the model builder rejects a rule it cannot express as a convex program
        return {"skipped": f"MPC (5) not built: {exc}"}
    names = list(p.names)
    margins = [exact_function(m, names) for m in p.margins.values()]
    gap_of = exact_function(p.state["gap"], names)
    counts = {"states": 0, "agree": 0, "solver_unknown": 0, "n_disagreements": 0}
    disagreements = []
    for pt in _points(outcome):
        exact_ok = all(m(*pt) >= 0 for m in margins)
        gap = gap_of(*pt)
        state = MPCState(float(pt[0]), float(pt[1]), float(gap))
        res = solve_mpc_cvxpy(model, Objective("follow"), state)
        counts["states"] += 1
        if res.status.outcome is SolverOutcome.UNKNOWN:
            counts["solver_unknown"] += 1
            continue
        solver_ok = res.status.outcome is SolverOutcome.OPTIMAL
        if solver_ok == exact_ok:
            counts["agree"] += 1
            continue
        counts["n_disagreements"] += 1
        disagreements.append({"state": {"v": fstr(pt[0]), "vL": fstr(pt[1]), "gap": fstr(Fraction(gap))},
                              "solver": res.status.label, "exact_braking_plan": "feasible" if exact_ok else
                              "infeasible", "monotone_model": bool(getattr(model, "monotone", False))})
    return {**counts, "disagreements": disagreements, "solver": "cvxpy/clarabel, MPC (5), objective follow"}
