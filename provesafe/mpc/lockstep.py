"""Lockstep batching: several simulations in threads share one ``FastMPC``, so the MPC (5) solves of a slot
across all of them are one batched call (``run_lockstep``)."""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable, Sequence
from typing import Any, TypeVar

from .fast import FastMPC
from .model import HorizonModel, MPCState
from .objectives import Objective
from .recheck import MPCResult


class LockstepSolver:
    """A ``FastMPC`` shared by simulations running in threads (``run_lockstep``): each thread's
    ``solve_batch`` waits until every live participant has submitted its slot's requests (or
    finished), then ONE inner ``solve_batch`` covers them all. Requests are concatenated in
    participant order, so the composition of every joint batch, hence every result, is deterministic."""

    def __init__(self, inner: FastMPC, participants: int) -> None:
        self.inner = inner
        self._alive = participants
        self._cv = threading.Condition()
        self._pending: dict[int, Sequence[tuple[HorizonModel, Objective, MPCState]]] = {}
        self._results: dict[int, list[MPCResult]] = {}
        self._keys: dict[int, list[Hashable] | None] = {}
        self._error: BaseException | None = None
        self._round = 0
        self._local = threading.local()
        self.rounds = 0

    @property
    def seconds(self) -> float:
        return self.inner.seconds

    def join(self, participant: int) -> None:
        """Bind the calling thread to participant number *participant*."""
        self._local.index = participant

    def solve_batch(self, requests: Sequence[tuple[HorizonModel, Objective, MPCState]],
                    keys: Sequence[Hashable] | None = None) -> list[MPCResult]:
        me = self._local.index
        with self._cv:
            self._pending[me] = requests
            self._keys[me] = None if keys is None else [(me, k) for k in keys]
            my_round = self._round
            self._maybe_solve()
            while self._round == my_round and self._error is None:
                self._cv.wait()
            if self._error is not None:
                raise RuntimeError("lockstep solve failed in another participant") from self._error
            return self._results.pop(me)

    def leave(self) -> None:
        """The calling participant has finished its simulation."""
        with self._cv:
            self._alive -= 1
            self._maybe_solve()

    def _maybe_solve(self) -> None:
        if not self._pending or len(self._pending) < self._alive:
            return
        order = sorted(self._pending)
        flat = [r for k in order for r in self._pending[k]]
        keyed = all(self._keys.get(k) is not None for k in order)
        flat_keys = [key for k in order for key in (self._keys[k] or [])] if keyed else None
        try:
            out = self.inner.solve_batch(flat, flat_keys)
        except BaseException as exc:  # propagate to every waiting participant
            self._error = exc
            self._cv.notify_all()
            raise
        pos = 0
        for k in order:
            n = len(self._pending[k])
            self._results[k] = out[pos: pos + n]
            pos += n
        self._pending.clear()
        self._keys.clear()
        self._round += 1
        self.rounds += 1
        self._cv.notify_all()


T = TypeVar("T")


def run_lockstep(jobs: Sequence[Callable[[LockstepSolver], T]], inner: FastMPC | None = None) -> list[T]:
    """Run jobs (each ``job(solver) -> result``, e.g. one simulation with ``solver=solver``) in threads
    whose MPC solves are batched together by one ``LockstepSolver``; results in job order."""
    solver = LockstepSolver(inner or FastMPC(), len(jobs))
    results: list[Any] = [None] * len(jobs)
    errors: list[BaseException] = []

    def work(k: int) -> None:
        solver.join(k)
        try:
            results[k] = jobs[k](solver)
        except BaseException as exc:
            errors.append(exc)
        finally:
            solver.leave()

    threads = [threading.Thread(target=work, args=(k,), name=f"lockstep-{k}") for k in range(len(jobs))]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    if errors:
        raise errors[0]
    return results
