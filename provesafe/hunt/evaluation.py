"""Screening a drawn case in floats: on the vectorised batch path or the reference simulator.

A screening run gives per-property scores [m] (``score``) and search guides, the properties its monitors
saw violated and the first step of each. Screening only: a violation counts once the exact replay
(``counterexample.check_exact``) confirms it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace

from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..sim.api import Segment, Trace
from .score import batch_climb_margins, batch_guides, batch_scores, climb_margins, guides, property_scores
from .terms import Case


def simulate(case: Case, protocol: Protocol, interp: Interpretation, *, exact: bool = False) -> Trace:
    """Run one case through the reference simulator (``provesafe.sim.run``)."""
    from .. import sim

    return sim.run(case.scenario, protocol, case.params, interp, exact=exact)


@dataclass
class Evaluation:
    """One float screening run of a case: per-property scores [m] and search guides, the properties
    its monitors saw violated, and which path ran it (``batch``: ``provesafe.sim.batch``;
    ``reference``: ``provesafe.sim.run``). Screening only: a violation counts once the exact replay
    confirms it."""

    case: Case
    path: str
    scores: dict[str, float]
    guides: dict[str, float]
    violated: frozenset[str]
    trace: Trace | None = None
    first_step: dict[str, int] = field(default_factory=dict)
    climb: dict[str, float] = field(default_factory=dict)
    """The margins the margin climb minimises (``score.climb_margins``) [m]."""

    def violates(self, prop: str) -> bool:
        return prop in self.violated


def _clip_segments(segs: tuple[Segment, ...], steps: int) -> tuple[Segment, ...]:
    out: list[Segment] = []
    used = 0
    for seg in segs:
        if used >= steps:
            break
        out.append(Segment(seg.accel, min(seg.slots, steps - used)))
        used += seg.slots
    return tuple(out)


def truncated(case: Case, ev: Evaluation, prop: str) -> Case:
    """The case cut just after the first (float) violation of *prop*: the run up to that step is the
    same (the simulator is deterministic and causal), so the exact replay is shorter and the file
    smaller; segments are clipped to the new length, and a lane-change request after the cut is dropped."""
    step = ev.first_step.get(prop)
    sc = case.scenario
    if step is None or step + 1 >= sc.steps:
        return case
    steps = step + 1
    # a lane-change request after the cut never happens in the shorter run: it is dropped with its target lane
    # (a target lane without a request would be a request at slot 0), so the file stays within its run
    vehicles = tuple(replace(v, target_lane=None, request_at=None)
                     if v.request_at is not None and v.request_at > steps else v for v in sc.vehicles)
    new = replace(sc, steps=steps, vehicles=vehicles,
                  leader={k: _clip_segments(v, steps) for k, v in sc.leader.items()},
                  hv_actions={k: _clip_segments(v, steps) for k, v in sc.hv_actions.items()})
    return replace(case, scenario=new)


def batchable(case: Case) -> bool:
    """The case's kind and IV choice run on the batch path (solver-free choices, single lane)."""
    from ..sim.batch import supports

    return supports(case.scenario)


def evaluate_reference(case: Case, protocol: Protocol, interp: Interpretation) -> Evaluation:
    """Screen a case on the reference simulator (float mode)."""
    trace = simulate(case, protocol, interp)
    first: dict[str, int] = {}
    for w in trace.violations:
        first[w.property] = min(first.get(w.property, int(w.step)), int(w.step))
    return Evaluation(case, "reference", property_scores(trace, case.params, interp),
                      guides(trace, case.params, interp), frozenset(v.property for v in trace.violations), trace,
                      first, climb_margins(trace, case.params, interp))


def evaluate_many(cases: Sequence[Case], protocol: Protocol, interp: Interpretation, *,
                  batch: bool = True) -> list[Evaluation | None]:
    """Screen the batchable *cases* together on the batch path (grouped by params); the others are
    left as None for the caller to run on the reference simulator (``evaluate_reference``) when it
    needs them. batch=False: every entry is None."""
    from ..sim.batch import run_batch

    out: list[Evaluation | None] = [None] * len(cases)
    if not batch:
        return out
    by_params: dict[Params, list[int]] = {}  # by content (frozen dataclass), not identity
    for k, case in enumerate(cases):
        if batchable(case):
            by_params.setdefault(case.params, []).append(k)
    for idx in by_params.values():
        p = cases[idx[0]].params
        res = run_batch([cases[k].scenario for k in idx], protocol, p, interp)
        for k, o in zip(idx, res.outcomes, strict=True):
            out[k] = Evaluation(cases[k], "batch", batch_scores(o, p, interp), batch_guides(o, p, interp),
                                frozenset(o.first), None, {q: w.step for q, w in o.first.items()},
                                batch_climb_margins(o, p, interp))
    return out


SINGLE_CASE_BATCH_CHOICES = ("max-feasible",)
"""IV choices for which ONE case runs faster on the batch path than on the reference engine (measured in
benchmarks/hunt.py: at batch size 1 numpy's per-call overhead makes ``brake`` / ``min-feasible`` slower
than the engine's scalar float loop, while ``max-feasible`` gains from the grid-search shortcut)."""


def evaluate(case: Case, protocol: Protocol, interp: Interpretation, *, batch: bool = True) -> Evaluation:
    """Screen one case (inside Hypothesis): on the batch path when it supports the case and is the faster
    one for a single case (``SINGLE_CASE_BATCH_CHOICES``), else on the reference simulator."""
    use = batch and case.scenario.iv_choice in SINGLE_CASE_BATCH_CHOICES
    ev = evaluate_many([case], protocol, interp, batch=use)[0]
    return ev if ev is not None else evaluate_reference(case, protocol, interp)
