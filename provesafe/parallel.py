"""Where batches of work run: in this process, on local processes, or on a Dask cluster.

``executor(workers=, scheduler=)`` is a context manager yielding a ``map(fn, items) -> list`` that
keeps the order of *items*. Tasks should be batches (a parameter set, a problem over its cells):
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

        yield dask_map
    finally:
        if own:
            client.close()
