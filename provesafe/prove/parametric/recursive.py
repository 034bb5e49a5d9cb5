"""``thm1.recursive-feasibility`` for symbolic parameters: a proof from two claims, or unknown.

If MPC (5) is feasible at t, its first move u meets the k = 0 constraint and the speed bounds. The
*step without the hypothesis* (``claims.step_invariance`` with any feasible first move, the initial
condition dropped): for every such u and every admissible leader speed w the initial condition holds
at t+h, gap' >= D0_s(u, w). Then *braking feasibility* (``claims.braking_feasible``, for every horizon
N by the horizon lemma) gives a feasible plan at t+h. Both proved on a cell => recursive feasibility
on that cell, for every N. Where either fails the obligation is left undecided here: a refuting chain
(a state feasible at t whose successor is infeasible) depends on N through the smallest feasible gap,
and the families of this engine are expressions in the parameters for a fixed horizon slot.
"""

from __future__ import annotations

from typing import Any

from ... import claims as C
from ...claims import Claim
from ...interpretations import Interpretation
from ...protocol import Protocol
from ...verdict import Verdict
from ..engine import build_parts
from ..obligations import SPECS, _sub
from .decision import Settings
from .proof import prove_part
from .space import WHOLE

RULE = "single.iv.follower-iv"


def _step_without_hypothesis(protocol: Protocol, interp: Interpretation) -> Claim:
    si = C.step_invariance(protocol, RULE, interp, leader_brake="a_i", any_first_move=True)
    cons = tuple(b for b in si.constraints if b.label != "initial condition")
    cl = Claim("step-without-hypothesis", si.statement + " (without the initial condition at t)", si.variables,
               cons, si.margins, None, si.source, si.depends_on)
    from .every_n import reference
    return _sub(cl, reference(1))


def decide(protocol: Protocol, interp: Interpretation, st: Settings) -> tuple[Any, ...]:
    from .every_n import decide_part_all_n, reference
    ev: dict[str, Any] = {}
    step = _step_without_hypothesis(protocol, interp)
    sp_ = prove_part(step, False, WHOLE, max_factors=st.max_factors)
    ev["step_without_hypothesis"] = sp_.to_dict()
    spec = SPECS["thm1.braking-feasible"]
    full = interp  # the same reading for the step and for braking feasibility at t+h
    part = next(p for p in build_parts(spec, protocol, reference(1), full) if p.name.startswith("braking-feasible"))
    regions = decide_part_all_n(part, spec, protocol, full, WHOLE, st)
    ev["braking_feasible"] = [r.to_dict() for r in regions]
    proved = [r for r in regions if r.status == "proved" and not r.cell.horizon]
    if not sp_.proved:
        return ("unknown", Verdict.UNKNOWN, "not decided for all parameters: the step without the hypothesis is not "
                f"proved ({sp_.reason}); a refuting chain needs a family in the horizon N", ev, None)
    if len(proved) == len(regions) and proved and all(r.cell.is_whole() for r in proved):
        return ("proved", Verdict.PROVED, "proved for every admissible parameter set and every horizon N >= 1: a "
                "feasible first move keeps the initial condition at t+h (step without the hypothesis, certificates), "
                "and the initial condition makes maximal braking feasible for every N (braking feasibility with the "
                "horizon lemma)", ev, None)
    if proved:
        cells = " or ".join(f"({r.cell.label()})" for r in proved)
        return ("partial", Verdict.UNKNOWN, f"holds when {cells} (a sufficient condition: there braking feasibility "
                "holds for every N); undecided otherwise (a refuting chain needs a family in the horizon N)", ev, None)
    return ("unknown", Verdict.UNKNOWN, "not decided for all parameters: braking feasibility is not proved on any "
            "cell, and a refuting chain needs a family in the horizon N", ev, None)
