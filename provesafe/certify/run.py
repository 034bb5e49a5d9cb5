"""The certify engine: decide the claims over boxes of states, cell by cell (see ``cells``).

``certify(protocol, params)`` returns an ``EngineResult`` (engine ``certify``) with one
``ObligationResult`` per (claim, rule-table row, leader class, interpretation reading): verdict
``certified`` (every admissible cell certified), ``refuted`` (an exact counterexample, replayed on
the claim in exact rational arithmetic) or ``unknown``; the evidence holds counts and volume
fractions of the cells, the worst exact margin found, the counterexamples, the solver cross-check
and the time. Problems that are identical for several readings are decided once.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from fractions import Fraction
from typing import Any

from ..compile import exact_function
from ..interpretations import Interpretation
from ..params import Params, fstr
from ..protocol import Protocol
from ..symfast import fast_minmax
from ..verdict import EngineResult, ObligationResult, Verdict
from .cells import CERTIFIED, REFUTED, STALL_LIMIT, UNKNOWN, VACUOUS, Cell, decide
from .crosscheck import crosscheck_outcome
from .margins import NotReducible, Problem, enumerate_problems
from .outcome import Outcome
from .replay import replay
from .screen import close_unknown

DEFAULT_CELLS = 32
DEFAULT_DEPTH = 8
MAX_COUNTEREXAMPLES = 5
DEFAULT_TOTAL_BUDGET_S = 45.0
"""Wall-clock seconds [s] for deciding all problems of one parameter set when the caller gives no budget per
problem (``provesafe certify`` without options): chosen so that the paper's parameters with every claim, 32 cells
and depth 8 finish in under 2 minutes on the project's 2-core machines (two worker processes by default, so about
twice this in CPU seconds), the cross-check included (docs/benchmarks.md). Problems that finish early leave their
share to the ones after them; cells a problem's share does not reach are ``unknown`` ("time budget exhausted", not
deterministic). ``--total-budget`` changes it, 0 removes it."""

DEFAULT_WORKERS = 2
"""Local worker processes of ``provesafe certify`` without ``--workers`` (at most the machine's cores)."""

CROSSCHECK_SHARE = 0.25
"""With a total budget, the cvxpy/Clarabel cross-check (a second opinion, never a certificate) runs for at most
this fraction of it after the problems are decided; the problems it does not reach say so ("skipped")."""

ProblemProgress = Callable[[int, int, str, int, int], None]
"""(problem index, problems, problem id, cells decided, cells to go): a progress display's callback."""

Mapper = Callable[[Callable[[Any], Any], Sequence[Any]], list[Any]]


def root_counts(problem: Problem, cells: int) -> list[int]:
    """Root grid per dimension: *cells* along each speed axis, 2 along each action-placement axis."""
    return [cells if n in ("v", "vL") else 2 for n in problem.names]


def solve(problem: Problem, cells: int = DEFAULT_CELLS, depth: int = DEFAULT_DEPTH, refine: int = 0,
          budget_s: float | None = None, progress: Callable[[int, int], None] | None = None) -> Outcome:
    """Decide one problem over its box (budget_s: wall-clock seconds, then the rest is unknown; progress:
    called with (cells decided, cells to go) now and then)."""
    t0 = time.perf_counter()
    deadline = None if budget_s is None else time.monotonic() + budget_s
    d = decide(problem, root_counts(problem, cells), depth, refine=refine, deadline=deadline, progress=progress)
    close_unknown(problem, d.cells)  # no unknown cell hides a counterexample at a corner or its centre
    counts = {s: 0 for s in (CERTIFIED, REFUTED, UNKNOWN, VACUOUS)}
    volume = _volumes(d.cells, counts)
    total = sum(volume.values()) or Fraction(1)
    fractions = {k: v / total for k, v in volume.items()}
    cexs: list[dict[str, Any]] = []
    for c in sorted((c for c in d.cells if c.point is not None), key=lambda c: c.margin_at_point or 0):
        assert c.point is not None and c.worst_label is not None
        rec = replay(problem, c.point, c.worst_label)
        if rec is not None:
            cexs.append(rec)
        if len(cexs) >= MAX_COUNTEREXAMPLES:
            break
    worst = None
    if d.worst is not None:
        value, point, label = d.worst
        state = {var: exact_function(e, list(problem.names))(*point) for var, e in problem.state.items()}
        worst = {"value": fstr(value), "value_float": float(value), "margin": label,
                 "state": {k: fstr(v) if isinstance(v, Fraction) else str(v) for k, v in state.items()}}
    notes = sorted(set(d.unsupported))[:3]
    if d.timed_out:
        notes.append(f"the time budget ({budget_s:g} s) was exhausted: undecided cells are unknown (not deterministic)")
    elif d.exact_budget_hit:
        notes.append("the exact-stage budget (cells per problem) was exhausted: the cells left are unknown "
                     "(deterministic)")
    elif d.truncated:
        notes.append("the cell budget was exhausted before the depth limit")
    stalled = sum(1 for c in d.cells if c.method.startswith("no progress"))
    if stalled:
        notes.append(f"{stalled} cells not split further: no progress in {STALL_LIMIT} splits (a clip changes branch "
                     "on a curve where the margin is ~0); they are unknown")
    return Outcome(problem, d.cells, counts, fractions, cexs, worst, time.perf_counter() - t0, notes,
                   edges=d.edges)


def _volumes(cells: Sequence[Cell], counts: dict[str, int]) -> dict[str, Fraction]:
    """The exact volume of the cells of each status (and their number, into *counts*): the sum of
    ``Cell.volume`` per status, computed in python-flint rationals (a run has up to a million cells; each
    distinct bound is converted once)."""
    from flint import fmpq

    conv: dict[Fraction, Any] = {}

    def q(x: Fraction) -> Any:
        got = conv.get(x)
        if got is None:
            got = conv[x] = fmpq(x.numerator, x.denominator)
        return got

    acc = {s: fmpq(0) for s in counts}
    for c in cells:
        counts[c.status] += 1
        v = fmpq(1)
        for lo, hi in c.bounds:
            v *= q(hi) - q(lo)
        acc[c.status] += v
    return {s: Fraction(int(v.p), int(v.q)) for s, v in acc.items()}


def describe(outcome: Outcome) -> str:
    """What exactly is covered, in one sentence."""
    p = outcome.problem
    box = ", ".join(f"{n} in [{fstr(lo)}, {fstr(hi)}]" for n, (lo, hi) in zip(p.names, p.box, strict=True))
    f = outcome.volume
    parts = [f"certified on {100 * float(f[CERTIFIED]):.4g}% of the box volume ({box})"]
    if outcome.counterexamples:
        c = outcome.counterexamples[0]
        st = ", ".join(f"{k}={v}" for k, v in c["state"].items())
        parts.append(f"refuted in cells covering {100 * float(f[REFUTED]):.4g}% (e.g. {c['margin']} margin "
                     f"{c['value']} m at {st})")
    elif f[REFUTED]:
        parts.append(f"cells with unconfirmed counterexamples cover {100 * float(f[REFUTED]):.4g}%")
    parts.append(f"unknown on {100 * float(f[UNKNOWN]):.4g}%")
    if f[VACUOUS]:
        parts.append(f"no admissible state on {100 * float(f[VACUOUS]):.4g}%")
    return "; ".join(parts)


def _obligation(outcome: Outcome, reading: Problem, shared_with: str | None, seconds: float) -> ObligationResult:
    p = reading
    verdict = outcome.verdict
    reason = describe(outcome)
    if verdict is Verdict.UNKNOWN:
        reason = "not decided on the whole box: " + reason
    evidence: dict[str, Any] = {
        "statement": p.statement,
        "rule_key": p.rule_key, "leader": p.leader, "variables": list(p.names),
        "box": {n: [fstr(lo), fstr(hi)] for n, (lo, hi) in zip(p.names, p.box, strict=True)},
        "cells": dict(outcome.counts),
        "volume_fraction": {k: float(v) for k, v in outcome.volume.items()},
        "volume_fraction_exact": {k: fstr(v) for k, v in outcome.volume.items()},
        "worst_exact_margin": outcome.worst,
        "counterexamples": outcome.counterexamples,
        "solver_disagreements": outcome.crosscheck.get("disagreements", []),
        "crosscheck": {k: v for k, v in outcome.crosscheck.items() if k != "disagreements"},
        "notes": outcome.notes,
        "fingerprint": p.fingerprint(),
    }
    if shared_with:
        evidence["shared_with"] = shared_with
    interp = p.interpretation
    return ObligationResult(
        id=f"{p.id}[{interp.label()}]", claim=p.claim, interpretation=interp.to_dict(), verdict=verdict,
        reason=reason, evidence=evidence,
        counterexample=outcome.counterexamples[0] if outcome.counterexamples else None,
        engine="certify", seconds=seconds)


def _solve_task(task: tuple[Problem, int, int, int, float | None]) -> Outcome:
    problem, cells, depth, refine, budget = task
    return solve(problem, cells, depth, refine, budget)


class CertifyInterrupted(KeyboardInterrupt):
    """SIGINT during ``certify``: ``partial`` holds the problems decided so far (the others ``unknown``)."""

    def __init__(self, partial: EngineResult, signum: int = 2) -> None:
        super().__init__("interrupted")
        self.partial = partial
        self.signum = signum


def _serial_budgeted(tasks: list[tuple[Problem, int, int, int, float | None]], total_s: float | None,
                     progress: ProblemProgress | None) -> tuple[list[Outcome], bool]:
    """The problems decided one after another, each within its share of the *total_s* seconds left (the
    remaining time split evenly among the problems still to do); (outcomes, interrupted)."""
    start = time.monotonic()
    out: list[Outcome] = []
    n = len(tasks)
    for i, (problem, cells, depth, refine, budget) in enumerate(tasks):
        if total_s is not None:
            share = max(0.0, (total_s - (time.monotonic() - start)) / (n - i))
            budget = share if budget is None else min(budget, share)
        tick = None
        if progress is not None:
            def tick(done: int, to_go: int, i: int = i, pid: str = problem.id) -> None:
                progress(i, n, pid, done, to_go)
        try:
            if tick is not None:
                tick(0, 0)
            out.append(solve(problem, cells, depth, refine, budget, tick))
        except KeyboardInterrupt:
            return out, True
    return out, False


def _solve_group(task: tuple[list[tuple[Problem, int, int, int, float | None]], float | None]
                 ) -> tuple[list[Outcome], bool]:
    """A group of problems (sharing margins: one claim, rule row and leader) one after another, within the group's
    budget (``_serial_budgeted``): the symbolic caches built for the first serve the others. (outcomes, interrupted):
    a group run in the calling process may be interrupted part-way."""
    tasks, budget = task
    with fast_minmax():
        return _serial_budgeted(tasks, budget, None)


Task = tuple[Problem, int, int, int, float | None]


def _grouped(tasks: list[Task], pieces: int) -> list[list[Task]]:
    """The tasks in groups of one claim, rule row and leader (they share margins), a group cut into contiguous
    chunks so that there are at least *pieces* of them (the workers are kept busy), the largest first."""
    groups: dict[tuple[str, str, str | None], list[Task]] = {}
    for t in tasks:
        groups.setdefault((t[0].claim, t[0].rule_key, t[0].leader), []).append(t)
    size = max(1, -(-len(tasks) // pieces))
    chunks = [g[i:i + size] for g in groups.values() for i in range(0, len(g), size)]
    return sorted(chunks, key=len, reverse=True)  # the largest first: the workers end together


def _local_parallel(tasks: list[Task], workers: int, total_s: float | None,
                    progress: ProblemProgress | None) -> tuple[list[Outcome], bool]:
    """The problems on *workers* local processes, a chunk of a group per task (``_solve_group``); the total budget
    is wall clock for the whole run, so each chunk gets its share of ``workers x total_s``. Progress: after each
    chunk (problems decided of all). On SIGINT the chunks finished so far are kept: (outcomes, interrupted)."""
    from ..parallel import as_completed

    chunks = _grouped(tasks, 2 * workers)
    n = len(tasks)
    jobs = [(g, None if total_s is None else total_s * workers * len(g) / n) for g in chunks]
    out: list[Outcome] = []
    try:
        for _, (outcomes, stopped) in as_completed(_solve_group, jobs, workers):
            out += outcomes
            if stopped:
                return out, True
            if progress is not None and outcomes:
                progress(len(out) - 1, n, outcomes[-1].problem.id, sum(len(o.cells) for o in outcomes), 0)
    except KeyboardInterrupt:
        return out, True
    return out, False


def certify(protocol: Protocol, params: Params, interpretation: Interpretation | None = None, *,
            claims: Sequence[str] | None = None, cells: int = DEFAULT_CELLS, depth: int = DEFAULT_DEPTH,
            box: Mapping[str, tuple[Fraction, Fraction]] | None = None, rule_keys: Sequence[str] | None = None,
            mapper: Mapper | None = None, crosscheck: bool = True,
            keep_cells: bool = False, budget_s: float | None = None, total_budget_s: float | None = None,
            progress: ProblemProgress | None = None, workers: int = 1) -> EngineResult:
    """Certify the claims for one parameter set (see the module docstring).

    cells: root cells per speed axis; depth: adaptive split levels; box: overrides of the box per
    cell variable (exact rationals); mapper: how problems are farmed out (``parallel``; a Dask client, say);
    workers: without a mapper, local worker processes (a group of problems sharing margins per task); crosscheck:
    solve MPC (5) with cvxpy/Clarabel at cell representatives (a cross-check, never a certificate).
    budget_s: wall-clock seconds per problem; total_budget_s: wall-clock seconds for all problems (in this
    process: the time left is shared among the problems still to do; with a mapper, whose parallelism is not
    known here: total / problems each). progress: called with
    (problem index, problems, id, cells decided, cells to go) in this process (no mapper). On SIGINT
    (KeyboardInterrupt) in this process, ``CertifyInterrupted`` carries the result of the problems decided
    so far, the others ``unknown`` (no cross-check).
    """
    t0 = time.perf_counter()
    with fast_minmax():  # the same expressions, built faster (``provesafe.symfast``)
        problems = enumerate_problems(protocol, params, interpretation, claims=claims, rule_keys=rule_keys, box=box)
    unique: dict[str, Problem] = {}
    for p in problems:
        unique.setdefault(p.fingerprint(), p)
    interrupted = False
    if mapper is None:
        tasks = [(p, cells, depth, 0, budget_s) for p in unique.values()]
        if workers > 1 and len(tasks) > 1:
            outcomes_list, interrupted = _local_parallel(tasks, workers, total_budget_s, progress)
        else:
            outcomes_list, interrupted = _serial_budgeted(tasks, total_budget_s, progress)
    else:
        share = None if total_budget_s is None else total_budget_s / max(1, len(unique))
        per = share if budget_s is None else (budget_s if share is None else min(budget_s, share))
        tasks = [(p, cells, depth, 0, per) for p in unique.values()]
        outcomes_list = mapper(_solve_task, tasks)
    outcomes = {o.problem.fingerprint(): o for o in outcomes_list}
    if interrupted:
        results = [_obligation(outcomes[p.fingerprint()], p, None, outcomes[p.fingerprint()].seconds)
                   if p.fingerprint() in outcomes else _interrupted(p) for p in problems]
        partial = {"cells": cells, "depth": depth, "problems": len(problems), "distinct_problems": len(unique),
                "seconds": time.perf_counter() - t0, "interrupted": True,
                "decided_problems": len(outcomes), "scope": scope_record(claims, rule_keys, interpretation, box)}
        raise CertifyInterrupted(EngineResult("certify", protocol.id, protocol.hash(), params.to_dict(), results,
                                              partial))
    if crosscheck:
        until = None if total_budget_s is None else time.monotonic() + CROSSCHECK_SHARE * total_budget_s
        for o in outcomes.values():
            if until is not None and time.monotonic() > until:
                o.crosscheck = {"skipped": "the total time budget (--total-budget) was used up before this "
                                           "problem's solver cross-check"}
                continue
            o.crosscheck = crosscheck_outcome(protocol, params, o)
    results = []
    first_id: dict[str, str] = {}
    for p in problems:
        fp = p.fingerprint()
        o = outcomes[fp]
        shared = first_id.get(fp)
        first_id.setdefault(fp, f"{p.id}[{p.interpretation.label()}]")
        results.append(_obligation(o, p, shared, 0.0 if shared else o.seconds))
    meta: dict[str, Any] = {"cells": cells, "depth": depth, "total_budget_s": total_budget_s, "problems": len(problems),
                            "distinct_problems": len(unique), "seconds": time.perf_counter() - t0,
                            "scope": scope_record(claims, rule_keys, interpretation, box)}
    res = EngineResult("certify", protocol.id, protocol.hash(), params.to_dict(), results, meta)
    if keep_cells:
        res.meta["_outcomes"] = outcomes  # for the certificate writer (removed before JSON output)
    return res


def _interrupted(p: Problem) -> ObligationResult:
    interp = p.interpretation
    return ObligationResult(
        id=f"{p.id}[{interp.label()}]", claim=p.claim, interpretation=interp.to_dict(), verdict=Verdict.UNKNOWN,
        reason="not decided: the run was interrupted before this problem was decided",
        evidence={"statement": p.statement, "rule_key": p.rule_key, "leader": p.leader,
                  "fingerprint": p.fingerprint()},
        counterexample=None, engine="certify", seconds=0.0)


def scope_record(claims: Sequence[str] | None, rule_keys: Sequence[str] | None,
                 interpretation: Interpretation | None,
                 box: Mapping[str, tuple[Fraction, Fraction]] | None) -> dict[str, Any]:
    """What a run covers (the certificate checker compares it with what it is asked to check)."""
    from .margins import CLAIMS, RULE_KEYS

    return {"claims": sorted(set(claims or CLAIMS)), "rule_keys": sorted(set(rule_keys or RULE_KEYS)),
            "interpretation": None if interpretation is None else interpretation.to_dict(),
            "box": None if not box else {n: [fstr(lo), fstr(hi)] for n, (lo, hi) in sorted(box.items())}}


def _serial(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
    return [fn(x) for x in items]


__all__ = ["DEFAULT_CELLS", "DEFAULT_DEPTH", "DEFAULT_TOTAL_BUDGET_S", "DEFAULT_WORKERS", "CertifyInterrupted",
           "NotReducible", "Outcome", "certify", "describe", "solve"]
