"""cvxpy builders for MPC (5) (single lane) and the convex part of MPC (15) (lane change).

Everything comes from the ``Protocol`` through ``provesafe.claims``: the rule distance
(``initial_distance``), the leader prediction (``leader_prediction``), the horizon constraints
(``horizon_margins``) and the braking plan (``braking_plan``); parameters are substituted with
``Params.subs(cls)``. No distance is re-typed here.

A ``HorizonModel`` is the compiled form of one rule (one row of the rule table) for one horizon
N. It decomposes each horizon constraint of MPC (5),

    x^Lead_{t+(k+1)h} - x_{t+(k+1)h} >= D(u_k, v^Lead_{t+kh}),   k = 0..N-1,

as ``h * sum_{j<=k} u_j + D(u_k) <= gap + LT_k(vL)``, where ``LT_k`` is the predicted leader
travel over k+1 slots [m] and the distance, as a function of the own planned speed u_k [m/s], is
a maximum of convex quadratic pieces ``c2 u^2 + c1 u + c0(vL)`` with constant ``c2 >= 0`` and
``c1`` (the paper's D0_s, D1_s and d_s are single pieces; the ``d0.sign`` readings ``clip0`` and
``floor`` give two). The decomposition is checked against ``claims.horizon_margins`` at build
time (exact rational substitution), so the two can never drift apart.

Objectives (Table I), over the own positions x_{t+kh}, k = 0..N-1 (the k = 0 term is a constant
and is dropped): ``follow``: sum (x_{t+kh} - x^f_{t+kh})^2 with x^f the position of a vehicle
driving at the desired speed; ``join``/``maintain``: sum (gap_{t+kh} - d)^2 e^{-alpha k};
``split``: sum (gap_{t+kh} - d^f_k)^2 e^{-alpha k} with d^f_k = d + k h r growing with k. Table I
prints ``x_{t+kh} - x^Lead_{t+kh} - d``, whose zero is a follower *ahead* of its leader by d; we
implement the evident intent, the gap x^Lead - x tending to d (see ``TABLE1_READING``). The leader
positions x^Lead_{t+kh} in the objective are those of the MPC's own prediction.
Every objective is ``sum_k w_k (s_k - r_k)^2`` with s_k = x_{t+kh} - x_t the own travel, so only
the targets r_k depend on the state: ``objective_targets`` computes them.
"""

from __future__ import annotations

import functools
import math
import random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

import numpy as np
import sympy as sp

from .. import claims
from ..ball import rmin
from ..compile import exact_function, numpy_function, to_fraction
from ..errors import InvalidVariant
from ..interpretations import AMBIGUITIES, Interpretation
from ..params import Params
from ..protocol import Protocol
from ..vocabulary import SYM
from .status import Outcome, SolveStatus, classify

OBJECTIVES = ("follow", "join", "maintain", "split")
TABLE1_READING = ("Table I writes (x_{t+kh} - x^Lead_{t+kh} - d)^2, minimised by a follower d metres AHEAD of its "
                  "leader; implemented: (x^Lead_{t+kh} - x_{t+kh} - d)^2, the gap tending to d (evident intent).")
SOLVER_TOL = 1e-10
"""Clarabel's gap and feasibility tolerances for both the reference and the fast path."""

U = tuple(sp.Symbol(f"u{k}", real=True) for k in range(200))
"""Plan speed symbols u_k = v_{t+kh} [m/s] (MPC (5)'s decision variables)."""


@dataclass(frozen=True)
class Piece:
    """One convex quadratic piece ``c2 u^2 + c1 u + c0(vL)`` of the rule distance at horizon step k [m]."""

    c2: float
    c1: float
    c0: sp.Expr


