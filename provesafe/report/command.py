"""CLI: ``provesafe report`` and ``provesafe audit``."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from ..cliutil import add_common, emit, load_common, positive_int
from ..errors import EXIT_OK, EXIT_REFUTED, UsageError
from .build import build_report, default_out_dir
from .settings import STAGES, Settings


def _settings(args: argparse.Namespace) -> Settings:
    stages = tuple(s.strip() for s in args.stages.split(",")) if args.stages else STAGES
    for s in stages:
        if s not in STAGES:
            raise UsageError(
                f"{s!r} is not a stage", field="--stages", value=args.stages, hint=f"Stages: {', '.join(STAGES)}."
            )
    return Settings(
        seed=args.seed,
        hunt_examples=positive_int("--hunt-budget", args.hunt_budget, maximum=10**6),
        certify_cells=positive_int("--cells", args.cells, maximum=4096),
        short_scenarios=args.scenarios == "short",
        stages=stages,
        workers=positive_int("--workers", args.workers, maximum=64),
        known_dir=_known_dir(args.known),
    )


def _known_dir(value: str | None) -> str | None:
    """--known: a folder of stored counterexamples to replay first; default ./counterexamples if it exists."""
    if value is None:
        return "counterexamples" if Path("counterexamples").is_dir() else None
    if value == "none":
        return None
    if not Path(value).is_dir():
        raise UsageError(f"--known {value!r} is not a folder", field="--known", value=value,
                         hint="Give a counterexample folder (<protocol>/<property>/*.json), or 'none'.")
    return value


def run_report(args: argparse.Namespace) -> int:
    common = load_common(args)
    settings = _settings(args)
    results = []
    for params in common.params:
        out = (
            Path(args.out)
            if args.out and len(common.params) == 1
            else (
                Path(args.out) / f"{common.protocol.id}-{params.name}"
                if args.out
                else default_out_dir(common.protocol, params)
            )
        )
        res = build_report(
            common.protocol, params, out_dir=out, interpretation=common.interpretation, settings=settings
        )
        results.append(res)
    payload: dict[str, Any] = {
        "reports": [
            {
                "out": str(r.out_dir),
                "counts": r.counts,
                "summary": r.summary,
                "seconds": {k: round(v, 2) for k, v in r.seconds.items()},
            }
            for r in results
        ]
    }
    text = []
    for r in results:
        text.append(f"report written to {r.out_dir}/index.html")
        text += [f"  - {line}" for line in r.summary]
        text.append("  verdicts: " + ", ".join(f"{n} {k}" for k, n in r.counts.items()))
    if args.update_readme:
        update_readme(Path(args.update_readme), results[0])
    emit(common.fmt, payload, "\n".join(text))
    return EXIT_REFUTED if any(r.refuted for r in results) else EXIT_OK


START, END = "<!-- summary:start -->", "<!-- summary:end -->"


def update_readme(path: Path, result: Any) -> None:
    """Replace the block between the summary markers of *path* by the report's summary and counts."""
    from ..verdict import write_atomic

    text = path.read_text(encoding="utf-8")
    if START not in text or END not in text:
        raise UsageError(
            "has no summary markers",
            field="--update-readme",
            value=str(path),
            hint=f"Add the lines {START} and {END} where the summary belongs.",
        )
    rel = result.out_dir.as_posix()
    lines = [
        START,
        f"From the committed report [`{rel}/`]({rel}/report.md) (open `{rel}/index.html` for the full page):",
        "",
    ]
    from .findings import readme_lines

    lines += [*readme_lines(result.document), "", "The paper's statements:", ""]
    lines += [f"- {line}" for line in result.summary]
    lines += ["", "| verdict | rows |", "|---|---|"] + [f"| {k} | {n} |" for k, n in result.counts.items()]
    lines.append(END)
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    write_atomic(path, head + "\n".join(lines) + tail)


def run_audit(args: argparse.Namespace) -> int:
    from ..catalog import get_protocol
    from .audit import audit

    args.variant = args.VARIANT
    common = load_common(args)
    baseline = get_protocol(args.against)
    settings = _settings(args)
    code = EXIT_OK
    lines = []
    payload = []
    for params in common.params:
        out = (
            Path(args.out)
            if args.out
            else Path("reports") / f"audit-{common.protocol.id}-vs-{baseline.id}-{params.name}"
        )
        if len(common.params) > 1:
            out = out / params.name
        res = audit(
            common.protocol, baseline, params, out_dir=out, interpretation=common.interpretation, settings=settings
        )
        code = max(code, res.exit_code)  # 1 only for a safety regression (report/audit.py)
        lines.append(
            f"audit written to {out}/audit.md: {res.summary_line()}"
            + (f"; SAFETY REGRESSION: {', '.join(sorted({c.id for c in res.regressions}))}" if res.worse else "")
            + f"; throughput {res.throughput}"
        )
        payload.append(
            {
                "out": str(out),
                "changes": [c.to_dict() for c in res.changes],
                "new_refutations": [c.to_dict() for c in res.new_refutations],
                "safety_regressions": [c.to_dict() for c in res.regressions],
                "throughput": res.throughput,
            }
        )
    emit(common.fmt, {"audits": payload}, "\n".join(lines))
    return code


def _budget_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", metavar="DIR", help="output folder (default reports/<protocol>-<params>/)")
    p.add_argument(
        "--hunt-budget",
        default="60",
        metavar="N",
        help="hunting budget in examples per property (deterministic; default 60)",
    )
    p.add_argument("--cells", default="24", metavar="N", help="certification cells per axis (default 24)")
    p.add_argument("--seed", type=int, default=0, help="seed of every random choice (default 0)")
    p.add_argument("--stages", default=None, help=f"comma-separated subset of {','.join(STAGES)}")
    p.add_argument("--scenarios", choices=("full", "short"), default="full",
                   help="Fig. 4 / Fig. 5 as in the paper (full, default: 11 IV shares x 12 vehicles x 10 s) or "
                   "shortened (short: 3 shares x 4 vehicles x 4 s)")
    p.add_argument("--known", metavar="DIR", default=None,
                   help="stored counterexamples the hunt replays first (default: ./counterexamples if it exists; "
                   "'none': no replay of stored files)")
    p.add_argument("--update-readme", metavar="FILE", default=None, help=argparse.SUPPRESS)
    p.add_argument("--workers", default="2", metavar="N", help="processes running the stages side by side (default 2)")


def register(sub: Any) -> None:
    p = sub.add_parser("report", help="the full verification report (no arguments: the paper's protocol and params)")
    add_common(p, grid=True)
    _budget_args(p)
    p.set_defaults(func=run_report)
    a = sub.add_parser("audit", help="audit a protocol variant against a baseline (default: the paper's lmk)")
    a.add_argument("VARIANT", help="a variant TOML file or shipped variant name")
    a.add_argument("--against", default="lmk", help="the baseline protocol (default lmk)")
    a.add_argument("--params", metavar="P", help="params file or shipped name (default paper)")
    a.add_argument("--grid", metavar="G", help="grid file")
    a.add_argument("--interpretation", default=None)
    a.add_argument("--format", choices=("text", "json"), default="text")
    _budget_args(a)
    a.set_defaults(func=run_audit)
