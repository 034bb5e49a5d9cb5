"""Multi-lane pieces (Section III): safety-related sets (eqs. (9)-(13)) and the lane-change conditions.

Vehicles are seen through a ``LaneView`` (positions x [m], current lanes beta, target lanes alpha
(alpha = beta for a vehicle without a request), states s(t-h) in free / wait / processing, classes).
For HVs ahead, IVs read a turn light that is on as state ``processing`` (Section III): the caller puts
``processing`` in ``state`` for such HVs.

* ``safety_sets(view, i)``: C+_I1, C+_I2, C+_H, C-_I, C-_H and C^Yield of vehicle i, literally as
  printed (C+_H and C-_H contain every HV ahead / behind, in any lane, as eq. (11) and (13) say).
* ``lane_change_conditions(...)``: the lane-change protocol (i)-(iv) for an IV in state wait, and
* ``hv_conditions(...)``: the HV rule's lane-change conditions (i)-(ii): both evaluate the claims of
  ``claims.lane_change`` -- which conditions gate the class's wait -> processing (``gating_conditions``), which
  vehicle each is checked against (``GAP_ROLES``), its margin gap - rhs and strictness (``condition_check``,
  ``satisfied``); nothing here composes a condition.
* ``lemma2_time(...)``: the T of condition (iv) per Lemma 2 and the ``lemma2.sign`` reading, with Lemma 2's
  own hypotheses (d_s > 3 W_l / sqrt 2, eq. (16)) evaluated and recorded.
* ``audit_lane_changes(trace, ...)``: the independent monitor -- every lane-change start in a trace is
  re-checked from the trace arrays with the sets recomputed pair by pair from their definitions.

The stepping loop itself is ``provesafe.sim.multilane``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from typing import Any

from ..ball import Ball, Undecided, certainly, real, rmin
from ..claims import lane_change
from ..compile import exact_function, numpy_function, to_fraction
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..setting import Setting

STATES = ("free", "wait", "processing")


@dataclass(frozen=True)
class LaneView:
    """The multi-lane world at time t (one entry per vehicle)."""

    x: Sequence[Any]
    beta: Sequence[int]
    alpha: Sequence[int]
    state: Sequence[str]
    cls: Sequence[str]


@dataclass(frozen=True)
class SafetySets:
    """The safety-related sets of one vehicle (vehicle indices), eqs. (9)-(13)."""

    plus_i1: frozenset[int]
    plus_i2: frozenset[int]
    plus_h: frozenset[int]
    minus_i: frozenset[int]
    minus_h: frozenset[int]
    yield_: frozenset[int]


def safety_sets(view: LaneView, i: int) -> SafetySets:
    """C+_I1 (9), C+_I2 (10), C+_H (11), C-_I (12), C-_H (13) and C^Yield (14) of vehicle *i*."""
    x, beta, alpha, state, cls = view.x, view.beta, view.alpha, view.state, view.cls
    own = (beta[i], alpha[i])
    xi = x[i]
    i1, i2, hp, mi, mh, yl = [], [], [], [], [], []
    for j in range(len(x)):
        if j == i:
            continue
        iv = cls[j] == "iv"
        ahead, behind = xi <= x[j], xi >= x[j]
        in_own = beta[j] in own
        moving = state[j] in ("wait", "processing")
        if ahead:
            if iv and in_own and state[j] == "free":
                i1.append(j)
            if iv and moving and (in_own or alpha[j] in own):
                i2.append(j)
            if not iv:
                hp.append(j)
            if (beta[j] == beta[i] or alpha[j] == beta[i]) and state[j] == "processing":
                yl.append(j)
        if behind:
            if iv and (in_own or (alpha[j] in own and state[j] == "processing")):
                mi.append(j)
            if not iv:
                mh.append(j)
    return SafetySets(frozenset(i1), frozenset(i2), frozenset(hp), frozenset(mi), frozenset(mh), frozenset(yl))


@dataclass(frozen=True)
class ConditionResult:
    """One lane-change condition: holds, and its worst signed margin gap - rhs [m] (None: vacuous)."""

    id: str
    holds: bool
    margin: Any


@dataclass(frozen=True)
class Compiled:
    """An expression with the parameters substituted, compiled to an exact evaluator of its arguments."""

    fn: Any
    names: tuple[str, ...]

    def __call__(self, **args: Any) -> Any:
        return to_fraction(self.fn(*[real(args[n]) for n in self.names]))


def _compile(expr: Any, params: Params, cls: str) -> Compiled:
    e = expr.xreplace(params.subs(cls))
    names = tuple(sorted(s.name for s in e.free_symbols))  # type: ignore[attr-defined]
    return Compiled(exact_function(e, names), names)


def condition_function(protocol: Protocol, interp: Interpretation, params: Params,
                       cid: str) -> tuple[Any, tuple[str, ...]]:
    """The right-hand side of condition *cid* (``Protocol.condition_rhs``) with the parameters substituted,
    compiled to an exact evaluator; returns (fn, argument names). ``T`` [s] stays an argument. One per setting."""
    c = _condition(Setting.of(protocol, params, interp), cid)
    return c.fn, c.names


def _condition(setting: Setting, cid: str) -> Compiled:
    protocol = setting.protocol
    return setting.compiled("condition-rhs", cid, build=lambda: _compile(
        protocol.condition_rhs(cid, setting.interpretation), setting.params, protocol.condition(cid).who))


def _rhs(protocol: Protocol, interp: Interpretation, params: Params, cid: str, **args: Any) -> Fraction:
    return _condition(Setting.of(protocol, params, interp), cid)(**args)  # type: ignore[no-any-return]


@dataclass(frozen=True)
class _Check:
    """A condition's claim (``claims.lane_change.condition_check``) with its margin compiled for the setting."""

    check: lane_change.ConditionCheck
    margin: Compiled

    def at(self, gap: Any, own: Any, other: Any, T: Any) -> Any:
        """The margin gap - rhs [m] for the gap, the own speed, the other vehicle's speed (in the role's slot)."""
        slots = {"gap": gap, "v": own, "vL": other, "vF": other, "T": T}
        return self.margin(**{n: slots[n] for n in self.margin.names})


