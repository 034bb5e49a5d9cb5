"""``provesafe certify``: decide the claims over boxes of states per parameter set; ``--check`` a certificate.

Exit codes: 0 nothing refuted (certificate valid with --check); 1 something refuted (a certified
cell fails with --check); 2 bad input (a malformed certificate); 3 undecided where --strict asks
for a decision.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from ..cliutil import add_common, emit, load_common, positive_int, progress
from ..errors import EXIT_OK, EXIT_REFUTED, UsageError
from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..verdict import EngineResult, write_json_atomic
from .margins import CLAIMS, RULE_KEYS
from .run import DEFAULT_CELLS, DEFAULT_DEPTH, DEFAULT_TOTAL_BUDGET_S, DEFAULT_WORKERS, CertifyInterrupted, certify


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
    p.add_argument("--total-budget", metavar="SECONDS", default=None,
                   help=f"wall-clock seconds for all problems of a parameter set, shared among the problems still "
                        f"to do (each worker process spends about this long; default {DEFAULT_TOTAL_BUDGET_S:g}, so "
                        "that the defaults finish in under 2 minutes; 0: no total budget, every problem runs to its "
                        "depth; not deterministic)")
    p.add_argument("--out", metavar="DIR", help="write OUT/<params>.json and OUT/<params>.certificate.json")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--workers", metavar="N", help=f"local worker processes (default {DEFAULT_WORKERS}, at most "
                       "the machine's cores; 1: in this process)")
    group.add_argument("--scheduler", metavar="ADDR", help="a dask.distributed scheduler address")
    p.add_argument("--resume", action="store_true",
                   help="skip parameter sets whose result in --out was computed with the same params values, "
                        "protocol, readings, claims, rules and budgets (anything else is recomputed)")
    p.add_argument("--force", action="store_true",
                   help="replace files in --out that certify did not write")
    p.add_argument("--no-crosscheck", action="store_true", help="skip the cvxpy/Clarabel cross-check")
    p.add_argument("--figures", action="store_true", help="write heatmaps and the grid summary to --out")
    p.add_argument("--check", metavar="FILE",
                   help="re-verify a certificate in exact arithmetic and exit; --claim/--rule/--interpretation/"
                        "--params/--variant then say what it must cover (default: every claim and rule row, the "
                        "readings the file names)")
    p.set_defaults(func=run)


CHECK_CONFLICTS = ("grid", "out", "resume", "figures", "workers", "scheduler", "budget", "total_budget", "force")


def _check(args: argparse.Namespace) -> int:
    from ..catalog import get_protocol
    from ..params import load_params
    from .certificate import FROM_FILE, check_file

    given = [f"--{k.replace('_', '-')}" for k in CHECK_CONFLICTS if getattr(args, k, None)]
    given += [f"--{k}" for k in ("cells", "depth") if getattr(args, k) != _DEFAULTS[k]]
    if args.no_crosscheck:
        given.append("--no-crosscheck")
    if given:
        raise UsageError(f"cannot be combined with {', '.join(given)}: --check re-verifies a certificate and "
                         "computes nothing", field="--check", value=args.check,
                         hint="With --check, only --claim, --rule, --interpretation, --params and --variant "
                              "(what the certificate must cover) and --format apply.")
    interp: Any = FROM_FILE
    if args.interpretation:
        interp = Interpretation.parse(args.interpretation)
    res = check_file(args.check, claims=args.claim, rule_keys=args.rule, interpretation=interp,
                     params=load_params(args.params) if args.params else None,
                     protocol=get_protocol(args.variant) if args.variant else None)
    sc = res.scope
    counts: dict[str, int] = {}
    for v in res.verdicts.values():
        counts[v] = counts.get(v, 0) + 1
    covers = (f"protocol {sc.get('protocol', {}).get('id')} (hash {sc.get('protocol', {}).get('hash')}), params "
              f"{(sc.get('params') or {}).get('name')}, claims {', '.join(sc.get('claims', []))}, rule rows "
              f"{', '.join(sc.get('rule_keys', []))}, readings "
              + ("every reading" if sc.get("interpretation") is None else
                 (",".join(f"{k}={v}" for k, v in sc["interpretation"].items()) or "default"))
              + (", box " + ", ".join(f"{n} in [{a}, {b}]" for n, (a, b) in sc["box"].items()) if sc.get("box")
                 else ", the whole domain"))
    text = (f"certificate {args.check}: {'VALID' if res.valid else 'INVALID'} ({res.problems} problems, "
            f"{res.cells} cells: {res.certified_checked} certified cells re-bounded exactly, {res.vacuous_checked} "
            f"vacuous cells shown empty, {res.refuted_replayed} refuted cells replayed, {res.unknown_screened} "
            f"unknown cells screened; {res.seconds:.1f} s)\n  covers: {covers}")
    if res.valid:
        text += "\n  verdicts (from the re-checked cells): " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
    if res.failures:
        text += "\n" + "\n".join(f"  - {f}" for f in res.failures[:20])
        if len(res.failures) > 20:
            text += f"\n  ... and {len(res.failures) - 20} more"
    emit(args.format, res.to_dict(), text)
    return EXIT_OK if res.valid else EXIT_REFUTED


_DEFAULTS = {"cells": str(DEFAULT_CELLS), "depth": str(DEFAULT_DEPTH)}


def _task(job: tuple[Protocol, Params, Any, dict[str, Any]]) -> dict[str, Any]:
    protocol, params, interp, kw = job
    res = certify(protocol, params, interp, keep_cells=True, **kw)
    return _finish(res, protocol)


def _finish(res: EngineResult, protocol: Protocol, *, with_certificate: bool = True) -> dict[str, Any]:
    """The result document and (unless not asked for: nothing will be written) the certificate."""
    from .certificate import certificate

    cert = certificate(res, protocol.origin) if with_certificate else None
    res.meta.pop("_outcomes", None)
    return {"result": res.to_dict(), "certificate": cert}


def resume_key(protocol: Protocol, params: Params, interp: Interpretation | None, kw: dict[str, Any]) -> str:
    """A hash of everything that determines a stored result: the params values, the protocol definition,
    the readings, the claims and rule rows, the cells, depth and time budget, the cross-check and the
    provesafe version. ``--resume`` reuses a stored result only when its key is this one."""
    from .. import __version__

    doc = {"params": params.to_dict(), "protocol": protocol.hash(),
           "interpretation": None if interp is None else interp.to_dict(),
           "claims": sorted(kw.get("claims") or []), "rule_keys": sorted(kw.get("rule_keys") or []),
           "cells": kw.get("cells"), "depth": kw.get("depth"), "budget_s": kw.get("budget_s"),
           "total_budget_s": kw.get("total_budget_s"),
           "crosscheck": kw.get("crosscheck"), "provesafe": __version__}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:32]


def _stored(out: Path, params: Params, key: str) -> tuple[dict[str, Any] | None, str]:
    """The stored result of *params* in *out* if both its files carry *key* (else None and why not)."""
    from ..safeio import load_json

    res_path, cert_path = out / f"{params.name}.json", out / f"{params.name}.certificate.json"
    if not res_path.exists():
        return None, "no stored result"

    def fail(msg: str) -> UsageError:
        return UsageError(msg)

    try:
        prev = load_json(res_path, fail, max_bytes=200_000_000)
        cert = load_json(cert_path, fail, max_bytes=500_000_000) if cert_path.exists() else None
    except UsageError as exc:
        return None, f"the stored files cannot be read ({exc.message})"
    if not isinstance(prev, dict) or not isinstance(prev.get("meta"), dict) or prev["meta"].get("resume_key") != key:
        return None, "it was computed with other parameter values, protocol, readings, claims, rules or budgets"
    if not isinstance(cert, dict) or cert.get("resume_key") != key:
        return None, "its certificate is missing or belongs to another run"
    return prev, ""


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


def _owned(path: Path, kind: str) -> bool:
    """*path* is a file certify wrote (a result or a certificate), so it may be replaced."""
    from ..safeio import load_json

    try:
        doc = load_json(path, lambda m: UsageError(m), max_bytes=500_000_000)
    except UsageError:
        return False
    if not isinstance(doc, dict):
        return False
    return doc.get("engine") == "certify" if kind == "result" else doc.get("format") == "provesafe-certificate"


def run(args: argparse.Namespace) -> int:
    if args.check:
        return _check(args)
    from ..safeio import writable_dir

    common = load_common(args)
    cells = positive_int("--cells", args.cells, maximum=4096)
    depth = positive_int("--depth", args.depth, maximum=40) if args.depth != "0" else 0
    workers = positive_int("--workers", args.workers, maximum=256) if args.workers else \
        max(1, min(DEFAULT_WORKERS, os.cpu_count() or 1))
    if (args.resume or args.figures or args.force) and not args.out:
        raise UsageError("needs --out DIR", field="--resume/--figures/--force", hint="e.g. --out results/certify")
    out = writable_dir(args.out, field="--out") if args.out else None
    budget = float(positive_int("--budget", args.budget, maximum=10**6)) if args.budget else None
    total: float | None = DEFAULT_TOTAL_BUDGET_S
    if args.total_budget is not None:
        total = float(positive_int("--total-budget", args.total_budget, maximum=10**7)) \
            if args.total_budget != "0" else None
    kw: dict[str, Any] = {"claims": args.claim, "rule_keys": args.rule, "cells": cells, "depth": depth,
                          "crosscheck": not args.no_crosscheck, "budget_s": budget, "total_budget_s": total}
    names = [p.name for p in common.params]
    if len(set(names)) != len(names):
        raise UsageError("two parameter sets have the same name; their files would overwrite each other",
                         field="--grid", value=args.grid)
    todo, done = [], []
    keys = {p.name: resume_key(common.protocol, p, common.interpretation, kw) for p in common.params}
    for params in common.params:
        if out is not None:
            for path, kind in ((out / f"{params.name}.json", "result"),
                               (out / f"{params.name}.certificate.json", "certificate")):
                if path.exists() and not args.force and not _owned(path, kind):
                    raise UsageError(f"{str(path)!r} exists and is not a certify {kind}: it would be overwritten",
                                     field="--out", value=str(out),
                                     hint="Choose another --out folder, or pass --force to replace it.")
        if args.resume and out is not None:
            prev, why = _stored(out, params, keys[params.name])
            if prev is not None:
                done.append(prev)
                continue
            if why != "no stored result":
                sys.stderr.write(f"provesafe: certify --resume: recomputing {params.name}: {why}\n")
        todo.append(params)
    from ..parallel import as_completed, executor

    results = list(done)
    jobs = [(common.protocol, p, common.interpretation, dict(kw)) for p in todo]
    if len(jobs) > 1:  # one task per parameter set, each written as soon as it is finished
        for i, o in progress(as_completed(_task, jobs, workers, args.scheduler), "certify", total=len(jobs)):
            _save(out, jobs[i][1], o, keys[jobs[i][1].name])
            results.append(o["result"])
    else:
        with executor(workers if args.scheduler else None, args.scheduler) as mapper:  # local: certify(workers=)
            for job in jobs:
                job[3]["mapper"] = mapper if args.scheduler else None
                job[3]["workers"] = workers
                try:
                    with problem_progress() as show:
                        o = _finish(certify(job[0], job[1], job[2], keep_cells=out is not None, progress=show,
                                            **job[3]),
                                    job[0], with_certificate=out is not None)
                except CertifyInterrupted as exc:  # partial results on stdout, nothing written, exit 130
                    d = exc.partial.to_dict()
                    emit(common.fmt, d, "INTERRUPTED: partial results (problems not reached are unknown; nothing "
                                        "was written)\n" + _text(d))
                    raise
                _save(out, job[1], o, keys[job[1].name])
                results.append(o["result"])
    order = {n: i for i, n in enumerate(names)}
    results.sort(key=lambda r: order.get(str((r.get("params") or {}).get("name")), len(order)))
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


@contextlib.contextmanager
def problem_progress() -> Iterator[Callable[[int, int, str, int, int], None] | None]:
    """A progress display on a terminal (stderr): per problem, cells decided and to go; None when not a
    terminal (nothing is shown)."""
    if not sys.stderr.isatty():
        yield None
        return
    from rich.progress import Progress

    with Progress(transient=True) as bar:
        task = bar.add_task("certify", total=None)

        def show(i: int, n: int, pid: str, done: int, to_go: int) -> None:
            bar.update(task, description=f"certify problem {i + 1}/{n} {pid}: {done} cells decided, {to_go} to go",
                       total=n, completed=i)

        yield show


def _save(out: Path | None, params: Params, o: dict[str, Any], key: str) -> None:
    """Write the certificate, then the result (each atomically): a result file exists only with its
    certificate, and both carry the resume key."""
    if out is None:
        return
    o["certificate"]["resume_key"] = key
    o["result"].setdefault("meta", {})["resume_key"] = key
    write_json_atomic(out / f"{params.name}.certificate.json", o["certificate"])
    write_json_atomic(out / f"{params.name}.json", o["result"])


__all__ = ["EngineResult", "register", "run"]
