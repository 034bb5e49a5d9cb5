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
    if args.stages is None:
        stages = STAGES
    else:
        stages = tuple(s.strip() for s in args.stages.split(","))
        if not any(stages):
            raise UsageError("names no stage (an empty list would silently run none or all)", field="--stages",
                             value=args.stages, hint=f"Give a comma-separated subset of {', '.join(STAGES)}, or "
                             "leave --stages out for all of them.")
        for s in stages:
            if s not in STAGES:
                raise UsageError(f"{s!r} is not a stage", field="--stages", value=args.stages,
                                 hint=f"Stages: {', '.join(STAGES)}.")
        if len(set(stages)) != len(stages):
            raise UsageError("names a stage twice", field="--stages", value=args.stages,
                             hint="Give each stage once.")
    if args.known not in (None, "none") and "hunt" not in stages:
        raise UsageError("is given but the hunt stage does not run (only the hunt replays stored "
                         "counterexamples)", field="--known", value=args.known,
                         hint="Add hunt to --stages, or leave --known out.")
    obligations = tuple(args.obligation or ())
    if obligations:
        from ..prove.obligations import SPECS

        for ob in obligations:
            if ob not in SPECS:
                raise UsageError(f"{ob!r} is not an obligation", field="--obligation", value=ob,
                                 hint="`provesafe list` shows the obligation ids.")
        if len(set(obligations)) != len(obligations):
            raise UsageError("names an obligation twice", field="--obligation", value=",".join(obligations),
                             hint="Give each obligation once.")
        if "prove" not in stages:
            raise UsageError("is given but the prove stage does not run", field="--obligation",
                             value=",".join(obligations), hint="Add prove to --stages, or leave --obligation out.")
    return Settings(
        seed=args.seed,
        hunt_examples=positive_int("--hunt-budget", args.hunt_budget, maximum=10**6),
        certify_cells=positive_int("--cells", args.cells, maximum=4096),
        short_scenarios=args.scenarios == "short",
        stages=stages,
        workers=positive_int("--workers", args.workers, maximum=64),
        known_dir=_known_dir(args.known),
        obligations=obligations,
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


def _report_out(args: argparse.Namespace, protocol: Any, params: Any, many: bool) -> Path:
    if args.out and not many:
        return Path(args.out)
    if args.out:
        return Path(args.out) / f"{protocol.id}-{params.name}"
    return default_out_dir(protocol, params)


def run_report(args: argparse.Namespace) -> int:
    from ..safeio import require_component
    from .build import REPORT_KIND, check_out_dir

    if not args.grid:
        for flag, given in (("--resume", args.resume), ("--scheduler", args.scheduler)):
            if given:
                raise UsageError("applies to a grid report only", field=flag, value=str(given),
                                 hint="Use it with --grid G.")
    common = load_common(args)
    settings = _settings(args)
    if args.grid:
        return _run_grid(args, common, settings)
    many = len(common.params) > 1
    if args.update_readme and many:
        raise UsageError("takes the summary of one report, but --grid makes several", field="--update-readme",
                         value=args.update_readme, hint="Use --params for the README's report.")
    if args.update_readme:
        _check_readme(Path(args.update_readme))
    require_component(common.protocol.id, what="the protocol id", field="--variant")
    outs = []
    for params in common.params:  # every output folder is checked before any work starts
        require_component(params.name, what="the params name", field="--params/--grid")
        out = _report_out(args, common.protocol, params, many)
        check_out_dir(out, REPORT_KIND, force=args.force)
        outs.append(out)
    if len(set(outs)) != len(outs):
        raise UsageError("two parameter sets would write the same report folder", field="--grid", value=args.grid)
    results = []
    for params, out in zip(common.params, outs, strict=True):
        res = build_report(
            common.protocol, params, out_dir=out, interpretation=common.interpretation, settings=settings,
            force=args.force,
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


def _run_grid(args: argparse.Namespace, common: Any, settings: Settings) -> int:
    """``report --grid``: a report folder per set, then the index (report/grid/)."""
    from .grid.plan import make_plan
    from .grid.run import run_grid

    if args.update_readme:
        raise UsageError("takes the summary of one report, but --grid makes several", field="--update-readme",
                         value=args.update_readme, hint="Use --params for the README's report.")
    plan = make_plan(common.protocol, common.params, out=Path(args.out) if args.out else None,
                     interpretation=common.interpretation, settings=settings, force=args.force, grid=args.grid)
    res = run_grid(plan, workers=settings.workers, scheduler=args.scheduler, resume=args.resume, force=args.force)
    payload = {"out": str(plan.out), "index": res.index,
               "sets": [o.to_dict() | {"resumed": o.resumed} for o in res.outcomes]}
    lines = [f"grid report written to {plan.out}/index.html ({plan.out}/index.md, index.json): "
             f"{len(res.outcomes)} sets, {sum(o.resumed for o in res.outcomes)} kept from an earlier run"]
    for row in res.index["sets"]:
        held = [p for p, st in row["properties"].items() if st == "holds"]
        refuted = [p for p, st in row["properties"].items() if st == "refuted"]
        lines.append(f"  {row['name']} ({', '.join(f'{k}={v}' for k, v in row['values'].items())}): "
                     f"holds: {', '.join(held) or '-'}; REFUTED: {', '.join(refuted) or '-'}")
    emit(common.fmt, payload, "\n".join(lines))
    return EXIT_REFUTED if res.refuted else EXIT_OK


def _check_readme(path: Path) -> None:
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"cannot be read ({exc.__class__.__name__})", field="--update-readme",
                         value=str(path)) from None
    if START not in text or END not in text:
        raise UsageError("has no summary markers", field="--update-readme", value=str(path),
                         hint=f"Add the lines {START} and {END} where the summary belongs.")


START, END = "<!-- summary:start -->", "<!-- summary:end -->"


def update_readme(path: Path, result: Any) -> None:
    """Replace the block between the summary markers of *path* by the report's summary and counts."""
    from ..verdict import write_atomic

    _check_readme(path)
    text = path.read_text(encoding="utf-8")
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
    from ..safeio import require_component
    from .audit import audit
    from .build import AUDIT_KIND, check_out_dir

    args.variant = args.VARIANT
    common = load_common(args)
    baseline = get_protocol(args.against)
    from ..domain import check_domain

    for params in common.params:
        check_domain(baseline, params)
    settings = _settings(args)
    if args.update_readme:
        raise UsageError("applies to provesafe report only", field="--update-readme", value=args.update_readme)
    code = EXIT_OK
    lines = []
    payload = []
    outs = []
    for proto in (common.protocol, baseline):
        require_component(proto.id, what="the protocol id", field="VARIANT/--against")
    for params in common.params:  # every output folder is checked before any work starts
        require_component(params.name, what="the params name", field="--params/--grid")
        out = (
            Path(args.out)
            if args.out
            else Path("reports") / f"audit-{common.protocol.id}-vs-{baseline.id}-{params.name}"
        )
        if len(common.params) > 1:
            out = out / params.name
        check_out_dir(out, AUDIT_KIND, force=args.force)
        outs.append(out)
    for params, out in zip(common.params, outs, strict=True):
        res = audit(
            common.protocol, baseline, params, out_dir=out, interpretation=common.interpretation, settings=settings,
            force=args.force,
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
    p.add_argument("--obligation", metavar="ID", action="append", default=None,
                   help="the prove stage decides only this obligation (repeatable; default: all)")
    p.add_argument("--scenarios", choices=("full", "short"), default="full",
                   help="Fig. 4 / Fig. 5 as in the paper (full, default: 11 IV shares x 12 vehicles x 10 s) or "
                   "shortened (short: 3 shares x 4 vehicles x 4 s)")
    p.add_argument("--known", metavar="DIR", default=None,
                   help="stored counterexamples the hunt replays first (default: ./counterexamples if it exists; "
                   "'none': no replay of stored files)")
    p.add_argument("--update-readme", metavar="FILE", default=None, help=argparse.SUPPRESS)
    p.add_argument("--workers", default="2", metavar="N",
                   help="processes running the stages side by side (default 2); with --grid: parameter sets "
                        "reported side by side, each set's stages one after another")
    p.add_argument("--force", action="store_true",
                   help="replace a non-empty --out folder that is not a previous report/audit (a file is never "
                        "replaced)")


def register(sub: Any) -> None:
    p = sub.add_parser("report", help="the full verification report (no arguments: the paper's protocol and params)")
    add_common(p, grid=True)
    _budget_args(p)
    p.add_argument("--resume", action="store_true",
                   help="with --grid: keep the sets an earlier run into --out finished with the same params values, "
                        "protocol, readings, stages and budgets (anything else is reported again)")
    p.add_argument("--scheduler", metavar="ADDR", default=None,
                   help="with --grid: report the sets on this dask.distributed scheduler (tcp://host:8786) instead "
                        "of --workers local processes; the workers must see --out")
    p.set_defaults(func=run_report)
    a = sub.add_parser("audit", help="audit a protocol variant against a baseline (default: the paper's lmk)")
    a.add_argument("VARIANT", help="a variant TOML file or shipped variant name")
    a.add_argument("--against", default="lmk", help="the baseline protocol (default lmk)")
    which = a.add_mutually_exclusive_group()
    which.add_argument("--params", metavar="P", help="params file or shipped name (default paper)")
    which.add_argument("--grid", metavar="G", help="grid file")
    a.add_argument("--interpretation", default=None)
    a.add_argument("--format", choices=("text", "json"), default="text")
    _budget_args(a)
    a.set_defaults(func=run_audit)
