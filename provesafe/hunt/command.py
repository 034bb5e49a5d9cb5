"""``provesafe hunt`` and ``provesafe replay``.

hunt: exit 1 if a NEW violation is found (a confirmed counterexample not stored before), 0 otherwise
(nothing found, or only stored ones reproduce), 2 on bad input. replay: exit 1 if any file's
recorded violation still reproduces exactly as recorded, 0 if none does, 2 if a file is malformed, outside the
model or the theorems' hypotheses, or replays a different violation (MISMATCH).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from ..cliutil import add_common, emit, load_common, positive_int
from ..errors import EXIT_BAD_INPUT, EXIT_OK, EXIT_REFUTED, ProvesafeError, UsageError
from ..sim.api import PROPERTIES
from .terms import KINDS


def register(sub: Any) -> None:
    p = sub.add_parser("hunt", help="search for counterexamples with Hypothesis (shrunk, exactly replayed)",
                       description="Hypothesis-driven adversarial search for violations of the monitored "
                                   "properties. Deterministic for a given --seed and --max-examples; --budget "
                                   "adds a wall-clock cap (then not deterministic). Finding nothing is not "
                                   "evidence of safety: the output says how much was searched. Exit 1 if a new "
                                   "violation is found.")
    add_common(p, grid=True)
    p.add_argument("--property", action="append", metavar="NAME", choices=PROPERTIES,
                   help=f"property to hunt (repeatable; default: all single-lane ones). One of {', '.join(PROPERTIES)}")
    p.add_argument("--kind", action="append", metavar="KIND", choices=KINDS,
                   help=f"scenario kind (repeatable; default: the single-lane ones; multi-lane: ml-*). "
                        f"One of {', '.join(KINDS)}")
    p.add_argument("--max-examples", metavar="N", default="200",
                   help="generated scenarios per property: the deterministic budget (default: 200)")
    p.add_argument("--budget", metavar="SECONDS", default=None,
                   help="wall-clock cap for the whole hunt [s] (results then depend on machine speed)")
    p.add_argument("--seed", metavar="S", default="0", help="Hypothesis seed (default: 0)")
    p.add_argument("--out", metavar="DIR", default="counterexamples",
                   help="directory of counterexample files: stored ones are replayed first, new ones are "
                        "written here (default: counterexamples)")
    p.add_argument("--no-write", action="store_true", help="do not write counterexample files")
    p.add_argument("--scheduler", metavar="ADDR", default=None,
                   help="hunt the properties side by side on this dask.distributed scheduler (tcp://host:8786), one "
                        "task per property: the same results as the local run (the default) for the same --seed and "
                        "--max-examples; counterexample files are written by this process")
    p.set_defaults(func=run_hunt)

    r = sub.add_parser("replay", help="re-run counterexample files in exact arithmetic",
                       description="Replay counterexample files (or directories of them) in exact rational "
                                   "arithmetic (multi-lane: a turning vehicle's pose as rigorous interval "
                                   "enclosures) and report whether each recorded violation still reproduces, the "
                                   "recorded and the replayed violation side by side. Exit 1 if any reproduces "
                                   "exactly as recorded, 0 if none does, 2 if a file is malformed, outside the model "
                                   "or the theorems' hypotheses, or its replayed violation differs from the recorded "
                                   "one (MISMATCH).")
    r.add_argument("files", nargs="+", metavar="FILE", help="counterexample JSON files or directories")
    r.add_argument("--plot", nargs="?", const="", default=None, metavar="DIR",
                   help="write the trace figure (PNG) beside each file, or into DIR")
    r.add_argument("--format", choices=("text", "json"), default="text")
    r.set_defaults(func=run_replay)


def _seed(text: str) -> int:
    try:
        s = int(text)
    except (TypeError, ValueError):
        raise UsageError("must be a whole number", field="--seed", value=text) from None
    if not 0 <= s < 2**63:
        raise UsageError("must be from 0 to 2**63 - 1", field="--seed", value=text)
    return s


def _budget(text: str | None) -> float | None:
    if text is None:
        return None
    try:
        b = float(text)
    except ValueError:
        raise UsageError("must be a number of seconds", field="--budget", value=text) from None
    if not math.isfinite(b) or b <= 0:
        raise UsageError("must be a positive number of seconds", field="--budget", value=text)
    return b


def run_hunt(args: argparse.Namespace) -> int:
    from ..safeio import writable_dir
    from .hunter import hunt

    common = load_common(args)
    max_examples = positive_int("--max-examples", args.max_examples, maximum=10**7)
    if args.out and not args.no_write:  # checked before the search: a found counterexample must not be lost
        writable_dir(args.out, field="--out")
    result = hunt(common.protocol, common.params, common.interpretation, properties=args.property,
                  max_examples=max_examples, budget_s=_budget(args.budget), seed=_seed(args.seed),
                  out_dir=args.out, scenario_kinds=args.kind, write=not args.no_write, scheduler=args.scheduler)
    text = result.text()
    if common.interpretation is None:
        text += "\n(interpretation: the default reading of every ambiguity; use --interpretation to hunt another)"
    emit(common.fmt, result.to_dict(), text)
    return EXIT_REFUTED if result.new_violations else EXIT_OK


def run_replay(args: argparse.Namespace) -> int:
    from ..safeio import writable_dir
    from .counterexample import iter_files, load_counterexample, replay, side_by_side, write_plot

    paths: list[Path] = []
    for f in args.files:
        p = Path(f)
        if p.is_dir():
            found = [q for q in iter_files(p)]
            if not found:
                raise UsageError("the directory holds no counterexample files (*.json)", field="FILE", value=f)
            paths.extend(found)
        else:
            paths.append(p)
    if args.plot:  # checked before any replay: a wrong folder must not cost the replays
        writable_dir(args.plot, field="--plot")
    rows: list[dict[str, Any]] = []
    lines: list[str] = []
    malformed = reproduced = mismatched = 0
    for path in paths:
        try:
            cx = load_counterexample(path)
            rr = replay(cx, source=str(path))
        except ProvesafeError as exc:
            malformed += 1
            rows.append({"file": str(path), "status": "malformed", "error": exc.paragraph()})
            lines.append(f"{path}: MALFORMED: {exc.paragraph()}")
            continue
        if not rr.hypotheses:
            status, word = "invalid", "INVALID"
            malformed += 1
        elif rr.reproduces and not rr.mismatch:
            status, word = "reproduces", "REPRODUCES"
        elif rr.reproduces or rr.protocol_matches:  # same protocol, other outcome: the file's record is wrong
            status, word = "mismatch", "MISMATCH"
            mismatched += 1
        else:  # the protocol definition changed since the file was written
            status, word = "does-not-reproduce", "DOES NOT REPRODUCE"
        reproduced += status == "reproduces"
        row: dict[str, Any] = {"file": str(path), "status": status, "property": cx.property, **rr.to_dict()}
        if args.plot is not None and rr.trace is not None:
            target = path.with_suffix(".png") if args.plot == "" else Path(args.plot) / (path.stem + ".png")
            try:
                write_plot(rr.trace, target, title=f"{cx.protocol_id}: {cx.property} (replay)")
                row["plot"] = str(target)
            except OSError as exc:
                row["plot_error"] = f"{target}: {exc.strerror or exc.__class__.__name__}"
        rows.append(row)
        text = f"{path}: {cx.property}: {word}: {rr.message}\n  {side_by_side(rr)}"
        if rr.mismatch and rr.hypotheses and status == "mismatch":
            text += "\n  differs: " + "; ".join(rr.mismatch)
        if "plot" in row:
            text += f"\n  plot: {row['plot']}"
        if "plot_error" in row:
            text += f"\n  plot NOT written: {row['plot_error']}"
        lines.append(text)
    lines.append(f"{len(paths)} file(s): {reproduced} reproduce, {mismatched} mismatch, "
                 f"{len(paths) - reproduced - mismatched - malformed} do not reproduce, {malformed} malformed or "
                 "invalid")
    emit(args.format, {"files": rows, "reproduced": reproduced, "mismatched": mismatched, "malformed": malformed},
         "\n".join(lines))
    if malformed or mismatched:
        return EXIT_BAD_INPUT
    return EXIT_REFUTED if reproduced else EXIT_OK