@dataclass(frozen=True, eq=False)
class HorizonModel:
    """MPC (5) for one rule key and horizon, compiled (see the module docstring).

    a_plan: the rule's braking (the Delta-v lower bound and the braking plan) [m/s^2]; a_max, v_max:
    the vehicle class's limits; pieces[k]: the distance pieces at step k; lead_travel: LT_k(vL) [m];
    margins: ``claims.horizon_margins`` with symbolic plan u_0..u_{N-1}; first_move_margins: the
    same for the plan "first move u, then maximal braking" (the most feasible continuation);
    monotone: every piece is non-decreasing in u >= 0 (then MPC (5) is feasible iff maximal braking
    is, and the feasible first moves form an interval [lower, u*]).
    """

    key: tuple[Any, ...]
    rule_key: str
    horizon: int
    h: Fraction
    a_plan: Fraction
    a_max: Fraction
    v_max: Fraction
    pieces: tuple[tuple[Piece, ...], ...]
    lead_travel: tuple[sp.Expr, ...]
    margins: tuple[sp.Expr, ...]
    first_move_margins: tuple[sp.Expr, ...]
    distance: sp.Expr
    monotone: bool
    notes: list[str] = field(default_factory=list)

    @property
    def n_pieces(self) -> int:
        return len(self.pieces[0])

    # --- compiled evaluators (cached per model; vectorised over vehicles) -----------------------
    @functools.cached_property
    def _np_c0(self) -> Callable[..., np.ndarray]:
        return _vector_fn([p.c0 for row in self.pieces for p in row], ["vL"])

    @functools.cached_property
    def _np_lt(self) -> Callable[..., np.ndarray]:
        return _vector_fn(list(self.lead_travel), ["vL"])

    @functools.cached_property
    def _np_first(self) -> Callable[..., np.ndarray]:
        return _vector_fn(list(self.first_move_margins), ["u", "vL", "gap"])

    @functools.cached_property
    def _np_margins(self) -> Callable[..., np.ndarray]:
        return _vector_fn(list(self.margins), [f"u{k}" for k in range(self.horizon)] + ["vL", "gap"])

    @functools.cached_property
    def _ex_first(self) -> list[Callable[..., Any]]:
        return [exact_function(m, ["u", "vL", "gap"]) for m in self.first_move_margins]

    @functools.cached_property
    def _ex_margins(self) -> list[Callable[..., Any]]:
        return [exact_function(m, [f"u{k}" for k in range(self.horizon)] + ["vL", "gap"]) for m in self.margins]

    def c0(self, vL: Any) -> np.ndarray:
        """c0[..., k, p](vL) [m] (shape vL.shape + (N, P))."""
        out = self._np_c0(np.asarray(vL, dtype=float))
        return np.moveaxis(out, 0, -1).reshape((*np.shape(vL), self.horizon, self.n_pieces))

    def lead_travel_values(self, vL: Any) -> np.ndarray:
        """LT_k(vL), k = 0..N-1: the predicted leader travel over k+1 slots [m] (shape vL.shape + (N,))."""
        return np.moveaxis(self._np_lt(np.asarray(vL, dtype=float)), 0, -1)

    def first_move_margin(self, u: Any, vL: Any, gap: Any) -> np.ndarray:
        """min_k margin of "first move u then brake" (broadcast over u, vL, gap) [m]."""
        return np.asarray(self._np_first(np.asarray(u, float), np.asarray(vL, float), np.asarray(gap, float))
                          ).min(axis=0)

    @functools.cached_property
    def _py_first(self) -> Callable[..., Any]:
        return sp.lambdify([claims.u, SYM["vL"], SYM["gap"]], list(self.first_move_margins),
                           modules=[{"Max": max, "Min": min}, "math"], cse=True)

    def first_move_margin_float(self, u: float, vL: float, gap: float) -> float:
        """``first_move_margin`` for one vehicle in floats: the same ``first_move_margins`` expressions,
        compiled jointly (shared subexpressions, Python floats) for the simulator's per-vehicle check [m]."""
        return float(min(self._py_first(float(u), float(vL), float(gap))))

    @functools.cached_property
    def _coeffs(self) -> tuple[np.ndarray, np.ndarray]:
        c2 = np.array([[p.c2 for p in row] for row in self.pieces])
        c1 = np.array([[p.c1 for p in row] for row in self.pieces])
        return c2, c1

    def first_move_margin_fast(self, u: Any, vL: Any, gap: Any) -> np.ndarray:
        """``first_move_margin`` from the piece decomposition (checked against claims at build time):
        u of shape (M, K), vL and gap of shape (M, 1) -> (M, K) [m]. The hot path of max-feasible."""
        vL = np.asarray(vL, float)
        return self.first_move_margin_pre(u, gap, self.lead_travel_values(vL), self.c0(vL))

    def first_move_margin_pre(self, u: Any, gap: Any, lt: np.ndarray, c0: np.ndarray) -> np.ndarray:
        """``first_move_margin_fast`` with LT_k(vL) (M, 1, N) and c0(vL) (M, 1, N, P) precomputed."""
        u, gap = np.asarray(u, float), np.asarray(gap, float)
        N, h = self.horizon, float(self.h)
        plan = np.maximum(0.0, u[..., None] + np.arange(N) * (float(self.a_plan) * h))  # (M, K, N)
        cum = np.cumsum(plan, axis=-1) * h
        c2, c1 = self._coeffs
        dist = (c2 * plan[..., None] ** 2 + c1 * plan[..., None] + c0).max(axis=-1)
        return (gap[..., None] + lt - cum - dist).min(axis=-1)

    def plan_margins(self, plan: Any, vL: Any, gap: Any) -> np.ndarray:
        """The N horizon margins of plans (shape (..., N)) from claims.horizon_margins [m]."""
        plan = np.asarray(plan, dtype=float)
        out = self._np_margins(*[plan[..., k] for k in range(self.horizon)], np.asarray(vL, float),
                               np.asarray(gap, float))
        return np.moveaxis(out, 0, -1)

    def first_move_margin_exact(self, u: Fraction, vL: Fraction, gap: Fraction) -> Fraction:
        """min_k margin of "first move u then brake", in exact rationals [m] (a ``ball.Ball`` enclosure when
        vL or gap is one)."""
        return rmin([to_fraction(f(u, vL, gap)) for f in self._ex_first])

    def plan_margins_exact(self, plan: Sequence[Fraction], vL: Fraction, gap: Fraction) -> list[Fraction]:
        """The N horizon margins of a plan, exactly [m]."""
        return [to_fraction(f(*plan, vL, gap)) for f in self._ex_margins]

    def bounds0(self, v: Any) -> tuple[Any, Any]:
        """Speed range of the first move, eqs. (3)-(4) with the rule's braking [m/s]."""
        if isinstance(v, Fraction):
            return max(Fraction(0), v + self.a_plan * self.h), min(self.v_max, v + self.a_max * self.h)
        return max(0.0, v + float(self.a_plan * self.h)), min(float(self.v_max), v + float(self.a_max * self.h))


