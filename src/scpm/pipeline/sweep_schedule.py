"""Where the chunks of a sweep are computed: in this thread, in threads, or on a Dask cluster.

Every backend calls the same pure function :func:`scpm.pipeline.sweep.run_chunk`
(sweep, chunk index), so the rows are identical whichever computes them. On a
``dask.distributed`` cluster each chunk is one task; a worker lost mid-task is Dask's
to reschedule (its tasks run again elsewhere). Dask is optional: ``pip install
scpm[distributed]``.
"""

from __future__ import annotations

import os
from collections.abc import Generator, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor, as_completed

from scpm import _cache
from scpm.pipeline.scenario import ScenarioError
from scpm.pipeline.sweep import SweepPlan, run_chunk


def compute_chunks(
    sweep: SweepPlan, chunks: Iterable[int], *, scheduler: str | None = None, workers: int = 1
) -> Generator[tuple[int, list[dict]], None, None]:
    """Yield (chunk index, rows) of each of ``chunks`` as it finishes (close the generator
    to stop early: in threads, the chunks not started are then cancelled).

    Parameters
    ----------
    sweep : SweepPlan
    chunks : iterable of int
        Chunk indices to compute.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:port``); the chunks run there as tasks.
    workers : int
        Without ``scheduler``: chunks computed at once, in threads of this process (1:
        one after the other, in run order).
    """
    if scheduler:
        yield from _on_cluster(sweep, chunks, scheduler)
        return
    with _one_blas_thread():
        if workers > 1:
            yield from _in_threads(sweep, chunks, workers)
        else:
            for index in chunks:
                yield index, run_chunk(sweep, index)


def _one_blas_thread():
    """NumPy's BLAS on one thread while this process computes chunks: a chunk's verdicts make
    BLAS calls large enough for OpenBLAS to start its own threads, which then spin between
    calls on the cores the chunks' threads (and XLA) need."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def _in_threads(sweep: SweepPlan, chunks: Iterable[int], workers: int) -> Iterator[tuple[int, list[dict]]]:
    """Yield (chunk index, rows) as the chunks finish in ``workers`` threads (in the order
    they finish). XLA runs with the GIL released: threads put both cores to work on two chunks.

    Stopped early (an interrupt or an error where the rows are consumed, or the generator
    closed), the chunks not yet started are cancelled and the call returns at once: the
    ones in flight cannot be stopped in the middle of an XLA computation, and finish in
    their threads with nobody to take their rows (a process that exits then waits for
    them, unless it ends with ``os._exit`` as the interrupted console script does).
    """
    from scpm._files import held_interrupts

    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="scpm-sweep")
    finished = False
    try:
        futures = {pool.submit(run_chunk, sweep, i): i for i in chunks}
        for future in as_completed(futures):
            yield futures[future], future.result()
        finished = True
    finally:
        if finished:
            pool.shutdown()  # every chunk is done: the threads only end
        else:
            with held_interrupts():  # a second signal is the same interrupt: it must not leave the queue running
                pool.shutdown(wait=False, cancel_futures=True)


def _task(sweep: SweepPlan, index: int, cache_folder: str | None) -> list[dict]:
    # Workers are separate processes: they share the client's compilation caches, so
    # only the first process to need a program compiles it.
    if cache_folder and _cache.folder() is None:
        _cache.enable(cache_folder)
    return run_chunk(sweep, index)


def _on_cluster(sweep: SweepPlan, chunks: Iterable[int], address: str) -> Iterator[tuple[int, list[dict]]]:
    """Yield (chunk index, rows) as the chunks finish on the Dask cluster at ``address``."""
    try:
        from distributed import Client
        from distributed import as_completed as finished
    except ImportError:
        raise ScenarioError("--scheduler: Dask is not installed (pip install 'scpm[distributed]')") from None
    stored = _cache.folder()
    folder = None if stored is None else os.fspath(stored)
    with Client(address, timeout="30s") as client:
        futures = {
            client.submit(_task, sweep, i, folder, key=f"scpm-{sweep.fingerprint}-chunk-{i}", retries=2): i for i in chunks
        }
        for future in finished(futures):
            yield futures[future], future.result()


__all__ = ["compute_chunks"]
