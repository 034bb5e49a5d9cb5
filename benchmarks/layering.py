"""Benchmark (issue 12): the re-layered tree against the tree before it, side by side in one run.

The re-layering (claims package, ``Setting`` with content-keyed compiled forms, the ``mpc`` package, the split
simulator and hunter) must not make anything slower. This script runs the same tasks on two source trees, this
one and a baseline checkout (``git worktree add --detach ../base 1fa22c4``: the last commit before the
re-layering), each task in a fresh interpreter per tree, alternating the trees, ``--repeat`` times, and takes
the median of the task's CPU seconds (``time.process_time`` in the child, after the imports and one warm-up
call for the cached tasks: CPU time, so that other work on a shared machine disturbs it less than wall time).

Tasks (the public API both trees share):

* ``sim-2000``: a two-vehicle run of 2000 slots (leader braking, then holding) on the reference engine;
* ``fig4-short``: the shortened Fig. 4 sweep (``run_named("fig4", short=True)``);
* ``prove-invariance``: ``run_prove`` of ``thm1.invariance`` on every reading;
* ``hunt-pair``: a 10-example hunt of ``collision`` over the ``pair`` kind, no stored files, nothing written.

Prints a table and writes benchmarks/results/layering.json.

    PYTHONPATH=. python benchmarks/layering.py --baseline ../base [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]

PRELUDE = """
import json, sys, tempfile, time
try:
    from provesafe.catalog import get_protocol
except ImportError:
    from provesafe.protocols import get_protocol
from provesafe.params import load_params
P = get_protocol("lmk")
PA = load_params("paper")
"""

TASKS = {
    "sim-2000": """
from provesafe.sim import run, scenarios
sc = scenarios.two_vehicle(steps=2000, lead_accel=-2, lead_slots=300)
t = time.process_time()
run(sc, P, PA, None)
""",
    "fig4-short": """
from provesafe.sim import scenarios
out = tempfile.mkdtemp()
t = time.process_time()
scenarios.run_named("fig4", P, PA, None, short=True)
""",
    "prove-invariance": """
from provesafe.prove import run_prove
t = time.process_time()
run_prove(P, PA, None, obligations=["thm1.invariance"])
""",
    "hunt-pair": """
from provesafe.hunt import hunt
out = tempfile.mkdtemp()
t = time.process_time()
hunt(P, PA, None, properties=["collision"], max_examples=10, seed=0, out_dir=out, scenario_kinds=["pair"],
     replay_known=False, write=False, plot=False)
""",
}
EPILOGUE = "\nprint(json.dumps({'cpu_s': time.process_time() - t}))\n"


def run_task(tree: Path, task: str) -> float:
    """CPU seconds of *task* in a fresh interpreter on the source *tree*."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    code = PRELUDE + TASKS[task] + EPILOGUE
    with tempfile.TemporaryDirectory() as cwd:
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=cwd,
                             timeout=3600, check=False)
    if out.returncode != 0:
        raise SystemExit(f"{task} failed on {tree}:\n{out.stderr[-2000:]}")
    return float(json.loads(out.stdout.strip().splitlines()[-1])["cpu_s"])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--baseline", required=True, type=Path, help="a checkout of the tree before the re-layering")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", action="append", choices=sorted(TASKS))
    ap.add_argument("--out", type=Path, default=HERE / "benchmarks" / "results" / "layering.json")
    args = ap.parse_args()
    trees = {"baseline": args.baseline.resolve(), "layered": HERE}
    tasks = args.only or list(TASKS)
    times: dict[str, dict[str, list[float]]] = {t: {k: [] for k in trees} for t in tasks}
    load = os.getloadavg()[0]
    for task in tasks:
        for _ in range(args.repeat):
            for name, tree in trees.items():  # alternate the trees, so that both see the same machine
                times[task][name].append(run_task(tree, task))
    rows = []
    print(f"{'task':<18} {'baseline s':>11} {'layered s':>10} {'ratio':>7}")
    for task in tasks:
        b, n = (statistics.median(times[task][k]) for k in ("baseline", "layered"))
        rows.append({"task": task, "baseline_cpu_s": b, "layered_cpu_s": n, "ratio": n / b,
                     "samples": times[task]})
        print(f"{task:<18} {b:>11.2f} {n:>10.2f} {n / b:>7.2f}")
    doc = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "machine": platform.platform(),
           "cpus": os.cpu_count(), "load_at_start": load, "load_at_end": os.getloadavg()[0],
           "baseline": str(trees["baseline"]), "repeat": args.repeat, "rows": rows}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    tmp = args.out.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=2))
    tmp.replace(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
