"""Cross-check of the cell decisions with cvxpy/Clarabel (``mpc``): findings, never certificates.

For ``braking-feasible``: MPC (5) is solved at representative states of the cells (the cell
centres and the counterexample states, gap at the hypothesis bound D(v, vL)); the solver's answer
(through ``status``, the one status table) is compared with the exact braking-plan check at the
same exact state. MPC (5) is feasible iff the maximal-braking plan is (when the model is monotone,
``HorizonModel.monotone``), so every difference is reported as a solver disagreement with the state.
An ``unknown`` solver status is counted, never read as feasible or infeasible.

For ``recursive-feasibility`` (at the cell centres and the counterexample states, in exact rationals):
(a) MPC (5) is solved as a feasibility problem at the *successor* state (u, w, gap' = gap + (w - u) h) and
compared with the exact braking-plan check there; (b) the worst leader speed w for the fixed (v, vL, gap, u)
is computed as a convex program (cvxpy/Clarabel, w in its admissible range) when the claim's margin is a
convex quadratic in w at that state (checked exactly; otherwise skipped with the reason), and its optimal
value is compared with the exact minimum of that quadratic over the same interval.
For ``prediction-sound``: the least leader travel over k+1 slots over all admissible leader speed sequences
(eqs. (3)-(4): w_0 in [max(0, vL + a_L h), min(v_max, vL + a_max h)], slot-to-slot changes in [a_L h, a_max h],
0 <= w <= v_max) is a linear program; LP optimum minus the exact predicted travel is compared with the
claim's exact margin (which assumes the worst case is maximal braking).
Every solve goes through ``status.classify``; every difference beyond ``TOL`` is a disagreement with the state.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

import sympy as sp

from .. import claims as C
from ..compile import exact_function, to_fraction
from ..mpc import Outcome as SolverOutcome
from ..mpc import SolveStatus, classify
from ..params import Params, fstr
from ..protocol import Protocol
from ..vocabulary import SYM
from .margins import vehicle_class
from .outcome import Outcome

MAX_STATES = 6
TOL = 1e-6
"""Solver optimum vs exact value [m]: differences beyond TOL times the magnitude of the data (1 + the sum of
the absolute values of the terms) are disagreements (Clarabel's accuracy is relative to that magnitude)."""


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
    if p.claim == "recursive-feasibility":
        return crosscheck_step(protocol, params, outcome)
    if p.claim == "prediction-sound":
        return crosscheck_prediction(protocol, params, outcome)
    if p.claim != "braking-feasible":
        return {"skipped": f"no solver cross-check for {p.claim}"}
    try:
        from ..mpc import MPCState, Objective, build_model, solve_mpc_cvxpy
        from ..mpc import Outcome as SolverOutcome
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


def solve_status(problem: Any) -> SolveStatus:
    """Solve a cvxpy problem with Clarabel and classify its status (the one status table, ``status``)."""
    import cvxpy as cp

    try:
        problem.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    except cp.error.SolverError as exc:
        return SolveStatus(SolverOutcome.UNKNOWN, f"solver-error: {exc}", "cvxpy/clarabel")
    return classify(problem.status, "cvxpy/clarabel")


def _values(p: Any, pt: tuple[Fraction, ...]) -> dict[str, Fraction] | None:
    names = list(p.names)
    out = {}
    for var, expr in p.state.items():
        try:
            out[var] = to_fraction(exact_function(expr, names)(*pt))
        except TypeError:
            return None
    return out


def _subs_num(expr: sp.Expr, values: dict[str, Fraction]) -> sp.Expr:
    by_name = {s.name: s for s in expr.free_symbols}  # type: ignore[attr-defined]
    return expr.xreplace({by_name[k]: sp.Rational(v.numerator, v.denominator) for k, v in values.items()
                          if k in by_name})


def _w_range(claim: C.Claim, values: dict[str, Fraction]) -> tuple[Fraction, Fraction] | None:
    """The admissible interval of the leader speed w at fixed (v, vL, gap, u): the claim's constraints in w."""
    lo, hi = Fraction(0), None
    for b in claim.constraints:
        e = sp.expand(b.expr.xreplace({s: sp.Rational(values[s.name].numerator, values[s.name].denominator)
                                        for s in claim.variables if s.name != "w" and s.name in values}))
        if not e.has(C.w):
            continue
        poly = sp.Poly(e, C.w)
        if poly.degree() != 1:
            return None
        c1, c0 = (to_fraction(x) for x in poly.all_coeffs())
        t = -c0 / c1
        if c1 > 0:
            lo = max(lo, t)
        else:
            hi = t if hi is None else min(hi, t)
    if hi is None or lo > hi:
        return None
    return lo, hi


def crosscheck_step(protocol: Protocol, params: Params, outcome: Outcome) -> dict[str, Any]:
    """Claim 2 (recursive feasibility): MPC (5) at the successor state, and the worst leader speed as a convex
    program, both against exact arithmetic (see the module docstring)."""
    import cvxpy as cp

    from ..mpc import MPCState, build_model, solve_feasibility_cvxpy

    p = outcome.problem
    cls = vehicle_class(p.rule_key)
    try:
        model = build_model(protocol, p.rule_key, p.interpretation, params, params.horizon, cls)
    except Exception as exc:  # the model builder rejects a rule it cannot express as a convex program
        return {"skipped": f"MPC (5) not built: {exc}"}
    claim = p.replay
    label = next(iter(claim.margins))
    margin = claim.margins[label]
    dist = C.initial_distance(protocol, p.rule_key, p.interpretation, speed=C.u, lead_speed=C.w).xreplace(
        params.subs(cls))
    counts = {"states": 0, "agree": 0, "solver_unknown": 0, "n_disagreements": 0, "worst_w_solved": 0,
              "worst_w_not_convex": 0}
    disagreements: list[dict[str, Any]] = []
    worst: Fraction | None = None
    wv = cp.Variable()
    qp: dict[str, Any] = {"c2": cp.Parameter(nonneg=True), "c1": cp.Parameter(), "lo": cp.Parameter(),
                          "hi": cp.Parameter()}
    qp["problem"] = cp.Problem(cp.Minimize(qp["c2"] * cp.square(wv) + qp["c1"] * wv), [wv >= qp["lo"], wv <= qp["hi"]])
    for pt in _points(outcome):
        vals = _values(p, pt)
        if vals is None:
            continue
        counts["states"] += 1
        u, w = vals["u"], vals["w"]
        state_txt = {k: fstr(x) for k, x in vals.items()}
        # (a) MPC (5) at the successor state
        d_exact = to_fraction(exact_function(dist, ["u", "w"])(u, w))
        m_exact = to_fraction(exact_function(margin, [s.name for s in claim.variables])(
            *[vals[s.name] for s in claim.variables]))
        gap1 = m_exact + d_exact
        lo0, hi0 = model.bounds0(u)
        exact_ok = lo0 <= hi0 and model.first_move_margin_exact(lo0, w, gap1) >= 0
        res = solve_feasibility_cvxpy(model, MPCState(float(u), float(w), float(gap1)))
        if res.status.outcome is SolverOutcome.UNKNOWN:
            counts["solver_unknown"] += 1
        elif res.status.outcome is SolverOutcome.OPTIMAL and res.plan is not None:
            if exact_ok:
                counts["agree"] += 1
            else:
                counts["n_disagreements"] += 1
                disagreements.append({"state": state_txt, "successor": {"v": fstr(u), "vL": fstr(w), "gap": fstr(gap1)},
                                      "check": "MPC (5) at the successor", "solver": res.status.label,
                                      "exact_braking_plan": "infeasible"})
        elif exact_ok:
            counts["n_disagreements"] += 1
            disagreements.append({"state": state_txt, "successor": {"v": fstr(u), "vL": fstr(w), "gap": fstr(gap1)},
                                  "check": "MPC (5) at the successor", "solver": res.status.label,
                                  "exact_braking_plan": "feasible"})
        else:
            counts["agree"] += 1
        # (b) the worst leader speed as a convex program
        fixed = {k: x for k, x in vals.items() if k != "w"}
        mw = sp.expand(_subs_num(margin, fixed))
        rng = _w_range(claim, fixed)
        try:
            poly = sp.Poly(mw, C.w) if not mw.has(sp.Max, sp.Min, sp.Abs) else None
        except sp.PolynomialError:
            poly = None
        if rng is None or poly is None or poly.degree() > 2 or (poly.degree() == 2 and poly.LC() < 0):
            counts["worst_w_not_convex"] += 1
            continue
        coeffs = [to_fraction(x) for x in reversed(poly.all_coeffs())] + [Fraction(0)] * 2
        c0, c1, c2 = coeffs[:3]
        cands = [rng[0], rng[1]] + ([-c1 / (2 * c2)] if c2 > 0 and rng[0] < -c1 / (2 * c2) < rng[1] else [])
        exact_min = min(c0 + c1 * x + c2 * x * x for x in cands)
        worst = exact_min if worst is None else min(worst, exact_min)
        qp["c2"].value, qp["c1"].value = float(c2), float(c1)
        qp["lo"].value, qp["hi"].value = float(rng[0]), float(rng[1])
        st = solve_status(qp["problem"])
        counts["worst_w_solved"] += 1
        if st.outcome is not SolverOutcome.OPTIMAL:
            counts["solver_unknown"] += 1
            continue
        value = float(qp["problem"].value) + float(c0)
        wmax = max(abs(rng[0]), abs(rng[1]))
        scale = 1 + abs(float(c0)) + abs(float(c1)) * float(wmax) + float(c2) * float(wmax) ** 2
        if abs(value - float(exact_min)) > TOL * scale:
            counts["n_disagreements"] += 1
            disagreements.append({"state": {k: fstr(x) for k, x in fixed.items()}, "check": "worst leader speed",
                                  "solver_min": value, "exact_min": fstr(exact_min), "solver": st.label})
    return {**counts, "disagreements": disagreements,
            "worst_exact_margin_over_w": None if worst is None else fstr(worst),
            "solver": "cvxpy/clarabel: MPC (5) feasibility at the successor; worst leader speed (convex QP in w)"}


def crosscheck_prediction(protocol: Protocol, params: Params, outcome: Outcome) -> dict[str, Any]:
    """Claim 3 (prediction soundness): the least reachable leader travel as a linear program vs the exact
    margins (see the module docstring)."""
    import cvxpy as cp
    import numpy as np

    p = outcome.problem
    cls = vehicle_class(p.rule_key)
    values = params.values(cls)
    vmax = float(params.vehicle(cls).v_max)
    aL, amax, h = float(values[p.leader or "a_i"]), float(values["a_max"]), float(values["h"])
    N = params.horizon
    pred = C.leader_prediction(protocol, p.rule_key, p.interpretation, N)
    subs = params.subs(cls)
    pred_travel, acc = [], sp.Integer(0)
    for k in range(N):
        acc = acc + pred[k][1] * SYM["h"]
        pred_travel.append(exact_function(acc.xreplace(subs), ["vL"]))
    margins = {k: exact_function(m, list(p.names)) for k, m in p.margins.items()}
    wv = cp.Variable(N)
    lo0, hi0 = cp.Parameter(), cp.Parameter()
    cons = [wv[0] >= lo0, wv[0] <= hi0, wv >= 0, wv <= vmax, cp.diff(wv) >= aL * h, cp.diff(wv) <= amax * h]
    counts = {"states": 0, "solves": 0, "agree": 0, "solver_unknown": 0, "n_disagreements": 0}
    disagreements: list[dict[str, Any]] = []
    for pt in _points(outcome)[:4]:
        vL = pt[0]
        counts["states"] += 1
        lo0.value = max(0.0, float(vL) + aL * h)
        hi0.value = min(vmax, float(vL) + amax * h)
        for k in range(N):
            prob = cp.Problem(cp.Minimize(cp.sum(wv[: k + 1]) * h), cons)
            st = solve_status(prob)
            counts["solves"] += 1
            if st.outcome is not SolverOutcome.OPTIMAL:
                counts["solver_unknown"] += 1
                continue
            pred_k = float(to_fraction(pred_travel[k](vL)))
            solver_margin = float(prob.value) - pred_k
            exact_margin = to_fraction(margins[f"k={k}"](vL))
            if abs(solver_margin - float(exact_margin)) <= TOL * (1 + abs(pred_k) + abs(float(prob.value))):
                counts["agree"] += 1
                continue
            counts["n_disagreements"] += 1
            disagreements.append({"state": {"vL": fstr(vL)}, "k": k, "solver_margin": solver_margin,
                                  "exact_margin": fstr(exact_margin), "solver": st.label,
                                  "least_travel_lp": float(prob.value),
                                  "lp_speeds": [float(x) for x in np.asarray(wv.value).ravel()]})
    return {**counts, "disagreements": disagreements,
            "solver": "cvxpy/clarabel: least leader travel over admissible speed sequences (LP)"}
