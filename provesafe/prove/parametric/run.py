"""``provesafe prove --symbolic``: every obligation decided for all admissible parameters, per reading.

For each obligation and each reading of the ambiguities it depends on (the same readings as the
per-set run), the parts the obligation is built from (``prove.obligations``) are decided over the
parameter space (``decision.decide_on``) and combined by their roles: a cell is refuted where some
part with role ``all`` / ``refute`` is refuted (a replayed family), proved where every part with
role ``all`` / ``prove`` is proved (certificates), and unknown elsewhere. Parts with one margin per
horizon slot are decided for N = 1 and carried to every N by a horizon lemma (``horizon``).

Outcomes (``evidence["outcome"]``):
* ``proved``    - proved for every admissible parameter set and every horizon N >= 1;
* ``family``    - refuted for every admissible parameter set (families, one per cell);
* ``condition`` - holds exactly when the stated condition on the parameters holds: proved on the
  cells where it holds, refuted by replayed families on the others (both directions);
* ``partial``   - some cells decided, others not (a proved cell is a one-sided sufficient condition);
* ``unknown``   - nothing decided, with the reason.
The verdict is ``proved`` for ``proved``; ``refuted`` when some admissible parameter set refutes the
claim (``family``, ``condition``, and ``partial`` with a refuted cell); ``unknown`` otherwise.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from ...interpretations import Interpretation, readings
from ...params import Params, load_params
from ...protocol import Protocol
from ...verdict import ObligationResult, Verdict
from ..engine import build_parts, effective_deps
from ..obligations import Part, Spec
from .decision import Region, Settings, decide_on
from .every_n import decide_part_all_n, horizon_dependent, reference
from .polys import Cond
from .space import WHOLE, Cell


@dataclass
class ORegion:
    """A cell of an obligation's partition: its status and the region of every part decided on it."""

    cell: Cell
    status: str = "open"
    parts: dict[str, Region] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {"cell": self.cell.to_dict(), "status": self.status,
                "parts": {k: r.to_dict() for k, r in self.parts.items()}}


def _order(parts: list[Part]) -> list[Part]:
    rank = {"all": 0, "refute": 1, "prove": 2}
    return sorted(parts, key=lambda p: rank.get(p.role, 3))


def decide_obligation(spec: Spec, protocol: Protocol, interp: Interpretation, st: Settings,
                      cell: Cell = WHOLE) -> list[ORegion]:
    assert spec.build is not None
    parts = build_parts(spec, protocol, reference(1), interp)

    def build(p: Params) -> list[Part]:
        return build_parts(spec, protocol, p, interp)
    regions = [ORegion(cell)]
    for part in _order(parts):
        n_dep = horizon_dependent(spec, protocol, interp, part.name)
        new: list[ORegion] = []
        for reg in regions:
            if reg.status == "refuted":
                new.append(reg)
                continue
            sub = (decide_part_all_n(part, spec, protocol, interp, reg.cell, st) if n_dep
                   else decide_on(part, build, reg.cell, st))
            for r in sub:
                o = ORegion(r.cell, reg.status, {**reg.parts, part.name: r})
                if r.status == "refuted" and part.role in ("all", "refute"):
                    o.status = "refuted"
                new.append(o)
        regions = new
    for reg in regions:
        if reg.status == "refuted":
            continue
        need = [p for p in parts if p.role in ("all", "prove")]
        reg.status = "proved" if need and all(reg.parts[p.name].status == "proved" for p in need) else "unknown"
    return regions


def _key(c: Cond) -> tuple[Any, bool]:
    from .polys import NotPolynomial, polynomial, reduced
    try:
        p, _ = polynomial(c.expr)
        return reduced(p), c.strict
    except NotPolynomial:
        return c.expr, c.strict


def _neg_key(c: Cond) -> tuple[Any, bool]:
    return _key(c.negated())


