"""``provesafe certify``: decide the claims over boxes of states per parameter set; ``--check`` a certificate.

Exit codes: 0 nothing refuted (certificate valid with --check); 1 something refuted (a certified
cell fails with --check); 2 bad input (a malformed certificate); 3 undecided where --strict asks
for a decision.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from ..cliutil import add_common, emit, load_common, positive_int, progress
from ..errors import EXIT_OK, EXIT_REFUTED, UsageError
from ..params import Params
from ..protocol import Protocol
from ..verdict import EngineResult, write_json_atomic
from .margins import CLAIMS, RULE_KEYS
from .run import DEFAULT_CELLS, DEFAULT_DEPTH, certify


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("certify", help="certify the claims over boxes of states (interval cells)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    add_common(p, grid=True)
    p.add_argument("--claim", action="append", choices=CLAIMS, help="a claim to certify (repeatable; default: all)")
    p.add_argument("--rule", action="append", choices=RULE_KEYS, help="a rule-table row (repeatable; default: all)")
    p.add_argument("--cells", default=str(DEFAULT_CELLS), metavar="N",
                   help=f"root cells per speed axis (default {DEFAULT_CELLS})")
    p.add_argument("--depth", default=str(DEFAULT_DEPTH), metavar="D",
                   help=f"adaptive split levels per cell (default {DEFAULT_DEPTH})")
    p.add_argument("--budget", metavar="SECONDS", default=None,
                   help="wall-clock seconds per problem; cells not decided by then are unknown (not deterministic)")
    p.add_argument("--out", metavar="DIR", help="write OUT/<params>.json and OUT/<params>.certificate.json")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", metavar="N", help="local worker processes (default 1)")
    group.add_argument("--scheduler", metavar="ADDR", help="a dask.distributed scheduler address")
    p.add_argument("--resume", action="store_true", help="skip parameter sets whose result is in --out")
    p.add_argument("--no-crosscheck", action="store_true", help="skip the cvxpy/Clarabel cross-check")
    p.add_argument("--figures", action="store_true", help="write heatmaps and the grid summary to --out")
    p.add_argument("--check", metavar="FILE", help="re-verify a certificate in exact arithmetic and exit")
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> int:
    from .certificate import check_file

    res = check_file(args.check)
    text = (f"certificate {args.check}: {'VALID' if res.valid else 'INVALID'} ({res.problems} problems, "
            f"{res.cells} cells, {res.certified_checked} certified cells re-bounded exactly, {res.seconds:.1f} s)")
    if res.failures:
        text += "\n" + "\n".join(f"  - {f}" for f in res.failures[:20])
    emit(args.format, res.to_dict(), text)
    return EXIT_OK if res.valid else EXIT_REFUTED


def _task(job: tuple[Protocol, Params, Any, dict[str, Any]]) -> dict[str, Any]:
    protocol, params, interp, kw = job
    res = certify(protocol, params, interp, keep_cells=True, **kw)
    from .certificate import certificate

    cert = certificate(res, protocol.origin)
    res.meta.pop("_outcomes", None)
    return {"result": res.to_dict(), "certificate": cert}


def _text(d: dict[str, Any]) -> str:
    lines = [f"certify {d['protocol']} / params {d['params']['name']} ({d['meta']['problems']} obligations, "
             f"{d['meta']['distinct_problems']} distinct problems, {d['meta']['seconds']:.1f} s): {d['counts']}"]
    for o in d["obligations"]:
        lines.append(f"  {o['verdict']:9s} {o['id']}")
        lines.append(f"            {o['reason']}")
        dis = o["evidence"].get("solver_disagreements") or []
        if dis:
            lines.append(f"            solver disagreements: {len(dis)} (e.g. {dis[0]})")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    if args.check:
        return _check(args)
    common = load_common(args)
    cells = positive_int("--cells", args.cells, maximum=4096)
    depth = positive_int("--depth", args.depth, maximum=40) if args.depth != "0" else 0
    workers = positive_int("--workers", args.workers, maximum=256) if args.workers else 1
    if (args.resume or args.figures) and not args.out:
        raise UsageError("needs --out DIR", field="--resume/--figures", hint="e.g. --out results/certify")
    out = Path(args.out) if args.out else None
    budget = float(positive_int("--budget", args.budget, maximum=10**6)) if args.budget else None
    kw: dict[str, Any] = {"claims": args.claim, "rule_keys": args.rule, "cells": cells, "depth": depth,
                          "crosscheck": not args.no_crosscheck, "budget_s": budget}
    todo, done = [], []
    for params in common.params:
        path = out / f"{params.name}.json" if out else None
        if args.resume and path is not None and path.exists():
            try:
                prev = json.loads(path.read_text(encoding="utf-8"))
                if prev.get("protocol_hash") == common.protocol.hash() and prev.get("meta", {}).get("cells") == cells:
                    done.append(prev)
                    continue
            except (OSError, json.JSONDecodeError):
                pass
        todo.append(params)
    from ..parallel import executor

    results = list(done)
    jobs = [(common.protocol, p, common.interpretation, dict(kw)) for p in todo]
    with executor(workers if len(jobs) > 1 else 1, args.scheduler) as mapper:
        if len(jobs) > 1:
            outputs = mapper(_task, jobs)
            for job, o in zip(jobs, outputs, strict=True):
                _save(out, job[1], o)
                results.append(o["result"])
        else:
            for job in progress(jobs, "certify", total=len(jobs)):
                job[3]["mapper"] = mapper if (workers > 1 or args.scheduler) else None
                o = _task(job)
                _save(out, job[1], o)
                results.append(o["result"])
    if args.figures and out is not None:
        from .figures import grid_summary, heatmaps

        for params in common.params:
            cert_path = out / f"{params.name}.certificate.json"
            if cert_path.exists():
                heatmaps(json.loads(cert_path.read_text(encoding="utf-8")), out / "figures")
        grid_summary(results, out / "figures" / "grid-summary.png")
    payload: dict[str, Any] = results[0] if len(results) == 1 else {"results": results}
    emit(common.fmt, payload, "\n\n".join(_text(r) for r in results))
    refuted = any(o["verdict"] == "refuted" for r in results for o in r["obligations"])
    return EXIT_REFUTED if refuted else EXIT_OK


def _save(out: Path | None, params: Params, o: dict[str, Any]) -> None:
    if out is None:
        return
    write_json_atomic(out / f"{params.name}.certificate.json", o["certificate"])
    write_json_atomic(out / f"{params.name}.json", o["result"])


__all__ = ["EngineResult", "register", "run"]
