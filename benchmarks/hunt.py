"""Benchmark: the hunter versus uniform random search, and raw simulation throughput.

For each deliberately broken variant (provesafe/data/variants/hunt-broken-*.toml) and its property,
the number of simulations and the seconds to the first (float) violation, for the hunter (its
protocol-derived corner examples first, then Hypothesis with targeting, every numeric field drawn
from a mixture: boundary-biased half of the time, uniform on its grid otherwise)
and for uniform random search over the same scenario space (``random_search``: every dimension of
``ScenarioSpace`` drawn uniformly -- speeds on [0, v_max], gap - distance on [0, 20 m], accelerations
on the admissible range, slot counts on [1, max_steps] -- never the hunter's corner or boundary
values) with the same simulator; medians over seeds (a search that found nothing within its cap counts as the cap and is
reported as censored: the ratio is then only a bound). The two ``hunt-broken-rare-*`` variants break
the protocol only in a narrow band of the leader's speed, so random search needs many draws there; a
larger cap is allowed to random search for them (it runs on the batch path) and reported.
Both searches screen batchable scenarios on the vectorised float path (``provesafe.sim.batch``) and
the others (``optimal`` IV choice) on the reference engine; the hunter confirms by exact replay.
Then throughput: single-lane two-vehicle scenarios of 1000 slots per second, per IV choice, on the
reference engine (one at a time) and on the batch path (B scenarios stepped together).
Then the multi-lane kinds (``ml-*``) hunted on the paper's protocol itself, with every reported
violation confirmed by the exact-prefix replay (``provesafe.sim.multilane``, exact=True).
Prints a table and writes benchmarks/results/hunt.json.

    PYTHONPATH=. python benchmarks/hunt.py [--seeds 3] [--cap 150] [--random-cap 300] [--rare-cap 300]
"""

from __future__ import annotations

import argparse
import os
import platform
import random
import statistics
import time
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from provesafe import Interpretation, get_protocol, load_params
from provesafe.hunt.hunter import hunt
from provesafe.hunt.random_search import random_search
from provesafe.hunt.strategies import ScenarioSpace
from provesafe.sim import run
from provesafe.sim.api import Scenario, Segment, VehicleSpec
from provesafe.sim.batch import run_batch
from provesafe.verdict import write_json_atomic

VARIANTS = [
    ("hunt-broken-half-quadratic", "collision"),
    ("hunt-broken-no-quadratic", "collision"),
    ("hunt-broken-hv-behind-ignored", "collision"),
    ("hunt-broken-weak-brake", "collision"),
    ("hunt-broken-optimistic-prediction", "collision"),
    ("hunt-broken-no-dmin", "min-gap"),
]
RARE = [
    ("hunt-broken-rare-speed-band", "collision"),
    ("hunt-broken-rare-late-brake", "collision"),
]
MAX_STEPS = 250
SPACE_NOTE = ("ScenarioSpace (provesafe/hunt/strategies.py): kinds pair, hv-follower, iv-hv, platoon-hv, chain; "
              "speeds uniform on the 1/100 m/s grid of [0, v_max]; every gap = the rule distance of Theorems 1-2 "
              "+ slack, slack uniform on the 1/1000 m grid of [0, 20 m]; front-vehicle and HV segments: 1-4 (HV 1-3) "
              "segments, accelerations on the 1/4 m/s^2 grid of the admissible range (front IV followed by an HV: "
              "from a^h_min), slots uniform on [1, max_steps]; IV choice uniform over brake, max-feasible, "
              "min-feasible, optimal; steps = segments + tail, tail uniform on [0, max_steps], capped at max_steps")


def _median(xs: Sequence[float | None], cap: int) -> float:
    return statistics.median([cap if x is None else x for x in xs])


def _censored(xs: Sequence[float | None]) -> bool:
    """The median is affected by searches that found nothing (it is then only a lower bound)."""
    known = sorted(x for x in xs if x is not None)
    return len(known) <= len(xs) // 2


