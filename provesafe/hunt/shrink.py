"""Greedy shrinking of a violation found by the margin climb (Hypothesis shrinks its own finds).

Gene by gene in draw order, a simpler answer is tried (the first option of a choice, the lower end or
the first special value of a number, the number rounded to a coarser grid); it is kept when the
screened run still violates the property. Questions that a changed answer newly asks get their
simplest answer (``ScriptedChooser``'s defaults). Bounded by a number of simulations, counted like any
other; the counterexample stays a point of the scenario space.
"""

from __future__ import annotations

from collections.abc import Iterator
from fractions import Fraction
from typing import Any

from ..errors import ProvesafeError
from ..interpretations import Interpretation
from ..protocol import Protocol
from .choosers import ScriptedChooser
from .climb import Individual, margin_of
from .evaluation import evaluate, truncated
from .genome import Gene, GeneChooser, values_of
from .outcome import PropertyHunt, count_simulation
from .space import ScenarioSpace
from .terms import Case


def simpler(g: Gene) -> Iterator[Any]:
    """Simpler answers for gene *g*, simplest first (never the current one)."""
    if g.kind in ("choice", "bias"):
        for o in g.domain:
            if o == g.value:
                return
            yield o
        return
    if g.kind == "integer":
        lo, _ = g.domain
        if g.value != lo:
            yield lo
        return
    lo, _, _, specials = g.domain
    value = Fraction(g.value)
    tried = {value}
    for cand in [*specials[:1], lo, Fraction(round(value)), Fraction(round(value * 10), 10)]:
        if cand not in tried:
            tried.add(cand)
            yield cand


def shrink_hit(space: ScenarioSpace, prop: str, protocol: Protocol, interp: Interpretation, out: PropertyHunt,
               hit: Individual, limit: int, *, batch: bool = True) -> list[Case]:
    """Failing cases from *hit* (cut after the first violation), most shrunk last, using at most *limit*
    screening runs (counted into *out*)."""
    failures = [truncated(hit.case, hit.ev, prop)]
    current = hit
    spent = 0
    progress = True
    while progress and spent < limit:
        progress = False
        for g in current.genes:
            for cand in simpler(g):
                if spent >= limit:
                    return failures
                values = values_of(current.genes)
                values[g.key] = cand
                chooser = GeneChooser(values, ScriptedChooser({}))
                case = space.draw(chooser)
                if repr(case.scenario) == repr(current.case.scenario):
                    continue
                spent += 1
                out.examples += 1
                try:
                    ev = evaluate(case, protocol, interp, batch=batch)
                except (ProvesafeError, ValueError, ArithmeticError, RuntimeError):
                    out.errors += 1
                    continue
                count_simulation(out, case, ev, prop)
                if ev.violates(prop):
                    current = Individual(tuple(chooser.genes), case, ev, margin_of(ev, prop))
                    failures.append(truncated(case, ev, prop))
                    progress = True
                    break
            if progress:
                break
    return failures