def _checks(setting: Setting, cls: str) -> list[_Check]:
    """The conditions gating class *cls*'s wait -> processing, compiled once per setting."""
    def build() -> list[_Check]:
        protocol, interp = setting.protocol, setting.interpretation
        out = []
        for cid in lane_change.gating_conditions(protocol, cls):
            chk = lane_change.condition_check(protocol, cid, interp)
            out.append(_Check(chk, _compile(chk.margin, setting.params, protocol.condition(cid).who)))
        return out
    return setting.compiled("condition-checks", cls, build=build)  # type: ignore[no-any-return]


def _evaluate(check: _Check, X: Sequence[Any], V: Sequence[Any], i: int, others: Sequence[int],
              T: Any) -> ConditionResult:
    """One condition for vehicle *i* against *others* (the role's vehicles): every margin must satisfy it;
    vacuous (holds, margin None) without any."""
    role = check.check.role
    ms = [check.at(X[i] - X[k] if role.behind else X[k] - X[i], V[i], V[k], T) for k in others]
    if not ms:
        return ConditionResult(check.check.id, True, None)
    return ConditionResult(check.check.id, all(lane_change.satisfied(m, check.check.strict) for m in ms),
                           rmin(ms) if len(ms) > 1 else ms[0])


def _select(role: lane_change.GapRole, protocol: Protocol, interp: Interpretation, params: Params,
            X: Sequence[Any], V: Sequence[Any], i: int, members: Iterable[int]) -> list[int]:
    """The vehicles of *members* a condition of *role* is checked against (``GapRole.select``)."""
    members = sorted(members)
    if not members:
        return []
    if role.select == "cj":
        j = cj_of(protocol, interp, params, X, V, i, members)
        return [] if j is None else [j]
    if role.select == "min-x":
        return [min(members, key=lambda c: (X[c], c))]
    return members


def lane_change_conditions(protocol: Protocol, interp: Interpretation | None, params: Params, view: LaneView,
                           v: Sequence[Any], i: int, *, T: Any) -> list[ConditionResult]:
    """The lane-change protocol (i)-(iv) for IV *i* in state wait (Section III.B): the conditions gating an IV's
    wait -> processing, each checked against its role's vehicles (``claims.lane_change.GAP_ROLES``): c^j the vehicle
    of C+_I1 chosen by MPC (15)'s rule, c^l the one of C*_I2 u C+_H with the smallest x (``cstar`` literal:
    C*_I2 = C+_I2), every vehicle of C-_I and of C-_H, with the time T [s]. v: speeds over the previous slot [m/s].
    Evaluated exactly: float inputs are taken at their exact binary value (``Fraction(float)``), so the result is
    exact for the given state.
    """
    interp = interp or Interpretation()
    sets = safety_sets(view, i)
    X = [real(x) for x in view.x]
    V = [real(s) for s in v]
    T = real(T)
    out: list[ConditionResult] = []
    for check in _checks(Setting.of(protocol, params, interp), "iv"):
        role = check.check.role
        members = set().union(*(getattr(sets, name) for name in role.sets))
        out.append(_evaluate(check, X, V, i, _select(role, protocol, interp, params, X, V, i, members), T))
    return out