def compare(seeds: int, cap: int, random_cap: int, rare_cap: int, rare_hunter_cap: int) -> list[dict]:
    params = load_params("paper")
    rows = []
    for name, prop in VARIANTS + RARE:
        proto = get_protocol(name)
        rare = (name, prop) in RARE
        h_cap, r_cap = (rare_hunter_cap, rare_cap) if rare else (cap, random_cap)
        h_sims, h_secs, r_sims, r_secs, h_status, r_conf = [], [], [], [], [], []
        for seed in range(seeds):
            res = hunt(proto, params, properties=[prop], max_examples=h_cap, seed=seed, out_dir=None,
                       max_steps=MAX_STEPS, shrink_limit=0, write=False)
            ph = res.properties[prop]
            h_sims.append(ph.first_hit)
            h_secs.append(ph.first_hit_seconds)
            h_status.append(ph.status)
            space = ScenarioSpace(proto, (params,), Interpretation(), max_steps=MAX_STEPS)
            rr = random_search(space, prop, proto, max_simulations=r_cap, seed=seed, confirm=True)
            r_sims.append(rr.first_hit)
            r_secs.append(rr.seconds if rr.first_hit is not None else None)
            r_conf.append(rr.confirmed)
        row: dict[str, Any] = {
               "variant": name, "property": prop, "rare": rare, "hunter_sims": h_sims, "random_sims": r_sims,
               "hunter_status": h_status, "random_confirmed_exactly": r_conf,
               "hunter_median_sims": _median(h_sims, h_cap), "random_median_sims": _median(r_sims, r_cap),
               "hunter_median_s": statistics.median([s for s in h_secs if s is not None] or [float("nan")]),
               "random_median_s": statistics.median([s for s in r_secs if s is not None] or [float("nan")]),
               "cap": {"hunter": h_cap, "random": r_cap},
               "misses": {"hunter": h_sims.count(None), "random": r_sims.count(None)},
               "censored": {"hunter": _censored(h_sims), "random": _censored(r_sims)}}
        row["ratio"] = row["random_median_sims"] / row["hunter_median_sims"]
        c = row["censored"]
        row["ratio_kind"] = ("undefined (both censored)" if c["hunter"] and c["random"] else
                             "upper bound (hunter censored)" if c["hunter"] else
                             "lower bound (random censored)" if c["random"] else "measured")
        rows.append(row)
        print(f"{name:36s} {prop:10s} hunter {row['hunter_median_sims']:6.1f} sims {row['hunter_median_s']:7.2f} s"
              f" | random {row['random_median_sims']:6.1f} sims {row['random_median_s']:7.2f} s"
              f" | ratio {row['ratio']:6.2f} {row['ratio_kind']} (misses h/r: {h_sims.count(None)}/"
              f"{r_sims.count(None)}; caps {h_cap}/{r_cap})", flush=True)
    return rows


def _bench_scenarios(n: int, choice: str, seed: int = 0) -> list[Scenario]:
    """Two IVs on one lane, 1000 slots, the leader braking then accelerating; initial gap, speeds and
    segments varied per scenario (so that the batch does not repeat one computation)."""
    rng = random.Random(seed)
    out = []
    for k in range(n):
        v = Fraction(rng.randint(150, 250), 10)
        gap = Fraction(rng.randint(400, 800), 10)
        segs = (Segment(Fraction(-rng.randint(2, 8)), rng.randint(100, 400)),
                Segment(Fraction(rng.randint(1, 4), 2), rng.randint(100, 400)))
        out.append(Scenario(f"bench-{k}", (VehicleSpec("iv", gap, v), VehicleSpec("iv", Fraction(0), v)), 1000,
                            {0: segs}, {}, choice))
    return out


