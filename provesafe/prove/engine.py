"""The ``prove`` engine: obligations x interpretations -> exact verdicts with evidence.

For each obligation, the ambiguities it may depend on are narrowed to those that change its
claims for the given protocol and parameters (a reading that yields the identical claim is not
enumerated twice), then every reading of those is decided (``interpretations.readings``).
"""

from __future__ import annotations

import time
from fractions import Fraction
from typing import Any

import sympy as sp

from ..claims import Claim
from ..dims import dimension
from ..errors import DimensionError, ProvesafeError, UnknownName, did_you_mean
from ..interpretations import Interpretation, readings
from ..params import Params, fstr
from ..protocol import Protocol
from ..verdict import EngineResult, ObligationResult, Verdict
from ..vocabulary import SPEED, SYMBOLS
from . import memo, special
from .decide import GAP, Decision, decide, evaluate_claim, gap_for
from .memo import claim_key
from .obligations import SPECS, Part, Spec

DIMS = {**{n: d for n, (d, _) in SYMBOLS.items()}, "u": SPEED, "w": SPEED}


def _fp(parts: list[Part], params: Params) -> tuple[Any, ...]:
    return tuple(claim_key(memo.substituted(p.claim, params.subs(p.cls))) for p in parts)


_BUILDS: dict[tuple[Any, ...], tuple[Protocol, list[Part]]] = {}


