"""Parts with one margin per horizon slot, decided for every horizon N >= 1 (``horizon`` lemmas).

``decide_part_all_n`` decides slot 0 (the claim built for N = 1) on a cell and carries it to every N by
the part's horizon lemma; where the lemma fails, the claim built for N = 2 is decided for N >= 2 apart
(slot 1 refuted there is a counterexample for every N >= 2). ``reference`` is the parameter set the
symbolic claims are built at: the builders read only its horizon (the parameters are symbols).
"""

from __future__ import annotations

import functools
from typing import Any

from ...claims import lane_change
from ...interpretations import AMBIGUITIES, Interpretation
from ...params import Params, load_params
from ...protocol import Protocol
from ..engine import build_parts
from ..obligations import Part, Spec
from . import horizon as H
from .decision import Region, Settings, decide_on
from .space import Cell


@functools.lru_cache(maxsize=8)
def reference(horizon: int = 1) -> Params:
    """The parameter set the symbolic claims are built at (the builders read only its horizon)."""
    return load_params("paper").with_(horizon=horizon)


def horizon_dependent(spec: Spec, protocol: Protocol, interp: Interpretation, name: str) -> bool:
    assert spec.build is not None
    one = [p for p in build_parts(spec, protocol, reference(1), interp) if p.name == name]
    two = [p for p in build_parts(spec, protocol, reference(2), interp) if p.name == name]
    return bool(one and two and len(two[0].claim.margins) > len(one[0].claim.margins))


def _lemma(part: Part, protocol: Protocol, interp: Interpretation, cell: Cell) -> H.Lemma:
    kind = H.kind_of(part.claim)
    if kind == "braking":
        rk = H.rule_of(part.name)
        if rk is None:
            return H.Lemma("braking", False, "the part does not name its rule-table row")
        if rk == lane_change.CJ_ROW:  # MPC (15)'s c^j row lives in the lane-change protocol (cj_protocol)
            protocol, rk = lane_change.cj_protocol(protocol, interp)
        return H.braking_lemma(protocol, rk, interp, cell)
    if kind == "static":
        lproto, rk = lane_change.cj_protocol(protocol, interp)  # the lane-change obligation's own row
        return H.static_lemma(lproto, rk, interp, cell)
    if kind == "prediction":
        # prove.obligations._prediction_sound: rule single.iv.follower-iv, leader braking with a_i
        return H.prediction_lemma(protocol, "single.iv.follower-iv", "a_i", interp, cell)
    return H.Lemma("?", False, f"no horizon lemma for claim {part.claim.id!r}")


def decide_part_all_n(part: Part, spec: Spec, protocol: Protocol, interp: Interpretation, cell: Cell,
                      st: Settings) -> list[Region]:
    """A horizon-indexed part for every N: slot 0 (N = 1) decided, then carried by the lemma, or N >= 2 apart."""
    assert spec.build is not None

    def build(p: Params) -> list[Part]:
        return build_parts(spec, protocol, p, interp)

    def lemma_prover(c: Cell) -> tuple[bool, str, Any, Any]:
        lem = _lemma(part, protocol, interp, c)
        return lem.proved, lem.reason, None, lem
    out: list[Region] = []
    for r in decide_on(part, build, cell, st):
        if r.status != "proved":
            if r.status == "refuted":
                r.reason += "; the violated margin is slot k = 0, present for every horizon N >= 1"
            out.append(r)
            continue
        lem = _lemma(part, protocol, interp, r.cell)
        if lem.proved:
            r.reason += f"; for every N: {lem.reason}"
            r.lemma = lem
            out.append(r)
            continue
        out.append(Region(r.cell.with_horizon("N = 1"), "proved", r.reason + " (N = 1: slot 0 is the only margin)",
                          proof=r.proof))
        two = next(p for p in build(reference(2)) if p.name == part.name)
        two = Part(two.name, two.claim, "refute", two.replay, two.strict)
        pk = ("horizon lemma", part.name, tuple(interp.get(a) for a in sorted(AMBIGUITIES)))
        for r2 in decide_on(two, build, r.cell.with_horizon("N >= 2"), st, prover=lemma_prover, can_prove=True,
                            prover_key=pk):
            if r2.status == "refuted":
                r2.reason += "; the violated margin is slot k = 1, present for every horizon N >= 2"
            elif r2.status == "proved":
                r2.reason = f"slot 0 proved on a larger cell ({r.reason}); every slot: {r2.reason}"
                r2.proof = r.proof
            else:
                r2.reason = f"the horizon lemma fails ({lem.reason}); for N >= 2: {r2.reason}"
            out.append(r2)
    return out
