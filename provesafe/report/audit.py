"""``provesafe audit``: a variant beside its baseline, with the same parameters, seeds and budgets."""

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


@dataclass
class Change:
    engine: str
    id: str
    reading: str
    baseline: str
    variant: str

    def to_dict(self) -> dict[str, str]:
        return {
            "engine": self.engine,
            "id": self.id,
            "reading": self.reading,
            "baseline": self.baseline,
            "variant": self.variant,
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
    def worse(self) -> bool:
        """The variant is refuted or falsified somewhere the baseline was not."""
        return bool(self.new_refutations)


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


def compare(
    base: ReportResult, var: ReportResult
) -> tuple[list[Change], list[Change], dict[str, dict[str, float | None]]]:
    bi, vi = _index(base.rows), _index(var.rows)
    changes, new_ref = [], []
    for key in sorted(set(bi) | set(vi)):
        b, v = bi.get(key), vi.get(key)
        bv, vv = (b.verdict if b else "absent"), (v.verdict if v else "absent")
        if bv != vv:
            ch = Change(key[0], key[1], key[2], bv, vv)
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
            "certified_volume": volume,
            "throughput": throughput,
            "worse": result.worse,
        },
    )
    write_atomic(out / "audit.md", render(result, variant, baseline))
    return result


def render(result: AuditResult, variant: Protocol, baseline: Protocol) -> str:
    lines = [f"# provesafe audit: {variant.id} against {baseline.id}", ""]
    if result.worse:
        lines.append(
            f"**The variant is refuted where the baseline is not** ({len(result.new_refutations)} "
            "obligation/reading pairs)."
        )
    else:
        lines.append("The variant is refuted nowhere the baseline is not.")
    lines += [
        "",
        "Full reports: [baseline](baseline/index.html), [variant](variant/index.html).",
        "",
        "## Verdicts that changed",
        "",
    ]
    if result.changes:
        lines += ["| engine | obligation | reading | baseline | variant |", "|---|---|---|---|---|"]
        lines += [f"| {c.engine} | `{c.id}` | {c.reading} | {c.baseline} | **{c.variant}** |" for c in result.changes]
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
