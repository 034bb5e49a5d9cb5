"""Experiment (issue 16 item 3, not part of the hunter): do corner scenarios at the protocol's own breakpoints
find the rare-bug suite's needle bugs?

Breakpoints: the speeds in [0, v_max] (to the 1/100 m/s grid) where an Abs / Max / Min inside a rule row's
distance (with the row's a and the paper's parameters) changes branch, solved with one speed fixed (v = vL, v or vL
at 0 or v_max). For each breakpoint s, corner scripts (the hunter's ScriptedChooser draws) with the speeds at s,
the front vehicle holding or braking to rest, every single-lane kind, IV choices brake / max-feasible; screened in
that order until a float simulation collides. Float hits only: the hunter would confirm them by the exact replay.

    PYTHONPATH=. python benchmarks/experiments/breakpoint_corners.py rare-speed-band rare-slow-leader ...
"""

from __future__ import annotations

import itertools
import sys
from fractions import Fraction

import sympy as sp

from provesafe.hunt.choosers import ScriptedChooser
from provesafe.hunt.space import ScenarioSpace
from provesafe.interpretations import Interpretation
from provesafe.params import Params, load_params
from provesafe.protocol import Protocol
from provesafe.sim import run
from provesafe.variant import load_variant
from provesafe.vocabulary import SYM

KINDS = ("pair", "hv-follower", "iv-hv", "platoon-hv")
V, VL = SYM["v"], SYM["vL"]


def breakpoints(proto: Protocol, p: Params, interp: Interpretation) -> list[Fraction]:
    """The speeds [m/s] where an Abs / Max / Min of a rule row's distance changes branch (see the module doc)."""
    vmax = min(p.iv.v_max, p.hv.v_max)
    pts: set[Fraction] = set()
    for rule in proto.rules.values():
        e = proto.distance(rule.distance, interp).expr.xreplace({SYM["a"]: SYM[rule.a]}).xreplace(p.subs("iv"))
        for node in sp.preorder_traversal(e):
            if isinstance(node, sp.Abs):
                eqs = [node.args[0]]
            elif isinstance(node, sp.Max | sp.Min):
                eqs = [a - b for a, b in itertools.combinations(node.args, 2)]
            else:
                continue
            for q in eqs:
                for fix in ({V: VL}, {V: vmax}, {V: 0}, {VL: 0}, {VL: vmax}, {}):
                    qq = q.xreplace(fix)
                    free = qq.free_symbols & {V, VL}
                    if len(free) != 1:
                        continue
                    for r in sp.solve(sp.Eq(qq.rewrite(sp.Piecewise), 0), free.pop()):
                        if r.is_real and 0 <= r <= vmax:
                            pts.add(Fraction(round(float(r) * 100), 100))
    return sorted(pts)


def first_collision(name: str) -> tuple[list[Fraction], int, dict[str, object] | None]:
    """(breakpoints, simulations screened, the corner script of the first float collision or None)."""
    p, interp = load_params("paper"), Interpretation()
    proto = load_variant(f"benchmarks/variants/{name}.toml")
    vmax = min(p.iv.v_max, p.hv.v_max)
    space = ScenarioSpace(proto, (p,), interp, KINDS, max_steps=200,
                          iv_choices=("brake", "max-feasible", "min-feasible"))
    bps = breakpoints(proto, p, interp)
    sims = 0
    for s in bps:
        speeds = ({"speed pattern": "same", "v": s}, {"speed pattern": "free", "v": vmax, "v[0]": s},
                  {"speed pattern": "free", "v": s, "v[0]": s})
        leads = ({"leader pattern": "hold"}, {"leader pattern": "brake-to-rest", "extra slots": 10})
        for spd, lead, kind, choice in itertools.product(speeds, leads, KINDS, ("brake", "max-feasible")):
            script = {"kind": kind, "leader class": "iv", "slack": Fraction(0), "hv behaviour": "close-in",
                      "iv_choice": choice, **spd, **lead}
            trace = run(space.draw(ScriptedChooser(script)).scenario, proto, p, interp)
            sims += 1
            if any(x.property == "collision" for x in trace.violations):
                return bps, sims, script
    return bps, sims, None


if __name__ == "__main__":
    for variant in sys.argv[1:]:
        bps, sims, hit = first_collision(variant)
        print(f"{variant}: breakpoints {[float(b) for b in bps]}, {sims} simulations, first collision: {hit}")