def _vector_fn(exprs: Sequence[sp.Expr], names: Sequence[str]) -> Callable[..., np.ndarray]:
    """Stack of compiled numpy functions: f(*arrays) -> array of shape (len(exprs), *broadcast shape)."""
    fns = [numpy_function(e, names) for e in exprs]

    def evaluate(*args: Any) -> np.ndarray:
        shape = np.broadcast_shapes(*(np.shape(a) for a in args))
        return np.stack([np.broadcast_to(np.asarray(f(*args), dtype=float), shape) for f in fns])

    return evaluate


def _subs(expr: sp.Expr, values: dict[sp.Symbol, sp.Expr]) -> sp.Expr:
    return sp.sympify(expr).xreplace(values)


def _pieces_of(dist: sp.Expr, u: sp.Symbol, rule_key: str) -> tuple[Piece, ...]:
    args = dist.args if isinstance(dist, sp.Max) else (dist,)
    out = []
    state = {SYM["vL"], SYM["gap"], SYM["v"]}
    for piece in args:
        try:
            poly = sp.Poly(sp.expand(piece), u)
        except sp.PolynomialError:
            poly = None
        if poly is None or poly.degree() > 2:
            raise InvalidVariant(
                f"MPC (5) needs the distance of rule {rule_key} to be a maximum of quadratics in the own speed; "
                f"got {piece}", field=f"rules.{rule_key}", value=str(dist),
                hint="Write the distance as a polynomial of degree <= 2 in v (Max of such pieces is allowed).")
        coeffs = [poly.coeff_monomial(u**i) for i in range(3)]
        if coeffs[1].free_symbols & state or coeffs[2].free_symbols & state:
            raise InvalidVariant(f"the u and u^2 coefficients of the distance of rule {rule_key} depend on the state",
                                 field=f"rules.{rule_key}", value=str(dist),
                                 hint="Only the constant term may depend on vL.")
        c2 = float(coeffs[2])
        if c2 < 0:
            raise InvalidVariant(f"the distance of rule {rule_key} is concave in the own speed (u^2 coefficient "
                                 f"{coeffs[2]}): MPC (5) is not convex", field=f"rules.{rule_key}", value=str(dist))
        out.append(Piece(c2, float(coeffs[1]), coeffs[0]))
    return tuple(out)


_MODELS: dict[tuple[Any, ...], HorizonModel] = {}


