"""Where batches of work run: in this process, on local processes, or on a Dask cluster.

``executor(workers=, scheduler=)`` is a context manager yielding a ``map(fn, items) -> list`` that
keeps the order of *items*. Users: ``certify`` (a parameter set or a problem per task), ``report --grid`` (a
parameter set's report per task) and ``hunt`` (a property's search per task, Dask only). Tasks should be batches
(a parameter set, a problem over its cells):
per-cell tasks are far too small to pay for the transport. ``scheduler`` is the address of a
``dask.distributed`` scheduler (``tcp://host:8786``) or an existing ``Client``/``LocalCluster``.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from .errors import UsageError

Mapper = Callable[[Callable[[Any], Any], Sequence[Any]], list[Any]]


def serial_map(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
    return [fn(x) for x in items]


@contextlib.contextmanager
def executor(workers: int | None = None, scheduler: Any = None) -> Iterator[Mapper]:
    """A mapper for *workers* local processes (1 or None: in this process) or a Dask *scheduler*."""
    if scheduler is not None:
        yield from _dask(scheduler)
        return
    if not workers or workers <= 1:
        yield serial_map
        return
    import concurrent.futures as cf
    import multiprocessing as mp

    with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
        def process_map(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
            return list(pool.map(fn, items))

        yield process_map


def _dask(scheduler: Any) -> Iterator[Mapper]:
    try:
        from dask.distributed import Client
    except ImportError:  # pragma: no cover - dask is a dependency
        raise UsageError("dask.distributed is not installed", field="--scheduler", value=str(scheduler),
                         hint="Install dask[distributed] or use --workers N.") from None
    own = not isinstance(scheduler, Client)
    try:
        client = Client(scheduler) if own else scheduler
    except (OSError, TimeoutError, ValueError) as exc:
        raise UsageError(f"cannot connect to the Dask scheduler ({exc.__class__.__name__})", field="--scheduler",
                         value=str(scheduler), hint="Give the address of a running scheduler, e.g. "
                         "tcp://127.0.0.1:8786 (start one with `dask scheduler`).") from None
    try:
        def dask_map(fn: Callable[[Any], Any], items: Sequence[Any]) -> list[Any]:
            futures = client.map(fn, list(items), pure=False)
            return list(client.gather(futures))

        dask_map.client = client  # type: ignore[attr-defined]  # for as_completed
        yield dask_map
    finally:
        if own:
            client.close()


@contextlib.contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold back SIGINT and SIGTERM while the block runs (in the main thread): one that arrives meanwhile is
    recorded and re-raised, to the handler that was in place, as the block ends; a second one exits at once.

    Wrap the spawning of worker processes in it. A handler that raises (KeyboardInterrupt, or the report's
    ``Interrupted``) in the middle of writing a spawned worker's start-up data cuts that pickle, and the worker
    dies printing a traceback to the user's terminal. (Not the signal mask: the multiprocessing resource
    tracker unblocks SIGINT and SIGTERM when it starts.)"""
    import os
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []

    def hold(signum: int, frame: Any) -> None:
        if pending:
            os._exit(128 + signum)
        pending.append(signum)

    old = {s: signal.signal(s, hold) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if pending:
        signal.raise_signal(pending[0])  # the previous handler runs now (it may raise)


def _call_indexed(job: tuple[Callable[[Any], Any], int, Any]) -> tuple[int, Any]:
    fn, i, item = job
    return i, fn(item)


def _ignore_sigint() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides what an interrupt stops


def as_completed(fn: Callable[[Any], Any], items: Sequence[Any], workers: int | None = None,
                 scheduler: Any = None) -> Iterator[tuple[int, Any]]:
    """``(index, fn(item))`` for every item, in the order they finish, so a caller can keep each result as
    soon as it exists (``certify --grid`` writes every finished set at once). On any exception or interrupt
    in the caller, pending work is cancelled and local worker processes are terminated."""
    if scheduler is not None:
        yield from _dask_completed(fn, items, scheduler)
        return
    if not workers or workers <= 1 or len(items) <= 1:
        for i, item in enumerate(items):
            yield i, fn(item)
        return
    import multiprocessing as mp

    pool = None
    try:
        with signals_deferred():
            pool = mp.get_context("spawn").Pool(processes=min(workers, len(items)), initializer=_ignore_sigint)
        yield from pool.imap_unordered(_call_indexed, [(fn, i, x) for i, x in enumerate(items)])
        pool.close()
    except BaseException:
        if pool is not None:
            pool.terminate()
        raise
    finally:
        if pool is not None:
            pool.join()


def _dask_completed(fn: Callable[[Any], Any], items: Sequence[Any], scheduler: Any) -> Iterator[tuple[int, Any]]:
    from dask.distributed import as_completed as dask_as_completed

    with executor(scheduler=scheduler) as mapper:
        client = mapper.client  # type: ignore[attr-defined]
        futures = client.map(fn, list(items), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for fut in dask_as_completed(futures):
                yield index[fut.key], fut.result()
        except BaseException:
            client.cancel(futures)
            raise
