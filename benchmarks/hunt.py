"""Benchmark: the hunter versus uniform random search on rare bugs, and raw simulation throughput.

The suite: deliberately broken variants in ``benchmarks/variants/`` (benchmark fixtures, not shipped), each
with a bug that uniform random search finds only rarely (more than 100 draws on average: narrow speed
bands, a late trigger, a bug that needs an HV behind or a particular HV behaviour, a bug in the leader
prediction, multi-lane bugs during a lane change); ``SUITE`` says what makes each one rare.

Per variant and seed, the number of simulations to the first (float) violation of its property:

* the hunter (``provesafe.hunt.hunter.hunt``: a few protocol-derived corners, Hypothesis' examples, then the
  margin climb, ``provesafe/hunt/climb.py``), no shrinking; its hit must be confirmed by the exact replay
  (status ``new``), else it does not count;
* uniform random search over the same scenario space (``random_search``: every dimension of
  ``ScenarioSpace`` drawn uniformly, never the hunter's corners, special values or constructions), with the
  same simulator; its first hit is replayed exactly too.

Both run side by side in this one process, for every variant, over the same seeds. Medians over seeds; a
search that found nothing within its cap counts as the cap and is reported as censored (the ratio is then
a bound). Random search's mean draws to a hit are estimated by maximum likelihood over all its runs
(total draws / hits: censored runs included), which is the check "more than 100 draws on average".

The scenario space of the single-lane variants: kinds pair, hv-follower, iv-hv, platoon-hv; the IV choices
brake, max-feasible, min-feasible (all on the batch path: ``optimal`` needs the MPC solver, about 100x
slower, and would make the random baseline unaffordable on a shared 2-core machine); runs of at most
``MAX_STEPS`` slots. Multi-lane variants: their ``ml-*`` kind, the same IV choices, ``ML_MAX_STEPS`` slots.

Then (optional) throughput: two-vehicle scenarios of 1000 slots per second per IV choice, on the reference
engine and on the batch path; and the multi-lane kinds hunted on the paper's protocol itself. Prints a
table and writes benchmarks/results/hunt.json (sections not re-measured are kept from the previous file,
with their date).

    PYTHONPATH=. python benchmarks/hunt.py [--seeds 5] [--hunter-cap 300] [--random-cap 1500] [--only NAME]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import random
import statistics
import subprocess
import time
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from provesafe import Interpretation, get_protocol, load_params
from provesafe.hunt.hunter import hunt
from provesafe.hunt.random_search import random_search
from provesafe.hunt.space import ScenarioSpace
from provesafe.sim import run
from provesafe.sim.api import Scenario, Segment, VehicleSpec
from provesafe.sim.batch import run_batch
from provesafe.verdict import write_json_atomic

HERE = Path(__file__).resolve().parent
VARIANTS = HERE / "variants"
RESULTS = HERE / "results" / "hunt.json"
SINGLE_KINDS = ("pair", "hv-follower", "iv-hv", "platoon-hv")
IV_CHOICES = ("brake", "max-feasible", "min-feasible")
MAX_STEPS = 200
ML_MAX_STEPS = 200


@dataclass(frozen=True)
class Bench:
    """One benchmark variant: its file stem, the property its bug breaks, the space and why it is rare."""

    name: str
    property: str
    rare: str
    kinds: tuple[str, ...] = SINGLE_KINDS
    interpretation: str = "default"

    @property
    def multilane(self) -> bool:
        return any(k.startswith("ml-") for k in self.kinds)


SUITE = [
    Bench("rare-speed-band", "collision", "narrow band: the leader's speed within 1/2 m/s of 33.5 m/s (1 m/s of "
          "[0, 42]) while an IV closes in"),
    Bench("rare-late-brake", "collision", "late trigger: the loss is deep only near 24.5 m/s, so the leader must "
          "stay there until an IV has closed in, then brake"),
    Bench("rare-d1-band", "collision", "needs an HV behind: only an IV followed by an HV keeps D1_s; its "
          "leader in a 1 m/s band, then braking"),
    Bench("rare-hv-band", "collision", "needs an HV behaviour: an HV closing in on a leader that drives in a "
          "1 m/s band (the nominal HV keeps its speed)"),
    Bench("rare-prediction-band", "collision", "the MPC's leader prediction is wrong in a 1 m/s band; the "
          "leader must brake hard from inside it"),
    Bench("rare-slow-leader", "collision", "crawling band: the leader within 1/2 m/s of 3 m/s (the low end of "
          "[0, 42]) and held there while a faster IV closes in"),
    Bench("ml-hv-cut-in", "collision", "multi-lane, during an HV's lane change: condition (i) waived only while "
          "the HV drives within 1 m/s of 23 m/s; the vehicle ahead in the target lane must then brake",
          kinds=("ml-hv-light",)),
    Bench("ml-iv-cut-in", "collision", "multi-lane, during an IV's lane change: condition (i) waived only while "
          "the IV ahead in the target lane drives within 1 m/s of 19 m/s; it must then brake, the changer faster",
          kinds=("ml-iv-change",)),
]
SPACE_NOTE = ("ScenarioSpace (provesafe/hunt/space.py): single-lane kinds pair, hv-follower, iv-hv, platoon-hv "
              "(multi-lane variants: their ml-* kind); speeds uniform on the 1/100 m/s grid of [0, v_max]; every "
              "gap = the rule distance of Theorems 1-2 (multi-lane: of the following protocol) + slack, slack "
              "uniform on the 1/1000 m grid of [0, 20 m]; front-vehicle and HV segments: 1-4 (HV 1-3) segments, "
              "accelerations on the 1/4 m/s^2 grid of the admissible range, slots uniform on [1, max_steps]; IV "
              "choice uniform over brake, max-feasible, min-feasible; steps = segments + tail, capped at "
              f"max_steps = {MAX_STEPS}")


def _median(xs: Sequence[int | None], cap: int) -> float:
    return statistics.median([cap if x is None else x for x in xs])


def _censored(xs: Sequence[int | None]) -> bool:
    """The median is affected by searches that found nothing (it is then only a lower bound)."""
    return sum(1 for x in xs if x is not None) <= len(xs) // 2


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=False).stdout.strip()
    except OSError:  # pragma: no cover - no uptime on this machine
        return "n/a"


def compare(bench: Bench, seeds: int, hunter_cap: int, random_cap: int) -> dict[str, Any]:
    """Hunter and random search side by side on one benchmark variant, seeds 0 .. seeds-1."""
    params = load_params("paper")
    proto = get_protocol(str(VARIANTS / f"{bench.name}.toml"))
    interp = Interpretation.parse(bench.interpretation)
    steps = ML_MAX_STEPS if bench.multilane else MAX_STEPS
    h_sims: list[int | None] = []
    h_status: list[str] = []
    h_secs: list[float | None] = []
    r_sims: list[int | None] = []
    r_draws: list[int] = []
    r_conf: list[bool | None] = []
    r_secs: list[float | None] = []
    t0 = time.perf_counter()
    h_cpu: list[float] = []
    r_cpu: list[float] = []
    for seed in range(seeds):
        c0 = time.process_time()
        res = hunt(proto, params, interp, properties=[bench.property], max_examples=hunter_cap, seed=seed,
                   out_dir=None, max_steps=steps, shrink_limit=0, write=False, scenario_kinds=bench.kinds,
                   iv_choices=IV_CHOICES)
        ph = res.properties[bench.property]
        confirmed = ph.status == "new"
        h_sims.append(ph.first_hit if confirmed else None)
        h_status.append(ph.status)
        h_secs.append(ph.first_hit_seconds if confirmed else None)
        c1 = time.process_time()
        h_cpu.append(c1 - c0)
        space = ScenarioSpace(proto, (params,), interp, bench.kinds, max_steps=steps, iv_choices=IV_CHOICES)
        rr = random_search(space, bench.property, proto, interp, max_simulations=random_cap, seed=seed,
                           batch_size=512, confirm=True)
        found = rr.first_hit is not None and rr.confirmed is not False
        r_sims.append(rr.first_hit if found else None)
        r_draws.append(rr.simulations)
        r_conf.append(rr.confirmed)
        r_secs.append(rr.seconds if found else None)
        r_cpu.append(time.process_time() - c1)
        print(f"  {bench.name} seed {seed}: hunter {ph.first_hit} ({ph.status}, {h_cpu[-1]:.0f} cpu s) | random "
              f"{rr.first_hit} (confirmed {rr.confirmed}, {r_cpu[-1]:.0f} cpu s) [{time.perf_counter() - t0:.0f} s "
              "wall]", flush=True)
    hits = sum(1 for x in r_sims if x is not None)
    row: dict[str, Any] = {
        "variant": bench.name, "property": bench.property, "rare": bench.rare, "kinds": list(bench.kinds),
        "interpretation": bench.interpretation, "max_steps": steps, "seeds": list(range(seeds)),
        "hunter_sims": h_sims, "hunter_status": h_status, "random_sims": r_sims,
        "random_confirmed_exactly": r_conf, "random_draws": r_draws,
        "hunter_median_sims": _median(h_sims, hunter_cap), "random_median_sims": _median(r_sims, random_cap),
        "random_mean_draws_mle": (sum(r_draws) / hits) if hits else None,
        "random_mean_draws_lower_bound": sum(r_draws) if not hits else None,
        "hunter_median_s": statistics.median([s for s in h_secs if s is not None] or [float("nan")]),
        "random_median_s": statistics.median([s for s in r_secs if s is not None] or [float("nan")]),
        "cap": {"hunter": hunter_cap, "random": random_cap},
        "misses": {"hunter": h_sims.count(None), "random": r_sims.count(None)},
        "censored": {"hunter": _censored(h_sims), "random": _censored(r_sims)},
        "seconds": time.perf_counter() - t0, "hunter_cpu_s": h_cpu, "random_cpu_s": r_cpu}
    row["ratio"] = row["random_median_sims"] / row["hunter_median_sims"]
    c = row["censored"]
    row["ratio_kind"] = ("undefined (both censored)" if c["hunter"] and c["random"] else
                         "upper bound (hunter censored)" if c["hunter"] else
                         "lower bound (random censored)" if c["random"] else "measured")
    row["target_met"] = row["ratio"] >= 10 and not c["hunter"]
    mean = row["random_mean_draws_mle"]
    row["rare_enough"] = (mean is None and sum(r_draws) > 100) or (mean is not None and mean > 100)
    print(f"{bench.name:24s} {bench.property:10s} hunter median {row['hunter_median_sims']:7.1f} | random median "
          f"{row['random_median_sims']:7.1f}, mean {mean if mean is None else round(mean)} | ratio "
          f"{row['ratio']:6.1f} {row['ratio_kind']} | target {'met' if row['target_met'] else 'MISSED'}", flush=True)
    return row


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
    and whether the exact replay confirmed it (no files written)."""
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


