"""Benchmark: the hunter versus uniform random search, and raw simulation throughput.

For each deliberately broken variant (provesafe/data/variants/hunt-broken-*.toml) and its property,
the number of simulations and the seconds to the first (float) violation, for the Hypothesis hunter
and for uniform random search over the same scenario space (``random_search``) with the same
simulator; medians over seeds. Then: single-lane two-vehicle scenarios of 1000 slots per second.
Prints a table and writes benchmarks/results/hunt.json.

    PYTHONPATH=. python benchmarks/hunt.py [--seeds 3] [--cap 200]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from fractions import Fraction
from pathlib import Path

from provesafe import Interpretation, get_protocol, load_params
from provesafe.hunt.hunter import hunt
from provesafe.hunt.random_search import random_search
from provesafe.hunt.strategies import ScenarioSpace
from provesafe.sim import run
from provesafe.sim.api import Scenario, Segment, VehicleSpec
from provesafe.verdict import write_json_atomic

VARIANTS = [
    ("hunt-broken-half-quadratic", "collision"),
    ("hunt-broken-no-quadratic", "collision"),
    ("hunt-broken-hv-behind-ignored", "collision"),
    ("hunt-broken-weak-brake", "collision"),
    ("hunt-broken-optimistic-prediction", "collision"),
    ("hunt-broken-no-dmin", "min-gap"),
]
MAX_STEPS = 250


def _median(xs: list[float | None], cap: int) -> float:
    return statistics.median([cap if x is None else x for x in xs])


def compare(seeds: int, cap: int) -> list[dict]:
    params = load_params("paper")
    rows = []
    for name, prop in VARIANTS:
        proto = get_protocol(name)
        h_sims, h_secs, r_sims, r_secs = [], [], [], []
        for seed in range(seeds):
            res = hunt(proto, params, properties=[prop], max_examples=cap, seed=seed, out_dir=None,
                       max_steps=MAX_STEPS, shrink_limit=0, write=False)
            ph = res.properties[prop]
            h_sims.append(ph.first_hit)
            h_secs.append(ph.first_hit_seconds)
            space = ScenarioSpace(proto, (params,), Interpretation(), max_steps=MAX_STEPS)
            rr = random_search(space, prop, proto, max_simulations=cap, seed=seed)
            r_sims.append(rr.first_hit)
            r_secs.append(rr.seconds if rr.first_hit is not None else None)
        row = {"variant": name, "property": prop, "hunter_sims": h_sims, "random_sims": r_sims,
               "hunter_median_sims": _median(h_sims, cap), "random_median_sims": _median(r_sims, cap),
               "hunter_median_s": statistics.median([s for s in h_secs if s is not None] or [float("nan")]),
               "random_median_s": statistics.median([s for s in r_secs if s is not None] or [float("nan")]),
               "cap": cap, "misses": {"hunter": h_sims.count(None), "random": r_sims.count(None)}}
        row["ratio"] = row["random_median_sims"] / row["hunter_median_sims"]
        rows.append(row)
        print(f"{name:36s} {prop:10s} hunter {row['hunter_median_sims']:6.1f} sims {row['hunter_median_s']:7.2f} s"
              f" | random {row['random_median_sims']:6.1f} sims {row['random_median_s']:7.2f} s"
              f" | ratio {row['ratio']:5.2f} (misses h/r: {h_sims.count(None)}/{r_sims.count(None)}; cap {cap})",
              flush=True)
    return rows


def throughput(n: int) -> dict:
    """Two IVs on one lane, 1000 slots, leader braking then accelerating, per IV choice."""
    params, proto = load_params("paper"), get_protocol("lmk")
    out = {}
    for choice in ("brake", "max-feasible", "optimal"):
        sc = Scenario("bench", (VehicleSpec("iv", Fraction(60), Fraction(20)), VehicleSpec("iv", Fraction(0),
                                                                                        Fraction(20))),
                      1000, {0: (Segment(Fraction(-4), 300), Segment(Fraction(2), 300))}, {}, choice)
        run(sc, proto, params)  # warm-up (compilation caches)
        t0 = time.perf_counter()
        for _ in range(n):
            run(sc, proto, params)
        dt = time.perf_counter() - t0
        out[choice] = {"scenarios": n, "seconds": dt, "scenarios_per_s": n / dt, "slots_per_s": 1000 * n / dt}
        print(f"throughput iv_choice={choice:13s}: {n / dt:7.2f} scenarios/s ({1000 * n / dt:,.0f} slots/s)",
              flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--cap", type=int, default=200, help="simulations allowed per search")
    ap.add_argument("--throughput-n", type=int, default=5)
    args = ap.parse_args()
    rows = compare(args.seeds, args.cap)
    tp = throughput(args.throughput_n)
    data = {"benchmark": "hunt", "machine": {"cores": 2, "python": platform.python_version()},
            "date": "2026-12-13", "seeds": args.seeds, "cap": args.cap, "max_steps": MAX_STEPS,
            "comparison": rows, "throughput": tp,
            "targets": {"sims_ratio": ">= 10", "scenarios_per_s": ">= 300 (two vehicles, 1000 slots)"}}
    write_json_atomic(Path(__file__).resolve().parent / "results" / "hunt.json", data)


if __name__ == "__main__":
    main()