def simplified(cells: list[Cell]) -> list[Cell]:
    """The same union of cells, shorter: a condition is dropped where its negation's cell is also in the union
    (absorption: (A and c) or (not c) = A or (not c)), or where the cell's other conditions imply it."""
    from . import conditions as CO
    cur = list(cells)
    changed = True
    while changed:
        changed = False
        for i, a in enumerate(cur):
            for c in a.conds:
                rest = [x for x in a.conds if x is not c]
                neg = _neg_key(c)
                for j, b in enumerate(cur):
                    if j == i or (b.dmin_zero and not a.dmin_zero) or b.horizon not in ("", a.horizon):
                        continue
                    bkeys = {_key(x) for x in b.conds}
                    if bkeys <= {_key(x) for x in rest} | {neg}:
                        cur[i] = Cell(tuple(rest), a.dmin_zero, a.horizon)
                        changed = True
                        break
                if changed:
                    break
                others = Cell(tuple(rest), a.dmin_zero, a.horizon)
                if CO.prove_on(c, others) is not None:
                    cur[i] = others
                    changed = True
                    break
            if changed:
                break
    out: list[Cell] = []
    for cl in cur:
        if cl not in out:
            out.append(cl)
    # drop a cell contained in another one (every condition of the other holds on it)
    keep = []
    for i, a in enumerate(out):
        inside = False
        for j, b in enumerate(out):
            if i == j or (b.dmin_zero and not a.dmin_zero) or b.horizon not in ("", a.horizon):
                continue
            if all(CO.prove_on(c, a) is not None for c in b.conds):
                mutual = all(CO.prove_on(c, b) is not None for c in a.conds) and a.dmin_zero == b.dmin_zero
                if not mutual or j < i:
                    inside = True
                    break
        if not inside:
            keep.append(a)
    return keep


def outcome(regions: list[ORegion]) -> tuple[str, Verdict, str]:
    st = [r.status for r in regions]
    if all(s == "proved" for s in st):
        return "proved", Verdict.PROVED, "proved for every admissible parameter set and every horizon N >= 1"
    if all(s == "refuted" for s in st):
        if len(regions) == 1 and regions[0].cell.is_whole():
            return "family", Verdict.REFUTED, "refuted for every admissible parameter set (one counterexample family)"
        cells = "; ".join(r.cell.label() for r in regions)
        return "family", Verdict.REFUTED, (f"refuted for every admissible parameter set ({len(regions)} counterexample "
                                           f"families, on the cells: {cells})")
    proved = [c.label() for c in simplified([r.cell for r in regions if r.status == "proved"])]
    refuted = [c.label() for c in simplified([r.cell for r in regions if r.status == "refuted"])]
    if all(s in ("proved", "refuted") for s in st):
        return "condition", Verdict.REFUTED, ("holds exactly when " + " or ".join(f"({c})" for c in proved)
                                              + "; refuted (replayed families) when "
                                              + " or ".join(f"({c})" for c in refuted))
    unknown = [r.cell.label() for r in regions if r.status == "unknown"]
    text = []
    if proved:
        text.append("holds when " + " or ".join(f"({c})" for c in proved) + " (a sufficient condition)")
    if refuted:
        text.append("refuted when " + " or ".join(f"({c})" for c in refuted))
    text.append("undecided when " + " or ".join(f"({c})" for c in unknown))
    if proved or refuted:
        return "partial", (Verdict.REFUTED if refuted else Verdict.UNKNOWN), "; ".join(text)
    reasons = "; ".join(sorted({p.reason for r in regions for p in r.parts.values() if p.status == "unknown"}))
    return "unknown", Verdict.UNKNOWN, f"not decided for all parameters: {reasons}"


def run_obligation(spec: Spec, protocol: Protocol, interp: Interpretation, st: Settings) -> ObligationResult:
    t0 = time.perf_counter()
    if spec.build is None:
        from . import special
        res = special.run(spec, protocol, interp, st)
        res.seconds = round(time.perf_counter() - t0, 3)
        return res
    regions = decide_obligation(spec, protocol, interp, st)
    kind, verdict, reason = outcome(regions)
    reason += assumed(spec, kind)
    ev = {"mode": "symbolic", "outcome": kind, "regions": [r.to_dict() for r in regions],
          "cells": [{"status": r.status, **r.cell.to_dict()} for r in regions]}
    cx = None
    fam = next((p.family for r in regions if r.status == "refuted" for p in r.parts.values() if p.family), None)
    if fam is not None:
        cx = {"family": fam.to_dict(), "replayed": all(x["violated"] for x in fam.replays)}
    return ObligationResult(spec.id, spec.claim, interp.to_dict(), verdict, reason, ev, cx, None, "prove",
                            round(time.perf_counter() - t0, 3))


def assumed(spec: Spec, kind: str) -> str:
    """What a (partly) proved outcome takes for granted (``prove.obligations.ASSUMPTIONS``), as a reason suffix."""
    from ..obligations import ASSUMPTIONS
    if not spec.assumptions or kind not in ("proved", "condition", "partial"):
        return ""
    texts = [ASSUMPTIONS[a].text if a in ASSUMPTIONS else a for a in spec.assumptions]
    return " (what holds assumes: " + "; ".join(texts) + ")"