def build_parts(spec: Spec, protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    """``spec.build(protocol, params, interp)``, remembered: the builders read the interpretation only
    through ``Interpretation.get``, so the key is the full (defaulted) reading."""
    from ..interpretations import AMBIGUITIES
    assert spec.build is not None
    key = (spec.id, id(protocol), params, tuple(interp.get(a) for a in sorted(AMBIGUITIES)))
    got = _BUILDS.get(key)
    if got is None or got[0] is not protocol:
        if len(_BUILDS) > 4000:
            _BUILDS.clear()
        got = (protocol, spec.build(protocol, params, interp))
        _BUILDS[key] = got
    return got[1]


def effective_deps(spec: Spec, protocol: Protocol, params: Params, base: Interpretation | None = None) -> list[str]:
    """The ambiguities among ``spec.deps`` whose readings change the obligation's claims."""
    if spec.build is None:
        return sorted(special.deps(spec, protocol))
    from ..interpretations import AMBIGUITIES
    ref = Interpretation()
    base_fp = _fp(build_parts(spec, protocol, params, ref), params)
    keep = []
    for a in spec.deps:
        for opt in AMBIGUITIES[a].options:
            if opt == AMBIGUITIES[a].default:
                continue
            if _fp(build_parts(spec, protocol, params, Interpretation({a: opt})), params) != base_fp:
                keep.append(a)
                break
    return sorted(keep)


def dims_ok(claims: list[Claim]) -> tuple[bool, list[str]]:
    """Dimensional analysis of every constraint and margin (all must be consistent; margins lengths)."""
    problems = []
    for c in claims:
        for b in c.constraints:
            try:
                dimension(b.expr, field=b.label, dims=DIMS)
            except DimensionError as exc:
                problems.append(f"{b.label}: {exc.message}")
        for lab, m in c.margins.items():
            try:
                dimension(m, field=lab, dims=DIMS)
            except DimensionError as exc:
                problems.append(f"{lab}: {exc.message}")
    return (not problems), problems


def _point_strs(pt: dict[str, Fraction]) -> dict[str, str]:
    return {k: fstr(v) for k, v in pt.items()}


_CACHE: dict[tuple[Any, ...], Decision] = {}


def _decide_cached(claim: Claim, strict: bool) -> Decision:
    """decide() memoised on the exact claim (readings often give identical parts)."""
    key = (claim_key(claim, labels=True), strict)
    if key not in _CACHE:
        if len(_CACHE) > 2000:
            _CACHE.clear()
        _CACHE[key] = decide(claim, strict=strict)
    return _CACHE[key]


def decide_part(part: Part, params: Params) -> dict[str, Any]:
    """Decide one part and replay its counterexample; returns a record for the evidence."""
    claim = memo.substituted(part.claim, params.subs(part.cls))
    claim = Claim(claim.id, part.claim.statement, claim.variables, claim.constraints, claim.margins,
                  claim.gap_hypothesis, part.claim.source, claim.depends_on, claim.notes)
    dec: Decision = _decide_cached(claim, part.strict)
    rec: dict[str, Any] = {"part": part.name, "role": part.role, "status": dec.status, "reason": dec.reason,
                           "decision": dec, "claim": claim, "raw": part.claim}
    if dec.status != "violated" or dec.point is None:
        return rec
    point = dict(dec.point)
    if GAP in claim.variables:
        found = gap_for(claim, point, strict=part.strict)
        if found is None:
            rec.update(status="unknown", reason="a violating point was found but no violating gap (engine bug?)")
            return rec
        point["gap"] = found[0]
    ev = evaluate_claim(claim, point)
    cons_ok = all(ok for _, ok in ev["constraints"].values())
    bad = {k: m for k, m in ev["margins"].items() if m < 0 or (part.strict and m <= 0)}
    if not cons_ok or not bad:
        rec.update(status="unknown", reason="the minimiser does not violate the claim when re-evaluated exactly "
                                            "(engine bug: report it)")
        return rec
    label, value = min(bad.items(), key=lambda kv: kv[1])
    rr = part.replay(point)
    state = {k: x for k, x in point.items() if k not in ("u", "w")}
    actions = {"follower_first_move_u" if k == "u" else "leader_speed_w": fstr(x) for k, x in point.items()
               if k in ("u", "w")}
    if "brake" in part.name or "braking" in part.name:
        actions["follower"] = "maximal braking (eqs. (3)-(4) lower bound each slot)"
    rec["counterexample"] = {"state": _point_strs(state), "actions": actions, "margin_label": label,
                             "margin": fstr(value), "replay": rr.to_dict(), "replayed": rr.violated}
    if not rr.violated:
        rec.update(status="unknown", reason=f"the exact replay does not confirm the violation ({rr.detail}); "
                                            "engine bug: report it")
    else:
        rec["status"] = "refuted"
    return rec


def combine(records: list[dict[str, Any]]) -> tuple[Verdict, str, dict[str, Any] | None]:
    """Roles: 'all' parts must all be proved; 'prove' parts prove only; 'refute' parts refute only."""
    for r in records:
        if r["role"] in ("all", "refute") and r["status"] == "refuted":
            return Verdict.REFUTED, f"{r['part']}: violated, counterexample replayed exactly", r["counterexample"]
    need = [r for r in records if r["role"] in ("all", "prove")]
    if need and all(r["status"] == "proved" for r in need):
        return Verdict.PROVED, "; ".join(f"{r['part']}: {r['reason']}" for r in need), None
    open_ = [r for r in need if r["status"] != "proved"]
    reason = "; ".join(f"{r['part']}: {r['status']} ({r['reason']})" for r in open_)
    refuters = [r for r in records if r["role"] == "refute"]
    if refuters:
        reason += "; the step from states satisfying the hypothesis: " + ", ".join(
            f"{r['status']}" for r in refuters)
    return Verdict.UNKNOWN, reason, None


def evidence_of(records: list[dict[str, Any]]) -> dict[str, Any]:
    out = []
    for r in records:
        dec: Decision = r["decision"]
        out.append({"part": r["part"], "role": r["role"], "status": r["status"], "reason": r["reason"],
                    "statement": r["raw"].statement or r["raw"].id, "source": r["raw"].source,
                    "pieces": dec.n_leaves,
                    "minimum": None if dec.min_value is None else fstr(dec.min_value),
                    "minimum_at": None if dec.min_where is None else _point_strs(dec.min_where),
                    "gap_bounds": dec.gap_bounds, "margins": dec.simplified,
                    "constraints": [f"{b.label}: {sp.sstr(b.expr)} {'>' if b.strict else '>='} 0"
                                    for b in r["claim"].constraints],
                    "leaves": [{"margin": lf.margin, "pieces": lf.pieces, "status": lf.status,
                                "minimum": None if lf.minimum is None else fstr(lf.minimum),
                                "at": None if lf.where is None else _point_strs(lf.where),
                                "polynomial": lf.polynomial} for lf in dec.leaves[:10]]})
    return {"parts": out}


def run_obligation(spec: Spec, protocol: Protocol, params: Params, interp: Interpretation) -> ObligationResult:
    """One obligation under one reading. An expression the exact method cannot handle (e.g. a variant's
    ``Min`` of two state variables in a place it does not split) gives ``unknown`` with the reason, never a
    crash of the whole run and never a verdict."""
    t0 = time.perf_counter()
    try:
        return _run_obligation(spec, protocol, params, interp, t0)
    except ProvesafeError:
        raise
    except Exception as exc:  # reported as the reason of an `unknown`
        text = " ".join(f"{type(exc).__name__}: {exc}".split())[:300]
        return ObligationResult(spec.id, spec.claim, interp.to_dict(), Verdict.UNKNOWN,
                                f"not decided: the exact method cannot handle this protocol's expressions ({text})",
                                {}, None, None, "prove", round(time.perf_counter() - t0, 3))


def _run_obligation(spec: Spec, protocol: Protocol, params: Params, interp: Interpretation,
                    t0: float) -> ObligationResult:
    if spec.build is None:
        res = special.run(spec, protocol, params, interp)
        res.seconds = round(time.perf_counter() - t0, 3)
        return res
    parts = build_parts(spec, protocol, params, interp)
    records = [decide_part(p, params) for p in parts]
    verdict, reason, cx = combine(records)
    ok, problems = dims_ok([p.claim for p in parts])
    ev = evidence_of(records)
    if problems:
        ev["dimension_problems"] = problems
    if cx is not None:
        cx = {**cx, "params": params.to_dict()}
    return ObligationResult(spec.id, spec.claim, interp.to_dict(), verdict, reason, ev, cx, ok, "prove",
                            round(time.perf_counter() - t0, 3))


def obligation_results(oid: str, protocol: Protocol, params: Params,
                       interpretation: Interpretation | None = None) -> list[ObligationResult]:
    """Every reading of obligation *oid* (only *interpretation*'s when given), decided exactly."""
    spec = SPECS[oid]
    try:
        deps = effective_deps(spec, protocol, params)
    except ProvesafeError:
        raise
    except Exception:  # the readings are then all of the declared ones
        deps = sorted(spec.deps)
    base = interpretation or Interpretation()
    rs = readings(deps, interpretation) if interpretation is None else [base.restricted(deps)]
    return [run_obligation(spec, protocol, params, interp) for interp in rs]


def _task(args: tuple[str, Protocol, Params, Interpretation | None]) -> list[ObligationResult]:
    return obligation_results(*args)


def _parallel(ids: list[str], protocol: Protocol, params: Params, interpretation: Interpretation | None,
              jobs: int) -> list[list[ObligationResult]]:
    """The obligations decided by *jobs* worker processes, in the order of *ids* (deterministic)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    methods = multiprocessing.get_all_start_methods()
    ctx = multiprocessing.get_context("fork" if "fork" in methods else None)
    with ProcessPoolExecutor(max_workers=min(jobs, len(ids)), mp_context=ctx) as pool:
        return list(pool.map(_task, [(oid, protocol, params, interpretation) for oid in ids]))


def run_prove(protocol: Protocol, params: Params, interpretation: Interpretation | None = None, *,
              obligations: list[str] | None = None, symbolic: bool = False, jobs: int = 1) -> EngineResult:
    """Decide every obligation (or the named ones) for *protocol* and *params*.

    One ObligationResult per (obligation, reading of the ambiguities it depends on); with
    *interpretation* given, only its readings are taken. ``symbolic`` is kept for callers that
    pass False: the symbolic run is ``prove.parametric.run.run_prove_symbolic``. ``jobs`` > 1: obligations
    are decided by that many worker
    processes; the results (and their order) are the same as with one.
    """
    ids = obligations if obligations else list(SPECS)
    for oid in ids:
        if oid not in SPECS:
            raise UnknownName(f"{oid!r} is not an obligation", field="--obligation", value=oid,
                              hint=did_you_mean(oid, list(SPECS)))
    result = EngineResult("prove", protocol.id, protocol.hash(), params.to_dict(),
                          meta={"mode": "symbolic" if symbolic else "exact"})
    t0 = time.perf_counter()
    if symbolic:  # the parametric engine builds on this module, so it is not called from here (no import cycle)
        raise ValueError("run_prove(symbolic=True): use provesafe.prove.parametric.run.run_prove_symbolic "
                         "(provesafe prove --symbolic)")
    if jobs > 1 and len(ids) > 1:
        for rs in _parallel(ids, protocol, params, interpretation, jobs):
            result.results.extend(rs)
    else:
        for oid in ids:
            result.results.extend(obligation_results(oid, protocol, params, interpretation))
    result.meta["seconds"] = round(time.perf_counter() - t0, 3)
    return result
