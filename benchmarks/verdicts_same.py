"""Check that two `provesafe prove` result files give the same verdicts (speed work must not change them).

Compares, per (obligation id, reading), the verdict and the counterexample's state and margin; prints every
difference and exits 1 if there is one. The files are ``provesafe prove --format json`` output or a
``proofs/<protocol>/<params>/results.json``.

Run: python benchmarks/verdicts_same.py BEFORE.json AFTER.json
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any


def _key(ob: dict[str, Any]) -> tuple[str, str]:
    return ob["id"], json.dumps(ob.get("interpretation") or {}, sort_keys=True)


def _summary(ob: dict[str, Any]) -> tuple[Any, ...]:
    cx = ob.get("counterexample") or {}
    return ob["verdict"], json.dumps(cx.get("state"), sort_keys=True), cx.get("margin")


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__)
        return 2
    a, b = ({_key(o): _summary(o) for o in json.loads(Path(p).read_text())["obligations"]} for p in argv)
    diffs = [f"{k[0]} {k[1]}: {a.get(k)} -> {b.get(k)}" for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
    for d in diffs:
        print(d)
    print(f"{len(a)} / {len(b)} results; {len(diffs)} differences")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