def obligation_readings(spec: Spec, protocol: Protocol) -> list[Interpretation]:
    """The readings the per-set run decides (deps that change the claims at the paper's parameters)."""
    try:
        deps = effective_deps(spec, protocol, load_params("paper"))
    except Exception:
        deps = sorted(spec.deps)
    return readings(deps)


def run_symbolic(spec: Spec, protocol: Protocol, params: Params | None,
                 interpretation: Interpretation | None, st: Settings | None = None) -> list[ObligationResult]:
    """One result per reading of *spec* (only *interpretation*'s when given). *params* is not used: the
    parameters are symbols (kept in the signature of the per-set engine)."""
    st = st or Settings(include=(reference(1),))
    rs = obligation_readings(spec, protocol)
    if interpretation is not None:
        keys = {k for r in rs for k in r.choices}
        rs = [interpretation.restricted(keys)]
    return [run_obligation(spec, protocol, interp, st) for interp in rs]


def summary(results: list[ObligationResult]) -> dict[str, Any]:
    """Outcomes per reading; the obligations decided (proved / family / condition) for every reading; and those
    whose verdict is not unknown for any reading (a ``partial`` outcome with a refuted cell counts there: refuted
    for some parameters, the rest a labelled one-sided sufficient condition or undecided)."""
    outcomes: dict[str, int] = {}
    by_id: dict[str, list[str]] = {}
    for r in results:
        o = str(r.evidence.get("outcome", "unknown"))
        outcomes[o] = outcomes.get(o, 0) + 1
        by_id.setdefault(r.id, []).append(o)
    decided = sorted(i for i, os in by_id.items() if all(o in ("proved", "family", "condition") for o in os))
    verdicts: dict[str, list[str]] = {}
    for r in results:
        verdicts.setdefault(r.id, []).append(r.verdict.value)
    # not unknown for any reading: fully decided, or refuted somewhere with the rest a labelled sufficient condition
    settled = sorted(i for i, vs in verdicts.items() if "unknown" not in vs)
    return {"outcomes": outcomes, "obligations": len(by_id), "decided_obligations": len(decided),
            "decided": decided, "undecided": sorted(set(by_id) - set(decided)),
            "not_unknown_obligations": len(settled), "with_unknown_reading": sorted(set(by_id) - set(settled))}


def _task(args: tuple[str, Protocol, list[Interpretation], Settings]) -> list[ObligationResult]:
    from ..obligations import SPECS
    oid, protocol, interps, st = args
    return [run_obligation(SPECS[oid], protocol, interp, st) for interp in interps]


def run_prove_symbolic(protocol: Protocol, ids: list[str] | None = None, interpretation: Interpretation | None = None,
                       *, jobs: int = 1, st: Settings | None = None) -> Any:
    """``prove --symbolic``: an EngineResult with one result per (obligation, reading). With *jobs* > 1, worker
    processes decide whole obligations (the readings of one obligation share its caches), the results in the
    same order as with one worker."""
    from ...verdict import EngineResult
    from ..obligations import SPECS
    st = st or Settings(include=(reference(1),))
    ids = ids or list(SPECS)
    tasks = []
    for oid in ids:
        rs = obligation_readings(SPECS[oid], protocol)
        if interpretation is not None:
            keys = {k for r in rs for k in r.choices}
            rs = [interpretation.restricted(keys)]
        tasks.append((oid, protocol, rs, st))
    t0 = time.perf_counter()
    if jobs > 1 and len(tasks) > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        methods = multiprocessing.get_all_start_methods()
        ctx = multiprocessing.get_context("fork" if "fork" in methods else None)
        # the longest obligations first (more readings, Theorem 2 (ii)), so the workers finish together
        order = sorted(range(len(tasks)), key=lambda i: -(len(tasks[i][2]) + (40 if "d1" in tasks[i][0] else 0)))
        with ProcessPoolExecutor(max_workers=min(jobs, len(tasks)), mp_context=ctx) as pool:
            futures = {i: pool.submit(_task, tasks[i]) for i in order}
            done = [futures[i].result() for i in range(len(tasks))]
    else:
        done = [_task(t) for t in tasks]
    results = [r for rs in done for r in rs]
    res = EngineResult("prove", protocol.id, protocol.hash(), {"name": "symbolic"},
                       meta={"mode": "symbolic"})
    res.results.extend(results)
    res.meta.update(summary(results))
    res.meta["seconds"] = round(time.perf_counter() - t0, 3)
    return res
