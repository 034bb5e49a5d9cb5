"""The machine-readable verdict table of a report (``verdicts.json``, schema ``provesafe.verdicts/1``).

The schema is documented in docs/formats.md#verdicts. It holds nothing that varies between two runs
with the same inputs (no times, no absolute paths), so two runs can be compared file to file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..verdict import EngineResult, ObligationResult
from .properties import kind_of, property_of

SCHEMA = "provesafe.verdicts/1"

#: obligation id prefix -> the paper's claim it belongs to (for the plain-English summary)
GROUPS = (
    ("d0.", "The remark after eq. (6) (D0_s independent of velocity)"),
    ("thm1.", "Theorem 1 (IVs only, MPC (5) with D0_s)"),
    ("thm2.", "Theorem 2 (IVs and HVs in one lane, D1_s)"),
    ("hv.", "The rule for HVs in single-lane traffic"),
    ("platoon.", "The intra-platoon spacing bound of Section II.C"),
    ("thm3.", "Theorem 3 (multi-lane following)"),
    ("lemma2.", "Lemma 2 (lane-change time bound)"),
    ("lanechange.", "Lemma 1 / Theorem 4 (lane-change protocol)"),
    ("fig4.", "Section IV simulation start (Fig. 4)"),
    ("fig5.", "Section IV simulation start (Fig. 5)"),
    ("braking-feasible", "Certified over boxes: maximal braking feasible for MPC (5)"),

    ("prediction-sound", "Certified over boxes: the leader prediction bounds the leader"),
    ("recursive-feasibility", "Certified over boxes: one-step invariance of the initial condition"),
    ("hunt.multi-lane.", "Counterexample hunting through the simulator, multi-lane worlds"),
    ("hunt.", "Counterexample hunting through the simulator, single lane"),
)


@dataclass
class Row:
    """One line of the verdict table."""

    engine: str
    id: str
    claim: str
    interpretation: dict[str, str]
    verdict: str
    reason: str
    evidence: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    assumptions: list[str] = field(default_factory=list)
    """What a ``proved`` verdict takes for granted (ids of ``prove.obligations.ASSUMPTIONS``)."""

    @property
    def reading(self) -> str:
        items = [f"{k}={v}" for k, v in sorted(self.interpretation.items())]
        return ", ".join(items) or "(no ambiguity)"

    def key(self) -> tuple[str, str, str]:
        return (self.engine, self.id, self.reading)

    def to_dict(self) -> dict[str, Any]:
        prop = property_of(self.id)
        wit = self.extra.get("witness")
        return {"engine": self.engine, "id": self.id, "claim": self.claim, "interpretation": self.interpretation,
                "verdict": self.verdict, "reason": self.reason, "evidence": self.evidence,
                "property": prop[0] if prop else None, "kind": kind_of(self.id), "assumptions": self.assumptions,
                "counterexample": wit.to_dict() if wit is not None else None}


def rows_from(result: EngineResult, evidence: dict[int, str] | None = None) -> list[Row]:
    """Rows of one engine result; *evidence* maps result index -> relative evidence path.

    An id that carries its reading in brackets (``claim/rule[a=x,...]``) is shown without it: the
    reading has its own column.
    """
    from ..prove.obligations import SPECS

    out = []
    for i, r in enumerate(result.results):
        oid = r.id.split("[", 1)[0]
        spec = SPECS.get(oid) if result.engine == "prove" else None
        out.append(Row(result.engine, oid, r.claim, dict(r.interpretation), r.verdict.value,
                       _short(r.reason), (evidence or {}).get(i, ""), {"result": r},
                       list(spec.assumptions) if spec else []))
    return out


def _short(text: str, limit: int = 400) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def group_of(obligation_id: str) -> str:
    for prefix, title in GROUPS:
        if obligation_id.startswith(prefix):
            return title
    return "Other claims"


def summary_sentences(rows: list[Row]) -> list[str]:
    """Plain-English lines: per claim of the paper, under which readings it holds or is refuted."""
    by_group: dict[str, list[Row]] = {}
    for r in rows:
        by_group.setdefault(group_of(r.id), []).append(r)
    order = [t for _, t in GROUPS] + ["Other claims"]
    refuted_ids = {r.id for r in rows if r.verdict == "refuted"}
    lines = []
    for title in order:
        grp = by_group.get(title)
        if not grp:
            continue
        refuted = sorted({r.id for r in grp if r.verdict == "refuted"})
        unknown = sorted({r.id for r in grp if r.verdict == "unknown"})
        held = [r for r in grp if r.verdict in ("proved", "certified")]
        if refuted:
            shown = "; ".join(refuted[:4]) + (f"; and {len(refuted) - 4} more" if len(refuted) > 4 else "")
            n_pairs = sum(1 for r in grp if r.verdict == "refuted")
            line = f"{title}: REFUTED ({n_pairs} claim/reading pair(s)): {shown}"
            ids = sorted({r.id for r in grp})
            holds = [i for i in ids if all(r.verdict in ("proved", "certified") for r in grp if r.id == i)]
            line += (f"; holds on every reading: {', '.join(holds)}" + _caveat(grp, holds, refuted_ids) + "."
                     if holds else ".")
        elif unknown and not held:
            line = f"{title}: undecided ({', '.join(unknown[:4])})."
        else:
            line = f"{title}: holds on every reading checked ({len(held)} proved/certified)"
            line += _caveat(grp, sorted({r.id for r in held}), refuted_ids)
            line += f", {len(unknown)} undecided." if unknown else "."
        lines.append(line)
    return lines


def _caveat(grp: list[Row], ids: list[str], refuted_ids: set[str]) -> str:
    """' (only if <assumption>, which this report refutes)' for held obligations resting on a refuted assumption."""
    from ..prove.obligations import ASSUMPTIONS

    notes = []
    for aid in sorted({a for r in grp if r.id in ids for a in r.assumptions}):
        a = ASSUMPTIONS.get(aid)
        if a is None:
            continue
        ref = sorted(i for i in refuted_ids if any(i == c or i.startswith(c + "/") for c in a.checked_by))
        if ref:
            notes.append(f"only if {a.text}, which this report refutes ({', '.join(ref[:3])})")
    return f" ({'; '.join(notes)})" if notes else ""


def verdicts_document(*, protocol: dict[str, Any], params: dict[str, Any], rows: list[Row],
                      settings: dict[str, Any], versions: dict[str, str],
                      findings: dict[str, Any] | None = None) -> dict[str, Any]:
    """The whole ``verdicts.json`` content (deterministic for the same inputs)."""
    ordered = sorted(rows, key=Row.key)
    counts: dict[str, int] = {}
    for r in ordered:
        counts[r.verdict] = counts.get(r.verdict, 0) + 1
    return {
        "schema": SCHEMA,
        "provesafe": versions.get("provesafe", ""),
        "protocol": protocol,
        "params": params,
        "settings": settings,
        "counts": dict(sorted(counts.items())),
        "summary": summary_sentences(ordered),
        **(findings or {}),
        "verdicts": [r.to_dict() for r in ordered],
    }


def obligation_result(row: Row) -> ObligationResult | None:
    res = row.extra.get("result")
    return res if isinstance(res, ObligationResult) else None
