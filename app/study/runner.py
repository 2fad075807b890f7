"""Run independent chunks of work locally, on a spawn-context process pool, or on Dask.

Every scheduler calls the same function on the same chunk objects, and results
come back in chunk order, so the numbers do not depend on where they were
computed (the noise is counter-based, see :mod:`field.noise`).

- ``"processes"`` (the command line's default): a local process pool (``spawn``
  context: numba's threading layer is not fork-safe), ``workers`` processes
  (default one per core) sharing the cores.
- ``"local"``: in this process, one chunk after another; each chunk is itself
  spread over ``numba.get_num_threads()`` threads, all cores by default (no
  worker start-up; what tests use).
- ``"tcp://HOST:PORT"`` (any ``dask.distributed`` address): a Dask cluster. The
  workers must be able to import ``field`` (knotfield installed or on their path).
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Callable, Sequence
from typing import Any


class SchedulerError(RuntimeError):
    """The requested scheduler could not be used (message says why)."""


def check_scheduler(scheduler: str) -> str:
    if scheduler in ("local", "processes") or "://" in scheduler:
        return scheduler
    raise ValueError(
        f"--scheduler must be 'local', 'processes' or a Dask address like tcp://HOST:PORT, got {scheduler!r}"
    )


def _init_worker(threads: int) -> None:
    import numba

    numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))


def _import(module: str) -> None:
    importlib.import_module(module)


def execute(
    func: Callable[[Any], Any],
    items: Sequence[Any],
    scheduler: str = "local",
    workers: int | None = None,
    progress: bool = True,
    desc: str = "chunks",
    warm_up: Callable[[], Any] | None = None,
) -> list[Any]:
    """``[func(item) for item in items]`` on the chosen scheduler, in item order.

    ``warm_up()`` runs in this process before the first item is handed out (a
    study compiles its kernels into numba's cache there, so that the workers
    load them instead of each compiling them); on the process pool the workers
    start and import ``func``'s module meanwhile.
    """
    from tqdm import tqdm

    check_scheduler(scheduler)
    bar = tqdm(total=len(items), desc=desc, unit="chunk", disable=not progress, leave=False)
    try:
        if scheduler == "processes":
            return _run_pool(func, items, workers, bar, warm_up)
        if warm_up is not None:
            warm_up()
        if scheduler == "local":
            results = []
            for item in items:
                results.append(func(item))
                bar.update()
            return results
        return _run_dask(func, items, scheduler, bar)
    finally:
        bar.close()


def _run_pool(func, items, workers, bar, warm_up) -> list[Any]:
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    cores = os.cpu_count() or 1
    workers = workers or cores
    threads = max(1, cores // workers)
    context = multiprocessing.get_context("spawn")
    results: list[Any] = [None] * len(items)
    with ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_init_worker,
                             initargs=(threads,)) as pool:
        if warm_up is not None:
            # start every worker and import func's module there while warm_up runs here
            starting = [pool.submit(_import, func.__module__) for _ in range(workers)]
            warm_up()
            for future in starting:
                future.result()
        futures = {pool.submit(func, item): i for i, item in enumerate(items)}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            bar.update()
    return results


def _run_dask(func, items, address, bar) -> list[Any]:
    try:
        from dask.distributed import Client, as_completed
    except ImportError as error:  # pragma: no cover - dask is a dependency
        raise SchedulerError(f"--scheduler {address} needs dask.distributed: {error}") from None
    try:
        client = Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError) as error:
        raise SchedulerError(f"cannot connect to the Dask scheduler at {address}: {error}") from None
    try:
        futures = client.map(func, list(items), pure=False)
        for _ in as_completed(futures, loop=client.loop):
            bar.update()
        return client.gather(futures)
    finally:
        client.close()