def cj_of(protocol: Protocol, interp: Interpretation, params: Params, X: Sequence[Any], V: Sequence[Any], i: int,
          plus_i1: Iterable[int]) -> int | None:
    """c^j of MPC (15): argmin over C+_I1 of x(c) - x(c^i) + d_s(v(c), a_min) (``claims.lane_change.cj_choice_key``);
    ties broken by index. None when C+_I1 is empty."""
    members = sorted(plus_i1)
    if not members:
        return None
    setting = Setting.of(protocol, params, interp)
    key = setting.compiled("cj-choice", build=lambda: _compile(
        lane_change.cj_choice_key(protocol, setting.interpretation), params, "iv"))
    return min(members, key=lambda c: (key(gap=real(X[c]) - real(X[i]), vL=real(V[c])), c))


# --- HV rule (multi-lane) -------------------------------------------------------------------
@dataclass(frozen=True)
class HVNeighbours:
    """The vehicles of the HV multi-lane rule: c^j2 (leader in the current lane), c^j1 (nearest vehicle with
    x >= x(c^h) in the target lane) and c^i (nearest vehicle with x <= x(c^h) in the target lane)."""

    j2: int | None
    j1: int | None
    behind: int | None


def hv_neighbours(x: Sequence[Any], beta: Sequence[int], alpha_h: int, h: int,
                  in_target: Sequence[bool] | None = None) -> HVNeighbours:
    """``HVNeighbours`` of HV *h* with target lane *alpha_h* (ties by index). *in_target*: per vehicle, whether it
    counts in the target lane (``hv_in_target``); None: its current lane is the target lane (the paper)."""
    n = len(x)
    tgt = [beta[c] == alpha_h for c in range(n)] if in_target is None else list(in_target)
    same = [c for c in range(n) if c != h and beta[c] == beta[h] and x[c] > x[h]]
    ahead = [c for c in range(n) if c != h and tgt[c] and x[c] >= x[h]]
    behind = [c for c in range(n) if c != h and tgt[c] and x[c] <= x[h]]
    return HVNeighbours(min(same, key=lambda c: (x[c], c)) if same else None,
                        min(ahead, key=lambda c: (x[c], c)) if ahead else None,
                        max(behind, key=lambda c: (x[c], -c)) if behind else None)


def hv_in_target(protocol: Protocol, beta: Sequence[int], alpha: Sequence[int] | None,
                 states: Sequence[str] | None, target: int) -> list[bool]:
    """Per vehicle, whether the HV rule counts it in lane *target* (``lane_change.hv_target_member``: the
    protocol's ``hv_target_set``); *alpha* / *states*: targets and FSM states s(t-h) (None: nobody is changing)."""
    return [lane_change.hv_target_member(protocol, target, int(beta[c]),
                                         int(beta[c] if alpha is None else alpha[c]),
                                         "free" if states is None else str(states[c]))
            for c in range(len(beta))]


def _hv_others(role: lane_change.GapRole, nb: HVNeighbours) -> list[int]:
    """The vehicle an HV rule condition of *role* is checked against: c^j1 (nearest ahead) or c^i (nearest behind)
    in the target lane."""
    k = nb.j1 if role.select == "nearest-ahead" else nb.behind
    return [] if k is None else [k]


def hv_conditions(protocol: Protocol, interp: Interpretation | None, params: Params, x: Sequence[Any],
                  v: Sequence[Any], beta: Sequence[int], alpha_h: int, h: int, *,
                  alpha: Sequence[int] | None = None, states: Sequence[str] | None = None) -> list[ConditionResult]:
    """The HV rule's lane-change conditions (i)-(ii) for HV *h* with target lane *alpha_h*: the conditions gating an
    HV's wait -> processing (``claims.lane_change``), c^j1 / c^i by ``hv_neighbours``; vacuous when that vehicle
    does not exist. *alpha* / *states*: the others' target lanes and states s(t-h), for ``hv_in_target``."""
    interp = interp or Interpretation()
    nb = hv_neighbours(x, beta, alpha_h, h, hv_in_target(protocol, beta, alpha, states, alpha_h))
    X = [real(z) for z in x]
    V = [real(s) for s in v]
    return [_evaluate(check, X, V, h, _hv_others(check.check.role, nb), None)
            for check in _checks(Setting.of(protocol, params, interp), "hv")]


