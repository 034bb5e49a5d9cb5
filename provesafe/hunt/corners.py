"""The hunter's protocol-derived corner examples, run before any generated scenario.

Each corner is a script for ``ScriptedChooser`` (label -> value) drawn through the same
``ScenarioSpace.draw`` as every other scenario, so corners lie inside the space by construction.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Any

from .choosers import ScriptedChooser
from .genome import Gene, RecordingChooser
from .space import ScenarioSpace
from .terms import Case, SpaceTerms


def corner_scripts(space: SpaceTerms) -> list[dict[str, Any]]:
    """The protocol-derived corner examples the hunter runs first, as scripts for ``ScriptedChooser``.

    Every gap exactly at the hypothesis distance (slack 0); the front vehicle braking at the hardest
    deceleration the protocol allows it (``front_brake_limit``) until it is at rest, or after
    accelerating at a_max; every IV taking the braking move (the feasible solution the theorems'
    proofs rest on), then the largest feasible first move of MPC (5) (the most aggressive solution
    the theorems cover); an HV follower accelerating as
    hard as its rule lets it. Speeds at the ends of [0, v_max]: all at v_max; followers at v_max
    behind a front vehicle at v_max/2 or at rest (the largest closing speeds first); all at v_max;
    followers at v_max/2 behind one at v_max. Nothing
    here looks at a particular variant's formulas beyond the Protocol's rule table and limits."""
    out: list[dict[str, Any]] = []
    p = space.params[0]
    top = min(p.iv.v_max, p.hv.v_max)
    speed_sets: list[dict[str, Any]] = [  # the largest closing speeds first
        {"speed pattern": "free", "v": top, "v[0]": top / 2},
        {"speed pattern": "free", "v": top, "v[0]": Fraction(0)},
        {"speed pattern": "same", "v": top},
        {"speed pattern": "free", "v": top / 2, "v[0]": top},
    ]
    leads: list[dict[str, Any]] = [
        {"leader pattern": "brake-to-rest", "extra slots": 10},
        {"leader pattern": "accel-then-brake", "accel slots": 50, "brake slots": 200},
    ]
    for choice in ("brake", "max-feasible"):
        if choice not in space.iv_choices:
            continue
        for lead in leads:
            for speeds in speed_sets:
                for kind in space.kinds:
                    for cls in ("iv", "hv"):
                        out.append({"kind": kind, "leader class": cls, "slack": Fraction(0),
                                    "hv behaviour": "close-in", "iv_choice": choice, "tail": p.horizon,
                                    **speeds, **lead})
    return out


def corner_draws(space: ScenarioSpace) -> list[tuple[tuple[Gene, ...], Case]]:
    """``corner_scripts`` drawn into cases, each with its genome (``genome.Gene``), the ones exercising the
    most rows of the protocol's rule table first (a stable sort: the order of the scripts among equals).
    Cached in the space: the same list for every property."""
    hit = space._values.get("corner cases")
    if hit is None:
        draws = []
        for sc in corner_scripts(space):
            rec = RecordingChooser(ScriptedChooser(sc))
            case = space.draw(rec)
            draws.append((tuple(rec.genes), case))
        hit = space._values["corner cases"] = sorted(draws, key=lambda gc: -len(rows_used(space, gc[1])))
    return hit  # type: ignore[no-any-return]


def corner_cases(space: ScenarioSpace) -> list[Case]:
    """The corner cases in the order they are screened (``corner_draws`` without the genomes)."""
    return [c for _, c in corner_draws(space)]


def rows_used(space: SpaceTerms, case: Case) -> set[str]:
    """The rule-table rows the vehicles of a single-lane case follow with (empty for multi-lane)."""
    vs = case.scenario.vehicles
    if len({v.lane for v in vs}) > 1:
        return set()
    classes, platoons = [v.cls for v in vs], [v.platoon for v in vs]
    return {space.rule_key(classes, i, platoons) for i in range(1, len(vs))}