def model_key(protocol: Protocol, rule_key: str, interp: Interpretation, params: Params, horizon: int,
              cls: str) -> tuple[Any, ...]:
    """A cache key: protocol hash, every resolved reading, the exact parameters, N and class."""
    readings = tuple((a, interp.get(a)) for a in AMBIGUITIES)
    return (protocol.hash(), rule_key, readings, params.h, params.d_min, params.iv, params.hv,
            params.lane_width, horizon, cls)


def build_model(protocol: Protocol, rule_key: str, interp: Interpretation | None, params: Params, horizon: int,
                cls: str = "iv") -> HorizonModel:
    """Compile MPC (5) for *rule_key* and horizon N (``claims`` expressions, ``params.subs(cls)``); cached."""
    interp = interp or Interpretation()
    key = model_key(protocol, rule_key, interp, params, horizon, cls)
    if key not in _MODELS:
        _MODELS[key] = _build_model(protocol, rule_key, interp, params, horizon, cls, key)
    return _MODELS[key]


def _build_model(protocol: Protocol, rule_key: str, interp: Interpretation, params: Params, horizon: int,
                 cls: str, key: tuple[Any, ...]) -> HorizonModel:
    values = params.subs(cls)
    vc = params.vehicle(cls)
    a_sym = claims.rule_braking(protocol, rule_key)
    a_plan = to_fraction(values[a_sym])
    vL, gap, u = SYM["vL"], SYM["gap"], claims.u
    pred = claims.leader_prediction(protocol, rule_key, interp, horizon, lead_speed=vL)
    h = SYM["h"]
    pieces: list[tuple[Piece, ...]] = []
    travel: list[sp.Expr] = []
    acc: sp.Expr = sp.Integer(0)
    for k in range(horizon):
        acc = acc + pred[k][1] * h
        travel.append(_subs(acc, values))
        dist_k = _subs(claims.initial_distance(protocol, rule_key, interp, speed=u, lead_speed=pred[k][0]), values)
        pieces.append(_pieces_of(dist_k, u, rule_key))
    if len({len(p) for p in pieces}) != 1:
        raise InvalidVariant(f"the distance of rule {rule_key} changes shape along the horizon",
                             field=f"rules.{rule_key}")
    plan = list(U[:horizon])
    margins = tuple(_subs(m, values) for m in
                    claims.horizon_margins(protocol, rule_key, interp, horizon, plan=plan, lead_speed=vL,
                                           gap0=gap).values())
    cont = claims.braking_plan(protocol, rule_key, horizon, start=u - a_sym * h)
    first = tuple(_subs(m, values) for m in
                  claims.horizon_margins(protocol, rule_key, interp, horizon, plan=cont, lead_speed=vL,
                                         gap0=gap).values())
    dist = _subs(claims.initial_distance(protocol, rule_key, interp), values)
    model = HorizonModel(
        key=key,
        rule_key=rule_key, horizon=horizon, h=params.h, a_plan=a_plan, a_max=vc.a_max, v_max=vc.v_max,
        pieces=tuple(pieces), lead_travel=tuple(travel), margins=margins, first_move_margins=first,
        distance=dist, monotone=all(p.c2 >= 0 and p.c1 >= 0 for row in pieces for p in row))
    _check_decomposition(model)
    return model


def _check_decomposition(model: HorizonModel, samples: int = 3) -> None:
    """The piece decomposition equals claims.horizon_margins at random exact rational points."""
    rng = random.Random(1234)
    N = model.horizon
    for _ in range(samples):
        point = {U[k]: sp.Rational(rng.randint(0, 400), 10) for k in range(N)}
        point[SYM["vL"]] = sp.Rational(rng.randint(0, 400), 10)
        point[SYM["gap"]] = sp.Rational(rng.randint(0, 1000), 10)
        cum = sp.Integer(0)
        for k in range(N):
            cum += point[U[k]] * sp.Rational(model.h.numerator, model.h.denominator)
            lt = model.lead_travel[k].xreplace(point)
            dist = sp.Max(*[sp.nsimplify(p.c2) * point[U[k]] ** 2 + sp.nsimplify(p.c1) * point[U[k]]
                            + p.c0.xreplace(point) for p in model.pieces[k]])
            mine = point[SYM["gap"]] + lt - cum - dist
            ref = model.margins[k].xreplace(point)
            if abs(float(mine - ref)) > 1e-9 * (1 + abs(float(ref))):
                raise InvalidVariant(f"internal: MPC (5) decomposition of {model.rule_key} disagrees with "
                                     f"claims.horizon_margins at k={k} ({float(mine)} vs {float(ref)})")