def batch_throughput(sizes: list[int]) -> dict:
    """Scenarios per second on the batch path, per IV choice and batch size (after a warm-up)."""
    params, proto = load_params("paper"), get_protocol("lmk")
    out: dict = {}
    for choice in ("brake", "min-feasible", "max-feasible"):
        run_batch(_bench_scenarios(2, choice), proto, params)  # warm-up (compilation caches)
        for size in sizes:
            scs = _bench_scenarios(size, choice, seed=size)
            t0 = time.perf_counter()
            res = run_batch(scs, proto, params)
            dt = time.perf_counter() - t0
            out[f"{choice}/B={size}"] = {"iv_choice": choice, "batch": size, "seconds": dt,
                                         "scenarios_per_s": size / dt, "slots_per_s": 1000 * size / dt,
                                         "violations": sum(1 for o in res.outcomes if o.first)}
            print(f"batch throughput iv_choice={choice:13s} B={size:5d}: {size / dt:8.1f} scenarios/s "
                  f"({1000 * size / dt:,.0f} slots/s)", flush=True)
    return out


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


def multilane(max_examples: int) -> list[dict]:
    """The multi-lane kinds hunted on the paper's protocol (lmk): per kind and property, what was found
    and whether the exact-prefix replay confirmed it (no files written)."""
    params, proto = load_params("paper"), get_protocol("lmk")
    rows = []
    for kind in ("ml-hv-light", "ml-iv-change", "ml-fig5"):
        t0 = time.perf_counter()
        res = hunt(proto, params, max_examples=max_examples, seed=0, out_dir=None, scenario_kinds=[kind],
                   max_steps=300, shrink_limit=30, write=False)
        for prop, ph in res.properties.items():
            cx = ph.counterexample
            rows.append({"kind": kind, "property": prop, "status": ph.status, "simulations": ph.simulations,
                         "first_hit": ph.first_hit, "message": ph.message,
                         "scenario": None if cx is None else cx.to_dict()["scenario"]})
            print(f"multi-lane {kind:13s} {prop:15s} {ph.status:10s} sims {ph.simulations:4d} first hit "
                  f"{ph.first_hit}: {ph.message[:110]}", flush=True)
        print(f"multi-lane {kind}: {time.perf_counter() - t0:.1f} s", flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--cap", type=int, default=150, help="simulations allowed per search")
    ap.add_argument("--random-cap", type=int, default=300, help="random search's cap")
    ap.add_argument("--rare-cap", type=int, default=300, help="random search's cap on the rare variants")
    ap.add_argument("--multilane-examples", type=int, default=10, help="examples per property and ml kind")
    ap.add_argument("--rare-hunter-cap", type=int, default=300, help="the hunter's cap on the rare variants")
    ap.add_argument("--throughput-n", type=int, default=3)
    ap.add_argument("--batch-sizes", default="1,100,300,1000")
    ap.add_argument("--skip-compare", action="store_true")
    args = ap.parse_args()
    rows = [] if args.skip_compare else compare(args.seeds, args.cap, args.random_cap, args.rare_cap,
                                                args.rare_hunter_cap)
    ml = multilane(args.multilane_examples) if args.multilane_examples > 0 else []
    tp = throughput(args.throughput_n)
    btp = batch_throughput([int(b) for b in args.batch_sizes.split(",")])
    data = {"benchmark": "hunt",
            "machine": {"cores": os.cpu_count(), "note": "2 cores, shared with another helper's runs",
                        "python": platform.python_version(), "numpy": np.__version__,
                        "platform": platform.platform(), "processor": platform.processor() or platform.machine()},
            "date": time.strftime("%Y-%m-%d"), "seeds": args.seeds, "cap": args.cap, "rare_cap": args.rare_cap,
            "rare_hunter_cap": args.rare_hunter_cap, "max_steps": MAX_STEPS,
            "random_cap": args.random_cap, "scenario_space": SPACE_NOTE,
            "comparison": rows, "multilane": ml, "throughput": tp, "batch_throughput": btp,
            "targets": {"sims_ratio": ">= 10", "scenarios_per_s": ">= 300 (two vehicles, 1000 slots)"}}
    write_json_atomic(Path(__file__).resolve().parent / "results" / "hunt.json", data)


if __name__ == "__main__":
    main()
