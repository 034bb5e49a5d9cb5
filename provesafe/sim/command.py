"""``provesafe simulate SCENARIO``: run a named scenario, print a summary, optionally plot and save."""

from __future__ import annotations

import argparse
from dataclasses import asdict
from pathlib import Path
from typing import Any

from ..cliutil import add_common, emit, load_common
from ..errors import EXIT_OK, EXIT_REFUTED, UsageError
from ..safeio import replace_atomic, writable_dir, writable_file
from .scenarios import SCENARIOS


def register(subparsers: Any) -> None:
    p = subparsers.add_parser("simulate", help="run a scenario of the reference simulator (fig4, fig5, ...)",
                              description="Run a named scenario: fig4 (throughput sweep), fig5 (lane changes), "
                                          "two-vehicle, stopped-leader.")
    p.add_argument("scenario", metavar="SCENARIO", help=f"one of {', '.join(SCENARIOS)}")
    add_common(p)
    p.add_argument("--plot", metavar="FILE", help="write a PNG figure")
    p.add_argument("--short", action="store_true", help="the shortened CI form")
    p.add_argument("--out", metavar="DIR", help="write the trace(s) (.npz) into DIR")
    p.add_argument("--exact", action="store_true",
                   help="run in exact rationals (multi-lane: a turning vehicle's pose as rigorous interval "
                   "enclosures; the replay covers steps 0..exact_until)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from . import run as simulate
    from .plots import plot_fig4, plot_fig5, plot_lane_strip, plot_trace
    from .scenarios import FIG5_STEPS, fig4, fig5_scenario, two_vehicle
    from .traceio import save_trace

    if args.scenario not in SCENARIOS:
        raise UsageError(f"unknown scenario; choose one of {', '.join(SCENARIOS)}", field="SCENARIO",
                         value=args.scenario)
    if args.scenario == "fig4" and (args.out or args.exact):
        raise UsageError("fig4 is a sweep of many float runs: it writes no trace and has no exact mode",
                         field="--out" if args.out else "--exact", value=args.out if args.out else None,
                         hint="Use --plot FILE for fig4, or another scenario for --out / --exact.")
    # output paths are checked before the run, so a wrong path never costs the simulation
    if args.plot:
        writable_file(args.plot, field="--plot", suffixes=(".png", ".pdf", ".svg"))
    if args.out:
        writable_dir(args.out, field="--out")
    common = load_common(args)
    params = common.params[0]
    if args.scenario == "fig4":
        points = fig4(common.protocol, params, common.interpretation, short=args.short)
        if args.plot:
            with replace_atomic(args.plot) as tmp:
                plot_fig4(points, tmp)
        text = "\n".join(["IV share  throughput[veh/h]  spacing[m]  speed[m/s]  platoons formed"] +
                         [f"{100 * p.share:7.0f}%  {p.throughput:17.1f}  {p.spacing:10.3f}  {p.speed:10.3f}  "
                          f"{p.formed}" for p in points])
        emit(common.fmt, {"scenario": "fig4", "throughput_definition": "3600 * mean speed / mean spacing at the "
                          "last step", "points": [asdict(p) for p in points]}, text)
        return EXIT_OK
    if args.scenario == "fig5":
        scenario = fig5_scenario(steps=FIG5_STEPS["short" if args.short else "full"])
    elif args.scenario == "stopped-leader":
        scenario = two_vehicle(gap=20, v=10, vL=0, steps=100 if args.short else 400, iv_choice="max-feasible",
                               name="stopped-leader")
    else:
        scenario = two_vehicle(steps=100 if args.short else 400)
    trace = simulate(scenario, common.protocol, params, common.interpretation, exact=args.exact)
    if args.plot and args.scenario == "fig5":
        with replace_atomic(args.plot) as tmp:
            plot_fig5(trace, tmp)
        with replace_atomic(Path(args.plot).with_name(Path(args.plot).stem + "-lanes.png")) as tmp:
            plot_lane_strip(trace, tmp)
    elif args.plot:
        with replace_atomic(args.plot) as tmp:
            plot_trace(trace, tmp)
    if args.out:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        save_trace(trace, Path(args.out) / f"{scenario.name}.npz")
    viol = [{"property": v.property, "step": v.step, "vehicle": v.vehicle, "margin": float(v.margin),
             "detail": v.detail} for v in trace.violations]
    lines = [f"scenario {scenario.name}: {scenario.steps} slots, {len(scenario.vehicles)} vehicles, "
             f"{'exact' if trace.exact else 'float'}", f"violations: {len(viol)}"]
    lines += [f"  {v['property']} at step {v['step']} vehicle {v['vehicle']} margin {v['margin']:.6g}"
              for v in viol[:20]]
    emit(common.fmt, {"scenario": scenario.name, "violations": viol, "min_margin": trace.meta.get("min_margin")},
         "\n".join(lines))
    return EXIT_REFUTED if trace.exact and viol else EXIT_OK