# --- Lemma 2: the time T of condition (iv) ----------------------------------------------------
@dataclass(frozen=True)
class LaneTime:
    """The T [s] used in condition (iv) and what Lemma 2 says about it.

    reading: ``lemma2.sign`` (``literal``: T = v/a_min, negative; ``magnitude``: T = -v/a_min, the time to
    stop); ds: d_s(v, a_min) [m]; hyp_width: Lemma 2's d_s > 3 W_l / sqrt(2); hyp_eq16: eq. (16) under
    ``lemma2.cos`` (float evaluation: evidence only, recorded in the trace)."""

    T: Fraction
    reading: str
    negative: bool
    ds: Fraction
    hyp_width: bool
    hyp_eq16: bool


def lemma2_time(protocol: Protocol, interp: Interpretation | None, params: Params, v: Any) -> LaneTime:
    """T for condition (iv) per Lemma 2 at own speed *v* [m/s] (``claims.lane_change.lemma2``: a_min per
    ``lane.a``, T per ``lemma2.sign``, eq. (16)'s argument per ``lemma2.cos``)."""
    setting = Setting.of(protocol, params, interp)
    lem = setting.compiled("lemma2", build=lambda: _lemma2_compiled(setting))
    v = real(v)
    T = lem["T"](v=v)
    ds = lem["ds"](v=v)
    hyp_width = lem["width"](v) > 0
    hyp16 = lem["eq16"](v) > 0
    return LaneTime(T, setting.reading("lemma2.sign"), certainly(lambda: T < 0), ds, hyp_width, hyp16)


def _lemma2_compiled(setting: Setting) -> dict[str, Any]:
    """T and d_s exact; the two hypotheses in floats (evidence recorded in the trace, never a verdict)."""
    lem = lane_change.lemma2(setting.protocol, setting.interpretation)
    subs = setting.params.subs("iv")
    width = numpy_function(lem.width.xreplace(subs), ["v"])
    eq16 = numpy_function(lem.eq16.xreplace(subs), ["v"])
    return {"T": _compile(lem.T, setting.params, "iv"), "ds": _compile(lem.ds, setting.params, "iv"),
            "width": lambda v: float(width(float(v))), "eq16": lambda v: float(eq16(float(v)))}


# --- the independent monitor: lane-change starts checked from a trace -------------------------
@dataclass
class StartCheck:
    """One lane-change start found in a trace (fsm wait -> processing at *step*), re-checked."""

    step: int
    vehicle: int
    cls: str
    from_lane: int
    to_lane: int
    margins: dict[str, Any]
    holds: bool | None
    T: Any = None
    failed: tuple[str, ...] = ()
    """The conditions that did not hold (``claims.lane_change.satisfied``)."""


def audit_lane_changes(trace: Any, protocol: Protocol, params: Params,
                       interp: Interpretation | None = None) -> list[StartCheck]:
    """Re-check every lane-change start of *trace* from its arrays only (x, v, lane, fsm and the scenario's
    target lanes), with the safety-related sets recomputed pair by pair from their definitions (eqs. (9)-(13),
    not ``safety_sets``) and the protocol's right-hand sides. A start at step t is fsm[t-1] = wait and
    fsm[t] = processing; s(t-h) = fsm[t-1]; alpha = target lane while in wait/processing, else the lane;
    an HV's turn light (on in wait/processing) reads as processing. Exact at the trace's values (enclosed
    where the trace holds ``ball.Ball`` values; a start whose check cannot be decided there has
    ``holds = None``)."""
    interp = interp or Interpretation()
    n = len(trace.scenario.vehicles)
    fsm = trace.fsm
    out: list[StartCheck] = []
    for t in range(1, len(trace.times)):
        for i in range(n):
            if not (fsm[t - 1][i] == "wait" and fsm[t][i] == "processing"):
                continue
            try:
                out.append(_check_start(trace, protocol, params, interp, t, i))
            except Undecided:
                out.append(StartCheck(t, i, trace.scenario.vehicles[i].cls, int(trace.lane[t][i]),
                                      int(trace.lane[t][i]), {}, None))
    return out


