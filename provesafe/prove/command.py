"""``provesafe prove``: decide the paper's claims (exit 1 if any is refuted)."""

from __future__ import annotations

import argparse
from typing import Any

from ..cliutil import add_common, emit, load_common, positive_int
from ..errors import UnknownName, did_you_mean
from ..verdict import EngineResult


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("prove", help="decide every claim of the paper exactly (proved / refuted / unknown)",
                              description="Decide the proof obligations of the paper for a protocol and parameter "
                                          "set, with exact counterexamples replayed in rational arithmetic.")
    add_common(p, fmt=("text", "json", "md"))
    p.add_argument("--obligation", metavar="ID", action="append", default=None,
                   help="decide only this obligation (repeatable); default: all")
    p.add_argument("--symbolic", action="store_true",
                   help="decide every obligation for ALL admissible parameters (proved / counterexample family / "
                        "holds exactly when a condition holds / unknown); --write-proofs then writes "
                        "proofs/<protocol>/symbolic/")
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
    symbolic = result.meta.get("mode") == "symbolic"
    lines = [f"prove: protocol {result.protocol}, params "
             f"{'symbolic (every admissible parameter set)' if symbolic else result.params['name']}"]
    for r in result.results:
        reading = ",".join(f"{k}={v}" for k, v in sorted(r.interpretation.items())) or "-"
        if symbolic:
            lines.append(f"  {r.evidence.get('outcome')!s:9s} {r.id:28s} {reading}")
            lines.append(f"           {r.reason[:300]}")
            continue
        cx = ""
        if r.counterexample:
            cx = f"  [margin {r.counterexample.get('margin')} at {r.counterexample.get('state')}]"
        lines.append(f"  {r.verdict.value:8s} {r.id:28s} {reading}{cx}")
        lines.append(f"           {r.reason[:240]}")
    c = result.counts()
    lines.append(f"{c['proved']} proved, {c['refuted']} refuted, {c['unknown']} unknown")
    if symbolic:
        o = result.meta.get("outcomes", {})
        lines.append("outcomes per reading: " + ", ".join(f"{v} {k}" for k, v in sorted(o.items()))
                     + f"; obligations decided for every reading: {result.meta.get('decided_obligations')} of "
                       f"{result.meta.get('obligations')}; with no unknown reading: "
                       f"{result.meta.get('not_unknown_obligations')}")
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
    if args.symbolic:
        from .parametric.run import run_prove_symbolic
        common.params = common.params[:1]  # the parameters are symbols: one run whatever --params says
    for params in common.params:
        if args.symbolic:
            if args.obligation:
                from .obligations import SPECS
                for oid in args.obligation:
                    if oid not in SPECS:
                        raise UnknownName(f"{oid!r} is not an obligation", field="--obligation", value=oid,
                                          hint=did_you_mean(oid, list(SPECS)))
            result = run_prove_symbolic(common.protocol, args.obligation, common.interpretation, jobs=jobs)
        else:
            result = run_prove(common.protocol, params, common.interpretation, obligations=args.obligation,
                               symbolic=False, jobs=jobs)
        if args.write_proofs and args.symbolic:
            from .parametric.evidence import write as write_symbolic
            write_symbolic(result, args.write_proofs)
        elif args.write_proofs:
            write_proofs(result, args.write_proofs)
        if common.fmt == "md":
            ids: dict[str, list[Any]] = {}
            for r in result.results:
                ids.setdefault(r.id, []).append(r)
            if args.symbolic:
                from .parametric.evidence import obligation_markdown as symbolic_markdown
                emit("text", None, "\n".join(symbolic_markdown(i, rs, result) for i, rs in ids.items()))
            else:
                emit("text", None, "\n".join(obligation_markdown(i, rs, result) for i, rs in ids.items()))
        else:
            emit(common.fmt, payload(result), text(result))
        code = max(code, result.exit_code())
    return code