def _previous() -> dict[str, Any]:
    try:
        return json.loads(RESULTS.read_text())  # type: ignore[no-any-return]
    except (OSError, ValueError):
        return {}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--hunter-cap", type=int, default=300, help="the hunter's simulations per search")
    ap.add_argument("--random-cap", type=int, default=1500, help="random search's cap (single lane)")
    ap.add_argument("--ml-random-cap", type=int, default=300, help="random search's cap on multi-lane variants")
    ap.add_argument("--only", action="append", default=[], help="benchmark only this variant (repeatable)")
    ap.add_argument("--multilane-examples", type=int, default=0,
                    help="examples per property and ml kind for the paper's protocol (0: keep the previous rows)")
    ap.add_argument("--throughput-n", type=int, default=0, help="0: keep the previous throughput rows")
    ap.add_argument("--batch-sizes", default="1,100,300,1000")
    ap.add_argument("--out", type=Path, default=RESULTS, help="the JSON file to write (rewritten after each variant)")
    args = ap.parse_args()
    prev = _previous()
    load_before = _uptime()
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    suite = [b for b in SUITE if not args.only or b.name in args.only]
    rows: list[dict[str, Any]] = []
    for b in suite:  # the file is rewritten after each variant, so that a stopped run keeps what it measured
        rows.append(compare(b, args.seeds, args.hunter_cap, args.ml_random_cap if b.multilane else args.random_cap))
        _write(args, prev, rows, load_before, started, final=False)
    _write(args, prev, rows, load_before, started, final=True)


