"""Deciding one part of an obligation: the exact decision (memoised on the claim) and the replay of its
counterexample; dimensional analysis of claims. Used by the engine and by the dedicated decisions
(``special``, ``fallback``, ``lane``), below both so that none imports the engine.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from ..claims import Claim
from ..dims import dimension
from ..errors import DimensionError
from ..params import Params, fstr
from ..vocabulary import SPEED, SYMBOLS
from . import memo
from .decide import GAP, Decision, decide, evaluate_claim, gap_for
from .memo import claim_key
from .obligations import Part

DIMS = {**{n: d for n, (d, _) in SYMBOLS.items()}, "u": SPEED, "w": SPEED}


_DIMS: dict[tuple[Any, str], str | None] = {}


def _dimension_problem(expr: Any, label: str) -> str | None:
    """The dimensional problem of *expr* (None: consistent), remembered by content (the expression and its
    label; the symbols' dimensions ``DIMS`` are fixed)."""
    key = (expr, label)
    if key not in _DIMS:
        if len(_DIMS) > 20000:
            _DIMS.clear()
        try:
            dimension(expr, field=label, dims=DIMS)
            _DIMS[key] = None
        except DimensionError as exc:
            _DIMS[key] = f"{label}: {exc.message}"
    return _DIMS[key]


def dims_ok(claims: list[Claim]) -> tuple[bool, list[str]]:
    """Dimensional analysis of every constraint and margin (all must be consistent; margins lengths)."""
    problems = []
    for c in claims:
        for expr, label in [*((b.expr, b.label) for b in c.constraints), *((m, lab) for lab, m in c.margins.items())]:
            got = _dimension_problem(expr, label)
            if got is not None:
                problems.append(got)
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
