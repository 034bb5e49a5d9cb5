"""``provesafe audit``: a variant beside its baseline, with the same parameters, seeds and budgets.

Every verdict that changed is classified by its consequence (``findings.property_of``):

* **safety regression**: a row about a physical property (collision, min-gap, MPC feasibility, rule
  realisability, lane-change safety) is refuted by a physical counterexample in the variant where the
  baseline was not refuted (the only kind that makes ``provesafe audit`` exit 1);
* **safety improvement**: such a row was refuted in the baseline and is not in the variant;
* **proof step**: a lemma or statement of the paper's argument changed (e.g. d_s >= D0_s no longer holds for
  a more conservative D0_s): the variant may need another proof, no physical property got worse;
* **coverage**: a row appears or disappears (other readings matter), or a physical property moves between
  decided and undecided.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..verdict import write_atomic, write_json_atomic
from .build import AUDIT_SCHEMA as SCHEMA
from .build import ReportResult, build_report
from .settings import Settings
from .verdicts import Row

KINDS = ("safety regression", "safety improvement", "proof step", "coverage")


@dataclass
class Change:
    engine: str
    id: str
    reading: str
    baseline: str
    variant: str
    kind: str = "proof step"
    note: str = ""

    def to_dict(self) -> dict[str, str]:
        return {
            "engine": self.engine,
            "id": self.id,
            "reading": self.reading,
            "baseline": self.baseline,
            "variant": self.variant,
            "kind": self.kind,
            "note": self.note,
        }


@dataclass
class AuditResult:
    out_dir: Path
    baseline: ReportResult
    variant: ReportResult
    changes: list[Change] = field(default_factory=list)
    new_refutations: list[Change] = field(default_factory=list)
    volume: dict[str, dict[str, float | None]] = field(default_factory=dict)
    throughput: dict[str, Any] = field(default_factory=dict)

    @property
    def regressions(self) -> list[Change]:
        """The safety regressions (module docstring)."""
        return [c for c in self.changes if c.kind == "safety regression"]

    @property
    def worse(self) -> bool:
        """A physical property that held (was not refuted) in the baseline fails in the variant."""
        return bool(self.regressions)

    @property
    def exit_code(self) -> int:
        """1 (EXIT_REFUTED) for a safety regression, else 0: proof-step and coverage changes do not fail an audit."""
        from ..errors import EXIT_OK, EXIT_REFUTED

        return EXIT_REFUTED if self.worse else EXIT_OK

    def by_kind(self) -> dict[str, int]:
        return {k: sum(1 for c in self.changes if c.kind == k) for k in KINDS}

    def summary_line(self) -> str:
        counts = ", ".join(f"{n} {k}{'s' if n != 1 else ''}" for k, n in self.by_kind().items())
        return f"{len(self.changes)} verdict(s) changed: {counts}"


def _index(rows: list[Row]) -> dict[tuple[str, str, str], Row]:
    return {r.key(): r for r in rows}


def _certified_fraction(row: Row) -> float | None:
    res = row.extra.get("result")
    ev = getattr(res, "evidence", None) or {}
    for key in ("certified_volume", "certified_fraction", "volume_certified"):
        if key in ev:
            try:
                return float(ev[key])
            except (TypeError, ValueError):
                return None
    return None


def classify(b: Row | None, v: Row | None, baseline_refuted: set[tuple[str, str]]) -> tuple[str, str]:
    """(kind, note) of one changed row (module docstring); *baseline_refuted*: (engine, id) refuted anywhere."""
    from .findings import property_of

    row = v or b
    assert row is not None
    prop = property_of(row.id)
    if prop is None:
        return "proof step", ""
    bv, vv = (b.verdict if b else "absent"), (v.verdict if v else "absent")
    if vv == "refuted" and bv != "refuted":
        wit = v.extra.get("witness") if v is not None else None  # set by the report's analysis
        if getattr(wit, "physical", None) is False:
            return "coverage", f"{prop[0]}: refuted only at a non-physical state"
        if bv == "absent" and (row.engine, row.id) in baseline_refuted:
            return "coverage", f"{prop[0]}: a new reading, refuted in the baseline on other readings"
        return "safety regression", f"{prop[0]} held in the baseline, fails in the variant"
    if bv == "refuted" and vv != "refuted":
        if vv == "absent":
            return "coverage", f"{prop[0]}: this reading no longer applies"
        return "safety improvement", f"{prop[0]} refuted in the baseline, {vv} in the variant"
    return "coverage", f"{prop[0]}: {bv} -> {vv}"


def compare(
    base: ReportResult, var: ReportResult
) -> tuple[list[Change], list[Change], dict[str, dict[str, float | None]]]:
    bi, vi = _index(base.rows), _index(var.rows)
    changes, new_ref = [], []
    baseline_refuted = {(r.engine, r.id) for r in base.rows if r.verdict == "refuted"}
    for key in sorted(set(bi) | set(vi)):
        b, v = bi.get(key), vi.get(key)
        bv, vv = (b.verdict if b else "absent"), (v.verdict if v else "absent")
        if bv != vv:
            kind, note = classify(b, v, baseline_refuted)
            ch = Change(key[0], key[1], key[2], bv, vv, kind, note)
            changes.append(ch)
            if vv == "refuted":
                new_ref.append(ch)
    volume: dict[str, dict[str, float | None]] = {}
    for key in sorted(set(bi) | set(vi)):
        if key[0] != "certify":
            continue
        b, v = bi.get(key), vi.get(key)
        volume[f"{key[1]} [{key[2]}]"] = {
            "baseline": _certified_fraction(b) if b else None,
            "variant": _certified_fraction(v) if v else None,
        }
    return changes, new_ref, volume


def audit(
    variant: Protocol,
    baseline: Protocol,
    params: Params,
    *,
    out_dir: str | Path,
    interpretation: Interpretation | None = None,
    settings: Settings | None = None,
    force: bool = False,
) -> AuditResult:
    """Run the same engines on both protocols and write a side-by-side report into *out_dir* (atomically: the
    folder appears complete or not at all; a non-empty folder that is not a previous audit needs *force*)."""
    from .build import AUDIT_KIND, check_out_dir, interruptible

    settings = settings or Settings()
    out = Path(out_dir)
    check_out_dir(out, AUDIT_KIND, force=force)
    with interruptible():
        return _audit(variant, baseline, params, out, interpretation, settings)


def _audit(variant: Protocol, baseline: Protocol, params: Params, out: Path, interpretation: Interpretation | None,
           settings: Settings) -> AuditResult:
    """Build the audit in a temporary sibling of *out* and move it into place when complete (atomic)."""
    import shutil

    from .build import _swap_into_place, temporary_sibling

    tmp = temporary_sibling(out)
    try:
        result = _audit_into(variant, baseline, params, tmp, interpretation, settings)
        _swap_into_place(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    result.out_dir = out
    result.baseline.out_dir = out / "baseline"
    result.variant.out_dir = out / "variant"
    return result


def _audit_into(variant: Protocol, baseline: Protocol, params: Params, out: Path,
                interpretation: Interpretation | None, settings: Settings) -> AuditResult:
    from . import stages

    base = build_report(baseline, params, out_dir=out / "baseline", interpretation=interpretation, settings=settings)
    var = build_report(variant, params, out_dir=out / "variant", interpretation=interpretation, settings=settings)
    changes, new_ref, volume = compare(base, var)
    throughput = {
        "baseline": stages.fig4_throughput(base.out_dir),
        "variant": stages.fig4_throughput(var.out_dir),
    }
    result = AuditResult(out, base, var, changes, new_ref, volume, throughput)
    write_json_atomic(
        out / "audit.json",
        {
            "schema": SCHEMA,
            "variant": {"id": variant.id, "hash": variant.hash(), "extends": variant.extends},
            "baseline": {"id": baseline.id, "hash": baseline.hash()},
            "params": params.to_dict(),
            "settings": settings.to_dict(),
            "changes": [c.to_dict() for c in changes],
            "new_refutations": [c.to_dict() for c in new_ref],
            "safety_regressions": [c.to_dict() for c in result.regressions],
            "changes_by_kind": result.by_kind(),
            "certified_volume": volume,
            "throughput": throughput,
            "worse": result.worse,
        },
    )
    write_atomic(out / "audit.md", render(result, variant, baseline))
    return result


def render(result: AuditResult, variant: Protocol, baseline: Protocol) -> str:
    lines = [f"# provesafe audit: {variant.id} against {baseline.id}", ""]
    regs = result.regressions
    if regs:
        props = sorted({c.note.split(" held", 1)[0] for c in regs})
        lines.append(f"**SAFETY REGRESSION**: {len(regs)} row(s) about {', '.join(props)} are refuted in the variant "
                     "where the baseline was not (exit code 1).")
    else:
        lines.append("No safety regression: no physical property that held in the baseline fails in the variant "
                     "(exit code 0).")
    lines += ["", f"{result.summary_line()}.", "",
              "Kinds: *safety regression* (a physical property that held now fails: exit 1), *safety improvement*, "
              "*proof step* (a lemma or statement of the paper's argument changed; the variant may need another "
              "proof, no physical property got worse), *coverage* (a reading appears or disappears, or a row moves "
              "between decided and undecided).",
              "",
              "Full reports: [baseline](baseline/index.html), [variant](variant/index.html).",
              "",
              "## Verdicts that changed",
              ""]
    if result.changes:
        lines += ["| kind | engine | obligation | reading | baseline | variant | note |",
                  "|---|---|---|---|---|---|---|"]
        order = {k: i for i, k in enumerate(KINDS)}
        for c in sorted(result.changes, key=lambda c: (order[c.kind], c.engine, c.id, c.reading)):
            lines.append(f"| {c.kind} | {c.engine} | `{c.id}` | {c.reading} | {c.baseline} | **{c.variant}** | "
                         f"{c.note} |")
    else:
        lines.append("None.")
    lines += ["", "## Certified volume per claim", "", "| claim | baseline | variant |", "|---|---|---|"]
    for k, v in result.volume.items():

        def pct(x: float | None) -> str:
            return "n/a" if x is None else f"{100 * x:.2f} %"

        lines.append(f"| {k} | {pct(v['baseline'])} | {pct(v['variant'])} |")
    lines += ["", "## Throughput on the Fig. 4 scenario", ""]
    tb, tv = result.throughput.get("baseline") or [], result.throughput.get("variant") or []
    if tb and tv:
        lines += ["| IV share | baseline [veh/h] | variant [veh/h] | change |", "|---|---|---|---|"]
        for b, v in zip(tb, tv, strict=False):
            qb, qv = float(b["throughput"]), float(v["throughput"])
            lines.append(f"| {100 * float(b['share']):.0f} % | {qb:.0f} | {qv:.0f} | {100 * (qv - qb) / qb:+.2f} % |")
    else:
        lines.append("not available (the audit ran without the scenarios stage)")
    return "\n".join(lines) + "\n"