def _write(args: argparse.Namespace, prev: dict[str, Any], measured: list[dict[str, Any]], load_before: str,
           started: str, *, final: bool) -> None:
    rows = list(measured)
    if args.only:  # keep the rows of the variants not re-run, from the previous file
        rows += [r for r in prev.get("comparison", []) if r.get("variant") not in args.only
                 and any(b.name == r.get("variant") for b in SUITE)]
        rows.sort(key=lambda r: [b.name for b in SUITE].index(r["variant"]))
    load_after = _uptime()
    data: dict[str, Any] = {
        "benchmark": "hunt",
        "machine": {"cores": os.cpu_count(), "note": "2 cores, shared with other engineers' runs",
                    "load_before": load_before, "load_after": load_after,
                    "python": platform.python_version(), "numpy": np.__version__,
                    "platform": platform.platform(), "processor": platform.processor() or platform.machine()},
        "date": time.strftime("%Y-%m-%d"), "started": started, "seeds": args.seeds,
        "hunter_cap": args.hunter_cap, "random_cap": args.random_cap, "ml_random_cap": args.ml_random_cap,
        "max_steps": MAX_STEPS, "ml_max_steps": ML_MAX_STEPS, "iv_choices": list(IV_CHOICES),
        "scenario_space": SPACE_NOTE, "comparison": rows,
        "targets": {"sims_ratio": ">= 10 on at least 6 of 8 rare variants",
                    "rare": "random search > 100 draws on average",
                    "scenarios_per_s": ">= 300 (two vehicles, 1000 slots)"}}
    met = sum(1 for r in rows if r["target_met"])
    data["summary"] = {"variants": len(rows), "target_met": met,
                       "rare_enough": sum(1 for r in rows if r["rare_enough"])}
    if not final:
        data["complete"] = False
        write_json_atomic(args.out, data)
        return
    print(f"target >= 10x met on {met} of {len(rows)} variants; load before: {load_before}; after: {load_after}")
    if args.multilane_examples > 0:
        data["multilane"] = multilane(args.multilane_examples)
    else:
        data["multilane"] = prev.get("multilane", [])
        data["multilane_measured"] = prev.get("multilane_measured", prev.get("date"))
    if args.throughput_n > 0:
        data["throughput"] = throughput(args.throughput_n)
        data["batch_throughput"] = batch_throughput([int(b) for b in args.batch_sizes.split(",")])
    else:
        data["throughput"] = prev.get("throughput", {})
        data["batch_throughput"] = prev.get("batch_throughput", {})
        data["throughput_measured"] = prev.get("throughput_measured", prev.get("date"))
    write_json_atomic(args.out, data)


if __name__ == "__main__":
    main()