def _check_start(trace: Any, protocol: Protocol, params: Params, interp: Interpretation, t: int,
                 i: int) -> StartCheck:
    specs = trace.scenario.vehicles
    n = len(specs)
    fsm = trace.fsm
    X = [z if isinstance(z, Fraction | Ball) else Fraction(float(z)) for z in trace.x[t]]
    V = [z if isinstance(z, Fraction | Ball) else Fraction(float(z)) for z in trace.v[t]]
    beta = [int(b) for b in trace.lane[t]]
    prev = [str(s) for s in fsm[t - 1]]
    alpha = [specs[k].target_lane if prev[k] in ("wait", "processing") and specs[k].target_lane is not None
             else beta[k] for k in range(n)]
    seen = [lane_change.seen_state(specs[k].cls, prev[k]) for k in range(n)]
    setting = Setting.of(protocol, params, interp)
    if specs[i].cls == "hv":
        hv_margins = _audit_hv(protocol, interp, params, X, V, beta, alpha[i], i,
                               hv_in_target(protocol, beta, alpha, prev, alpha[i]))
        return _start(t, i, "hv", beta[i], alpha[i], hv_margins, _checks(setting, "hv"), None)
    own = {beta[i], alpha[i]}
    isiv = [s.cls == "iv" for s in specs]
    sets = {
        "plus_i1": [j for j in range(n) if j != i and isiv[j] and X[i] <= X[j] and beta[j] in own
                    and seen[j] == "free"],
        "plus_i2": [j for j in range(n) if j != i and isiv[j] and X[i] <= X[j] and seen[j] in ("wait", "processing")
                    and (alpha[j] in own or beta[j] in own)],
        "plus_h": [j for j in range(n) if j != i and not isiv[j] and X[i] <= X[j]],
        "minus_i": [k for k in range(n) if k != i and isiv[k] and X[i] >= X[k]
                    and (beta[k] in own or (alpha[k] in own and seen[k] == "processing"))],
        "minus_h": [k for k in range(n) if k != i and not isiv[k] and X[i] >= X[k]],
    }
    T = lemma2_time(protocol, interp, params, V[i]).T
    margins: dict[str, Any] = {}
    for check in _checks(setting, "iv"):
        role = check.check.role
        members = sorted({k for name in role.sets for k in sets[name]})
        margins[check.check.id] = _evaluate(check, X, V, i, _select(role, protocol, interp, params, X, V, i, members),
                                            T).margin
    return _start(t, i, "iv", beta[i], alpha[i], margins, _checks(setting, "iv"), T)


def _start(t: int, i: int, cls: str, src: int, dst: int, margins: dict[str, Any], checks: list[_Check],
           T: Any) -> StartCheck:
    """A ``StartCheck`` with ``holds`` and ``failed`` from each condition's strictness (vacuous ones hold)."""
    strict = {c.check.id: c.check.strict for c in checks}
    failed = tuple(k for k, m in margins.items() if m is not None and not lane_change.satisfied(m, strict[k]))
    return StartCheck(t, i, cls, src, dst, margins, not failed, T, failed)


def _audit_hv(protocol: Protocol, interp: Interpretation, params: Params, X: list[Any], V: list[Any],
              beta: list[int], target: int, h: int, in_target: list[bool]) -> dict[str, Any]:
    """The HV rule's conditions for c^j1 (the nearest vehicle ahead in the target lane) and c^i (the nearest one
    behind it there: argmax of x, as the rule defines it; ties by index as ``hv_neighbours``), recomputed from the
    positions (*in_target*: who counts in the target lane, ``hv_in_target``); the margins from the conditions'
    claims."""
    # not hv_neighbours: its j2 (own-lane leader) is not a condition's vehicle, and comparing interval positions
    # for it could stop an exact replay (Undecided) that does not need it
    ahead = [c for c in range(len(X)) if c != h and in_target[c] and X[c] >= X[h]]
    behind = [c for c in range(len(X)) if c != h and in_target[c] and X[c] <= X[h]]
    nb = HVNeighbours(None, min(ahead, key=lambda c: (X[c], c)) if ahead else None,
                      max(behind, key=lambda c: (X[c], -c)) if behind else None)
    return {check.check.id: _evaluate(check, X, V, h, _hv_others(check.check.role, nb), None).margin
            for check in _checks(Setting.of(protocol, params, interp), "hv")}