# --- objectives (Table I) ---------------------------------------------------------------------
@dataclass(frozen=True)
class Objective:
    """A Table I objective: ``kind`` and its constants (alpha: discount per slot; spacing d [m];
    split_rate: growth of the split target spacing [m/s]; desired_speed for ``follow`` [m/s])."""

    kind: str = "follow"
    alpha: float = 0.1
    spacing: float = 2.5
    split_rate: float = 1.0
    desired_speed: float | None = None

    def weights(self, horizon: int) -> np.ndarray:
        """w_k for k = 1..N-1 (the k = 0 term is constant)."""
        k = np.arange(1, horizon, dtype=float)
        return np.ones_like(k) if self.kind == "follow" else np.exp(-self.alpha * k)

    def shape_key(self) -> tuple[Any, ...]:
        return (self.kind == "follow", 0.0 if self.kind == "follow" else self.alpha)


@dataclass(frozen=True)
class MPCState:
    """What an IV knows at time t: own and leader speed over the previous slot [m/s], gap [m]."""

    v: float
    vL: float
    gap: float


def objective_targets(model: HorizonModel, objective: Objective, state: MPCState) -> np.ndarray:
    """r_k, k = 1..N-1: the own travel x_{t+kh} - x_t each objective term aims at [m]."""
    vd = objective.desired_speed if objective.desired_speed is not None else float(model.v_max)
    return targets_array(model, objective.kind, np.array([state.vL]), np.array([state.gap]), np.array([vd]),
                         np.array([objective.spacing]), np.array([objective.split_rate]))[0]


def targets_array(model: HorizonModel, kind: str, vL: np.ndarray, gap: np.ndarray, desired: np.ndarray,
                  spacing: np.ndarray, split_rate: np.ndarray) -> np.ndarray:
    """Vectorised ``objective_targets`` for vehicles sharing one objective kind: shape (M, N-1) [m]."""
    N, h = model.horizon, float(model.h)
    k = np.arange(1, N, dtype=float)[None, :]
    if kind == "follow":
        return k * h * desired[:, None]
    lead = model.lead_travel_values(vL)[:, : N - 1]  # x^Lead_{t+kh} - x^Lead_t for k = 1..N-1
    d = spacing[:, None] + (k * h * split_rate[:, None] if kind == "split" else 0.0)
    return gap[:, None] + lead - d


@dataclass
class MPCResult:
    """The answer of one MPC solve: classified status, the plan (speeds u_0..u_{N-1} [m/s]) and its
    first move, the worst re-checked horizon margin [m] (None if not re-checked) and solve time [s]."""

    status: SolveStatus
    plan: np.ndarray | None = None
    first: float | None = None
    recheck: float | None = None
    seconds: float = 0.0

    @property
    def feasible(self) -> bool:
        return self.status.feasible and self.plan is not None


RECHECK_TOL = 1e-7
"""Float re-check tolerance [m or m/s] for a solver's plan in float mode."""


def recheck_plan(model: HorizonModel, plan: np.ndarray, state: MPCState, tol: float = RECHECK_TOL) -> float:
    """Substitute a plan into every constraint of MPC (5); returns the worst signed slack (>= -tol passes)."""
    h = float(model.h)
    lo0, hi0 = model.bounds0(state.v)
    dv = np.diff(np.concatenate([[plan[0]], plan]))[1:]
    slack = [plan[0] - lo0, hi0 - plan[0], float(np.min(plan)), float(model.v_max) - float(np.max(plan)),
             float(np.min(dv - float(model.a_plan) * h)) if len(dv) else math.inf,
             float(np.min(float(model.a_max) * h - dv)) if len(dv) else math.inf,
             float(np.min(model.plan_margins(plan, state.vL, state.gap)))]
    return float(min(slack))


