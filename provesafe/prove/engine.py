"""The ``prove`` engine: obligations x interpretations -> exact verdicts with evidence.

For each obligation, the ambiguities it may depend on are narrowed to those that change its
claims for the given protocol and parameters (a reading that yields the identical claim is not
enumerated twice), then every reading of those is decided (``interpretations.readings``).
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Any

from ..buildcache import protocol_key
from ..errors import ProvesafeError, UnknownName, did_you_mean
from ..interpretations import Interpretation, readings
from ..params import Params, fstr
from ..protocol import Protocol
from ..symfast import fast_minmax
from ..verdict import EngineResult, ObligationResult, Verdict
from . import memo, special
from .decide import Decision
from .memo import claim_key
from .obligations import SPECS, Part, Spec
from .parts import DIMS, _decide_cached, _point_strs, decide_part, dims_ok  # noqa: F401  (re-exported)


def _fp(parts: list[Part], params: Params) -> tuple[Any, ...]:
    return tuple(claim_key(memo.substituted(p.claim, params.subs(p.cls))) for p in parts)


_BUILDS: dict[tuple[Any, ...], list[Part]] = {}


def build_parts(spec: Spec, protocol: Protocol, params: Params, interp: Interpretation) -> list[Part]:
    """``spec.build(protocol, params, interp)``, remembered by content: the protocol's definition hash,
    the parameter values and the full (defaulted) reading (the builders read the interpretation only
    through ``Interpretation.get``)."""
    assert spec.build is not None
    key = (spec.id, protocol_key(protocol), params, memo.interp_key(interp))
    got = _BUILDS.get(key)
    if got is None:
        if len(_BUILDS) > 4000:
            _BUILDS.clear()
        got = _BUILDS[key] = spec.build(protocol, params, interp)
    return got


def effective_deps(spec: Spec, protocol: Protocol, params: Params, base: Interpretation | None = None) -> list[str]:
    """The ambiguities among ``spec.deps`` whose readings change the obligation's claims."""
    if spec.build is None:
        return sorted(special.effective_deps(spec, protocol, params))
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
                    "constraints": [f"{b.label}: {memo.sstr(b.expr)} {'>' if b.strict else '>='} 0"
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
    if spec.build is not None:
        return [run_obligation(spec, protocol, params, interp) for interp in rs]
    # a dedicated decision (fallback, lane) whose problem is identical under two readings is decided once
    out: list[ObligationResult] = []
    seen: dict[Any, ObligationResult] = {}
    for interp in rs:
        fp = special.reading_fingerprint(spec, protocol, params, interp)
        if fp is not None and fp in seen:
            first = seen[fp]
            same = ", ".join(f"{k}={v}" for k, v in sorted(first.interpretation.items()))
            out.append(replace(first, interpretation=interp.to_dict(), seconds=0.0,
                               reason=f"the same problem as the reading {same} (identical distances, prediction and "
                                      f"moves): {first.reason}"))
            continue
        res = run_obligation(spec, protocol, params, interp)
        if fp is not None:
            seen[fp] = res
        out.append(res)
    return out


def _task(args: tuple[str, Protocol, Params, Interpretation | None]) -> list[ObligationResult]:
    with fast_minmax():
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
    with fast_minmax():
        if jobs > 1 and len(ids) > 1:
            for rs in _parallel(ids, protocol, params, interpretation, jobs):
                result.results.extend(rs)
        else:
            for oid in ids:
                result.results.extend(obligation_results(oid, protocol, params, interpretation))
    result.meta["seconds"] = round(time.perf_counter() - t0, 3)
    return result
