"""``provesafe prove``: decide the paper's claims (exit 1 if any is refuted)."""

from __future__ import annotations

import argparse
from typing import Any

from ..cliutil import add_common, emit, load_common, positive_int
from ..verdict import EngineResult


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("prove", help="decide every claim of the paper exactly (proved / refuted / unknown)",
                              description="Decide the proof obligations of the paper for a protocol and parameter "
                                          "set, with exact counterexamples replayed in rational arithmetic.")
    add_common(p, fmt=("text", "json", "md"))
    p.add_argument("--obligation", metavar="ID", action="append", default=None,
                   help="decide only this obligation (repeatable); default: all")
    p.add_argument("--symbolic", action="store_true", help="parameters as signed symbols (decide for all values)")
    p.add_argument("--workers", metavar="N", default="1",
                   help="worker processes deciding obligations in parallel (default 1; the output is the same)")
    p.add_argument("--write-proofs", metavar="DIR", nargs="?", const="proofs", default=None,
                   help="write proofs/<protocol>/<params>/*.md and results.json (default DIR: proofs)")
    p.set_defaults(func=run)


def payload(result: EngineResult) -> dict[str, Any]:
    """The JSON of the issue: protocol, params, obligations [{id, claim, interpretation, verdict, ...}]."""
    d = result.to_dict()
    keep = ("id", "claim", "interpretation", "verdict", "reason", "evidence", "counterexample", "dims_ok", "seconds")
    return {"protocol": d["protocol"], "protocol_hash": d["protocol_hash"], "params": d["params"],
            "counts": d["counts"], "meta": d["meta"],
            "obligations": [{k: o[k] for k in keep} for o in d["obligations"]]}


def text(result: EngineResult) -> str:
    lines = [f"prove: protocol {result.protocol}, params {result.params['name']}"]
    for r in result.results:
        reading = ",".join(f"{k}={v}" for k, v in sorted(r.interpretation.items())) or "-"
        cx = ""
        if r.counterexample:
            cx = f"  [margin {r.counterexample.get('margin')} at {r.counterexample.get('state')}]"
        lines.append(f"  {r.verdict.value:8s} {r.id:28s} {reading}{cx}")
        lines.append(f"           {r.reason[:240]}")
    c = result.counts()
    lines.append(f"{c['proved']} proved, {c['refuted']} refuted, {c['unknown']} unknown")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from . import run_prove, write_proofs
    from .proofs import obligation_markdown

    common = load_common(args)
    jobs = positive_int("--workers", args.workers, maximum=64)
    if args.write_proofs:  # checked before any work: a wrong folder must not cost the proofs
        from ..safeio import require_component, writable_dir

        writable_dir(args.write_proofs, field="--write-proofs")
        require_component(common.protocol.id, what="the protocol id", field="--variant")
        for params in common.params:
            require_component(params.name, what="the params name", field="--params")
    code = 0
    for params in common.params:
        result = run_prove(common.protocol, params, common.interpretation, obligations=args.obligation,
                           symbolic=args.symbolic, jobs=jobs)
        if args.write_proofs:
            write_proofs(result, args.write_proofs)
        if common.fmt == "md":
            ids: dict[str, list[Any]] = {}
            for r in result.results:
                ids.setdefault(r.id, []).append(r)
            emit("text", None, "\n".join(obligation_markdown(i, rs, result) for i, rs in ids.items()))
        else:
            emit(common.fmt, payload(result), text(result))
        code = max(code, result.exit_code())
    return code
