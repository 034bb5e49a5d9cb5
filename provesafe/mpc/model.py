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
import hashlib
import random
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
from ..kinematics import speed_bounds, speed_bounds_steps
from ..params import Params
from ..protocol import Protocol
from ..vocabulary import SYM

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

    @functools.cached_property
    def digest(self) -> str:
        """A short digest of ``key`` (content: protocol hash, rule, readings, parameters, N, class); a string, so
        hashing it is cheap (Python caches a string's hash), for the hot caches of the fast path."""
        return hashlib.sha256(repr(self.key).encode()).hexdigest()[:20]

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
            r = speed_bounds(v, self.a_plan, self.a_max, self.v_max, self.h)
        else:
            r = speed_bounds_steps(float(v), self._steps[0], self._steps[1], self._steps[2])
        return r.lower, r.upper

    @functools.cached_property
    def _steps(self) -> tuple[float, float, float]:
        """a_plan h, a_max h (exact products rounded once) and v_max as floats."""
        return float(self.a_plan * self.h), float(self.a_max * self.h), float(self.v_max)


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
        dist_k = _subs(claims.constraint_distance(protocol, rule_key, interp, speed=u, lead_speed=pred[k][0]), values)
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



@dataclass(frozen=True)
class MPCState:
    """What an IV knows at time t: own and leader speed over the previous slot [m/s], gap [m]."""

    v: float
    vL: float
    gap: float



def rhs_values(model: HorizonModel, vL: Any, gap: Any) -> np.ndarray:
    """gap + LT_k(vL) - c0_{k,p}(vL), shape vL.shape + (P, N) [m]."""
    vL, gap = np.asarray(vL, dtype=float), np.asarray(gap, dtype=float)
    out = gap[..., None, None] + model.lead_travel_values(vL)[..., :, None] - model.c0(vL)
    return np.swapaxes(out, -1, -2)


def braking_feasible_float(model: HorizonModel, state: MPCState) -> bool:
    """MPC (5) is feasible iff its maximal-braking plan is (valid when ``model.monotone``)."""
    lo0, hi0 = model.bounds0(state.v)
    return lo0 <= hi0 and float(model.first_move_margin(lo0, state.vL, state.gap)) >= 0