def recheck_plans(model: HorizonModel, plans: np.ndarray, v: np.ndarray, vL: np.ndarray,
                  gap: np.ndarray) -> np.ndarray:
    """Vectorised ``recheck_plan``: plans (M, N) -> worst signed slack per plan."""
    h = float(model.h)
    lo0 = np.maximum(0.0, v + float(model.a_plan) * h)
    hi0 = np.minimum(float(model.v_max), v + float(model.a_max) * h)
    worst = np.minimum(plans[:, 0] - lo0, hi0 - plans[:, 0])
    worst = np.minimum(worst, plans.min(axis=1))
    worst = np.minimum(worst, float(model.v_max) - plans.max(axis=1))
    if model.horizon > 1:
        dv = np.diff(plans, axis=1)
        worst = np.minimum(worst, (dv - float(model.a_plan) * h).min(axis=1))
        worst = np.minimum(worst, (float(model.a_max) * h - dv).min(axis=1))
    return np.minimum(worst, model.plan_margins(plans, vL, gap).min(axis=1))


def _finish(model: HorizonModel, status: SolveStatus, plan: np.ndarray | None, state: MPCState,
            seconds: float) -> MPCResult:
    if not status.feasible or plan is None:
        return MPCResult(status, None, None, None, seconds)
    worst = recheck_plan(model, plan, state)
    if worst < -RECHECK_TOL:
        return MPCResult(SolveStatus(Outcome.UNKNOWN, f"recheck-failed({worst:.3g})", status.solver), plan,
                         float(plan[0]), worst, seconds)
    return MPCResult(status, plan, float(plan[0]), worst, seconds)


# --- the cvxpy reference ----------------------------------------------------------------------
@dataclass
class CvxpyMPC:
    """MPC (5) as a DPP cvxpy problem (compiled once per model and objective shape)."""

    model: HorizonModel
    objective_key: tuple[Any, ...]
    problem: Any
    u: Any
    params: dict[str, Any]


@functools.lru_cache(maxsize=128)
def _cvxpy_problem(model: HorizonModel, objective_key: tuple[Any, ...], weights: tuple[float, ...]) -> CvxpyMPC:
    import cvxpy as cp

    N = model.horizon
    u, cons, params = _cvxpy_constraints(model)
    target = cp.Parameter(max(N - 1, 1), name="target")
    if N > 1:
        travel = cp.hstack([cp.sum(u[:k]) for k in range(1, N)])  # objective scaled by 1/h^2 (same optimiser)
        obj = cp.sum(cp.multiply(np.array(weights), cp.square(travel - target)))
    else:
        obj = cp.Constant(0)
    problem = cp.Problem(cp.Minimize(obj), cons)
    return CvxpyMPC(model, objective_key, problem, u, {"target": target, **params})


@functools.lru_cache(maxsize=128)
def _cvxpy_feasibility(model: HorizonModel) -> CvxpyMPC:
    """MPC (5)'s constraints with a zero objective: a pure feasibility problem (DPP, compiled once)."""
    import cvxpy as cp

    u, cons, params = _cvxpy_constraints(model)
    return CvxpyMPC(model, ("feasibility",), cp.Problem(cp.Minimize(cp.Constant(0)), cons), u, params)


def _cvxpy_constraints(model: HorizonModel) -> tuple[Any, list[Any], dict[str, Any]]:
    """The decision speeds and the constraints of MPC (5) with the state as cvxpy Parameters."""
    import cvxpy as cp

    N, h = model.horizon, float(model.h)
    P = model.n_pieces
    u = cp.Variable(N, name="u")
    lo0 = cp.Parameter(name="lo0")
    hi0 = cp.Parameter(name="hi0")
    rhs = [cp.Parameter(N, name=f"rhs{p}") for p in range(P)]  # gap + LT_k - c0_{k,p}
    cum = cp.cumsum(u) * h
    cons = [u[0] >= lo0, u[0] <= hi0, u >= 0, u <= float(model.v_max)]
    if N > 1:
        du = u[1:] - u[:-1]
        cons += [du >= float(model.a_plan) * h, du <= float(model.a_max) * h]
    for p in range(P):
        c2 = np.array([model.pieces[k][p].c2 for k in range(N)])
        c1 = np.array([model.pieces[k][p].c1 for k in range(N)])
        quad = cp.multiply(c2, cp.square(u)) if np.any(c2 > 0) else 0
        cons.append(cum + quad + cp.multiply(c1, u) <= rhs[p])
    return u, cons, {"lo0": lo0, "hi0": hi0, **{f"rhs{p}": r for p, r in enumerate(rhs)}}


