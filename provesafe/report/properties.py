"""Which report rows speak about which physical property (collision, min-gap, MPC feasibility, rule
realisability, lane-change safety), and which are steps of the paper's argument. ``verdicts`` (the row
schema) and ``findings`` (the findings table, root causes) both read it.
"""

from __future__ import annotations

PROPERTIES = ("collision", "min-gap", "mpc-feasibility", "rule-realisability", "lane-change-safety")
TITLES = {
    "collision": "Collision (two vehicles touch)",
    "min-gap": "Minimal gap d_min kept",
    "mpc-feasibility": "MPC feasibility (an IV always has a plan)",
    "rule-realisability": "HV rule realisable (an HV can keep its distance)",
    "lane-change-safety": "Lane-change safety",
}

#: row id (or id prefix ending in '/' or '.') -> (physical property, reading the row fixes beyond its own)
PROPERTY_OF: dict[str, tuple[str, str]] = {
    "thm1.no-collision": ("collision", ""),
    "thm1.no-collision-length": ("collision", "safe=length"),
    "thm2.d1-no-collision": ("collision", ""),
    "hv.rule-no-collision": ("collision", ""),
    "hunt.collision": ("collision", ""),
    "hunt.multi-lane.collision": ("collision", ""),
    "thm1.fallback-no-collision": ("collision", ""),
    "thm2.fallback-no-collision": ("collision", ""),
    "thm1.min-gap": ("min-gap", ""),
    "thm1.fallback-min-gap": ("min-gap", ""),
    "thm2.fallback-min-gap": ("min-gap", ""),
    "thm2.d1-min-gap": ("min-gap", ""),
    "thm3.ds-min-gap": ("min-gap", ""),
    "hunt.min-gap": ("min-gap", ""),
    "hunt.multi-lane.min-gap": ("min-gap", ""),
    "thm1.braking-feasible": ("mpc-feasibility", ""),
    "thm1.recursive-feasibility": ("mpc-feasibility", ""),
    "thm2.iv-follows-hv": ("mpc-feasibility", ""),
    "thm3.iv-follows-hv-ds": ("mpc-feasibility", ""),
    "braking-feasible/": ("mpc-feasibility", ""),
    "hunt.mpc-infeasible": ("mpc-feasibility", ""),
    "hunt.multi-lane.mpc-infeasible": ("mpc-feasibility", ""),
    "hv.rule-realisable": ("rule-realisability", ""),
    "hv.rule-realisable-hv-leader": ("rule-realisability", ""),
    "hunt.hv-rule": ("rule-realisability", ""),
    "hunt.multi-lane.hv-rule": ("rule-realisability", ""),
    "lanechange.conditions": ("lane-change-safety", ""),
    "hunt.multi-lane.lane-change": ("lane-change-safety", ""),
    "lanechange.": ("lane-change-safety", ""),  # Lemma 1 / Theorem 4: MPC (15) rows, yielding, HV lane changes
}

HELD = ("proved", "certified")


def property_of(row_id: str) -> tuple[str, str] | None:
    """(property, extra reading) of a row id, or None for a step of the paper's argument."""
    if row_id in PROPERTY_OF:
        return PROPERTY_OF[row_id]
    for key, val in PROPERTY_OF.items():
        if key.endswith(("/", ".")) and row_id.startswith(key):
            return val
    return None


def kind_of(row_id: str) -> str:
    """'safety' (a physical property) or 'proof step' (a lemma or statement of the paper's argument)."""
    return "safety" if property_of(row_id) else "proof step"
