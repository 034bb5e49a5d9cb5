"""Symbolic-parameter mode: parameters stay signed symbols (a_i, a_h < 0; h, v_max, a_max > 0; d_min >= 0).

For each part of an obligation the margin at the worst gap (the hypothesis distance) is
simplified by sympy on the *unclipped branch* (every max(0, x) replaced by x, i.e. no vehicle
reaches standstill within the claim's horizon) and, separately, on the *standstill branch*
(the follower's clipped speeds at 0). sympy's sign assumptions then say whether the branch
margin is >= 0 for every parameter value. A verdict ``proved`` (for every parameter value) is
given only for claims without clipping whose whole margin sympy shows non-negative from the
symbols' signs; every other result is ``unknown`` with the branch facts as evidence.
"""

from __future__ import annotations

from typing import Any

import sympy as sp

from ..interpretations import Interpretation
from ..params import Params
from ..protocol import Protocol
from ..verdict import ObligationResult, Verdict
from ..vocabulary import SYM
from .obligations import Spec

GAP = SYM["gap"]


def _sign(e: sp.Expr) -> str:
    if e.is_zero:
        return "= 0 for every parameter value"
    if e.is_nonnegative:
        return ">= 0 for every parameter value"
    if e.is_negative:
        return "< 0 for every parameter value"
    return "sign depends on the parameters / state"


def _branch(margin: sp.Expr, hyp: sp.Expr | None, clip_to_zero: bool) -> sp.Expr:
    e = margin if hyp is None else margin.xreplace({GAP: hyp})

    def repl(x: sp.Basic) -> sp.Basic:
        if isinstance(x, sp.Max) and len(x.args) == 2 and 0 in x.args:
            other = x.args[0] if x.args[1] == 0 else x.args[1]
            return sp.Integer(0) if clip_to_zero and other.has(SYM["v"]) and not other.has(SYM["vL"]) else other
        return x
    out = e.replace(lambda x: isinstance(x, sp.Max), repl)
    if clip_to_zero:  # the follower at rest: v = 0 (then every v + k a h <= 0)
        out = out.xreplace({SYM["v"]: 0})
    return sp.simplify(out)


def run_symbolic(spec: Spec, protocol: Protocol, params: Params,
                 interpretation: Interpretation | None) -> list[ObligationResult]:
    """One result per obligation under *interpretation* (default reading when None)."""
    interp = interpretation or Interpretation()
    if spec.build is None:
        return [ObligationResult(spec.id, spec.claim, interp.to_dict(), Verdict.UNKNOWN,
                                 "symbolic mode covers the generic claims only; this obligation is decided with "
                                 "concrete parameters", {}, None, None, "prove")]
    parts = spec.build(protocol, params, interp)
    evidence: dict[str, Any] = {"parts": []}
    all_proved = True
    for p in parts:
        c = p.claim
        facts = {}
        clipped = any(m.has(sp.Max, sp.Min) for m in c.margins.values()) or (
            c.gap_hypothesis is not None and c.gap_hypothesis.has(sp.Max, sp.Min))
        for lab, m in c.margins.items():
            unclipped = _branch(m, c.gap_hypothesis, False)
            entry = {"unclipped": sp.sstr(unclipped), "unclipped_sign": _sign(unclipped),
                     "latex": sp.latex(unclipped)}
            if clipped:
                stand = _branch(m, c.gap_hypothesis, True)
                entry.update(standstill=sp.sstr(stand), standstill_sign=_sign(stand))
            facts[lab] = entry
            if clipped or (GAP in c.variables and c.gap_hypothesis is None) or not unclipped.is_nonnegative \
                    or p.role == "refute":
                all_proved = False
        if p.role == "refute":
            continue
        evidence["parts"].append({"part": p.name, "clipping": clipped, "margins": facts})
    if all_proved and parts:
        return [ObligationResult(spec.id, spec.claim, interp.to_dict(), Verdict.PROVED,
                                 "every margin at the worst gap is >= 0 by the signs of the parameters alone "
                                 "(for every parameter value)", evidence, None, None, "prove")]
    return [ObligationResult(spec.id, spec.claim, interp.to_dict(), Verdict.UNKNOWN,
                             "symbolic branch facts only (see evidence); the exact verdict needs concrete parameters",
                             evidence, None, None, "prove")]