def rhs_values(model: HorizonModel, vL: Any, gap: Any) -> np.ndarray:
    """gap + LT_k(vL) - c0_{k,p}(vL), shape vL.shape + (P, N) [m]."""
    vL, gap = np.asarray(vL, dtype=float), np.asarray(gap, dtype=float)
    out = gap[..., None, None] + model.lead_travel_values(vL)[..., :, None] - model.c0(vL)
    return np.swapaxes(out, -1, -2)


def solve_mpc_cvxpy(model: HorizonModel, objective: Objective, state: MPCState) -> MPCResult:
    """The per-vehicle reference: MPC (5) solved by cvxpy + Clarabel, plan re-checked in floats."""
    weights = tuple(float(w) for w in objective.weights(model.horizon))
    prob = _cvxpy_problem(model, objective.shape_key(), weights)
    targets = objective_targets(model, objective, state)
    return _solve_prepared(prob, model, state, targets / float(model.h) if len(targets) else np.zeros(1))


def _solve_prepared(prob: Any, model: HorizonModel, state: MPCState, target: np.ndarray | None) -> MPCResult:
    """Set the DPP parameters of *prob* for *state* (and the objective *target*, if any), solve with
    Clarabel, map the status (``status.classify``) and re-check the plan."""
    import cvxpy as cp

    lo0, hi0 = model.bounds0(state.v)
    start = time.perf_counter()
    if lo0 > hi0:
        return MPCResult(SolveStatus(Outcome.INFEASIBLE, "empty-speed-range", "bounds"), seconds=0.0)
    prob.params["lo0"].value = lo0
    prob.params["hi0"].value = hi0
    for p, row in enumerate(rhs_values(model, state.vL, state.gap)):
        prob.params[f"rhs{p}"].value = row
    if target is not None:
        prob.params["target"].value = target
    try:
        prob.problem.solve(solver=cp.CLARABEL, tol_gap_abs=SOLVER_TOL, tol_gap_rel=SOLVER_TOL,
                           tol_feas=SOLVER_TOL)
        status = classify(prob.problem.status, "cvxpy/clarabel")
    except cp.error.SolverError as exc:
        status = SolveStatus(Outcome.UNKNOWN, f"solver-error: {exc}", "cvxpy/clarabel")
    plan = None if prob.u.value is None else np.asarray(prob.u.value, dtype=float)
    return _finish(model, status, plan, state, time.perf_counter() - start)


def solve_feasibility_cvxpy(model: HorizonModel, state: MPCState) -> MPCResult:
    """MPC (5) as a pure feasibility problem (zero objective) solved by cvxpy + Clarabel, plan re-checked in
    floats; the status goes through ``status.classify`` like every other solve."""

    return _solve_prepared(_cvxpy_feasibility(model), model, state, None)


# --- MPC (15): the convex (longitudinal, single-lane) part of the lane-change MPC --------------------
@dataclass(frozen=True, eq=False)
class LaneChangeModel:
    """The part of MPC (15) that is a convex program in the own speeds u_0..u_{N-1} along the lane [m/s].

    MPC (15) adds to MPC (5)'s speed bounds two families of horizon constraints: following c^j (the vehicle
    of C+_I1 chosen by (15)), ``cj`` -- an MPC (5) ``HorizonModel`` for the rule row the caller names (the
    simulator uses condition (i)'s distance D0 with the lane-change a_min, ``sim.multilane.lane_protocol``),
    so its constraints are exactly MPC (5)'s; and keeping behind c^l with x_t(c^l) held fixed over the horizon,
    as printed: ``x_t(c^l) - x_{t+(k+1)h} >= d_s(u_k, a_min)``, i.e. ``h sum_{j<=k} u_j + d_s(u_k) <= gap_l``
    with d_s the protocol's ``ds`` distance (``cl_pieces``: its convex quadratic pieces in u).

    The unicycle part is *not* in the convex program: eq. (1)'s lateral motion y' = v sin(theta) and the
    angular velocity omega enter MPC (15) through sin/cos of the heading, which is not convex. The paper builds
    the angular-velocity region from the velocity region; here the speed u_k is decided first by this convex
    program (the objective J of (15) involves only y and theta, so the speed is chosen like the single-lane
    objectives: ``objective``), and the heading/steering profile is then chosen inside the admissible angular
    region by the simulator (``sim.multilane``, step 5 of its docstring). The speed along the lane is
    u_k cos(theta) <= u_k, so the constraints on u_k bound the longitudinal travel from above (the safe side).
    """

    cj: HorizonModel
    cl_pieces: tuple[Piece, ...]
    a_cl: Fraction


def build_lane_change_model(protocol: Protocol, interp: Interpretation | None, params: Params, horizon: int,
                            cj_rule_key: str, cls: str = "iv") -> LaneChangeModel:
    """MPC (15)'s convex part for the c^j rule row *cj_rule_key* (see ``LaneChangeModel``)."""
    interp = interp or Interpretation()
    cj = build_model(protocol, cj_rule_key, interp, params, horizon, cls)
    a_sym = claims.rule_braking(protocol, cj_rule_key)
    ds = _subs(protocol.call("ds", interp, v=claims.u, a=a_sym), params.subs(cls))
    return LaneChangeModel(cj, _pieces_of(ds, claims.u, "ds (MPC (15), c^l)"), to_fraction(params.subs(cls)[a_sym]))


def solve_lane_change_cvxpy(lc: LaneChangeModel, objective: Objective, state: MPCState, gap_l: float) -> MPCResult:
    """MPC (15)'s convex part solved by cvxpy + Clarabel: MPC (5) to c^j (``state``) plus the c^l constraints
    with gap_l = x_t(c^l) - x_t [m]. The plan is re-checked against c^j's margins and the c^l constraints."""
    import cvxpy as cp

    model = lc.cj
    N, h = model.horizon, float(model.h)
    lo0, hi0 = model.bounds0(state.v)
    if lo0 > hi0:
        return MPCResult(SolveStatus(Outcome.INFEASIBLE, "empty-speed-range", "bounds"), seconds=0.0)
    u, cons, params = _cvxpy_constraints(model)
    params["lo0"].value, params["hi0"].value = lo0, hi0
    for p, row in enumerate(rhs_values(model, state.vL, state.gap)):
        params[f"rhs{p}"].value = row
    cum = cp.cumsum(u) * h
    for piece in lc.cl_pieces:
        c0 = float(piece.c0)
        quad = piece.c2 * cp.square(u) if piece.c2 > 0 else 0
        cons.append(cum + quad + piece.c1 * u + c0 <= gap_l)
    targets = objective_targets(model, objective, state)
    weights = objective.weights(N)
    obj = (cp.sum(cp.multiply(weights, cp.square(cp.hstack([cp.sum(u[:k]) for k in range(1, N)])
                                                 - targets / h))) if N > 1 else cp.Constant(0))
    start = time.perf_counter()
    prob = cp.Problem(cp.Minimize(obj), cons)
    try:
        prob.solve(solver=cp.CLARABEL, tol_gap_abs=SOLVER_TOL, tol_gap_rel=SOLVER_TOL, tol_feas=SOLVER_TOL)
        status = classify(prob.status, "cvxpy/clarabel")
    except cp.error.SolverError as exc:
        status = SolveStatus(Outcome.UNKNOWN, f"solver-error: {exc}", "cvxpy/clarabel")
    plan = None if u.value is None else np.asarray(u.value, dtype=float)
    res = _finish(model, status, plan, state, time.perf_counter() - start)
    if res.feasible and res.plan is not None:
        cum_v = np.cumsum(res.plan) * h
        slack = min(float(np.min(gap_l - cum_v - (p.c2 * res.plan**2 + p.c1 * res.plan + float(p.c0))))
                    for p in lc.cl_pieces)
        if slack < -RECHECK_TOL:
            return MPCResult(SolveStatus(Outcome.UNKNOWN, f"recheck-failed-cl({slack:.3g})", status.solver),
                             res.plan, res.first, slack, res.seconds)
    return res


def braking_feasible_float(model: HorizonModel, state: MPCState) -> bool:
    """MPC (5) is feasible iff its maximal-braking plan is (valid when ``model.monotone``)."""
    lo0, hi0 = model.bounds0(state.v)
    return lo0 <= hi0 and float(model.first_move_margin(lo0, state.vL, state.gap)) >= 0


__all__ = [
    "OBJECTIVES",
    "TABLE1_READING",
    "HorizonModel",
    "LaneChangeModel",
    "MPCResult",
    "MPCState",
    "Objective",
    "Piece",
    "braking_feasible_float",
    "build_lane_change_model",
    "build_model",
    "objective_targets",
    "recheck_plan",
    "recheck_plans",
    "rhs_values",
    "solve_feasibility_cvxpy",
    "solve_lane_change_cvxpy",
    "solve_mpc_cvxpy",
    "targets_array",
]
