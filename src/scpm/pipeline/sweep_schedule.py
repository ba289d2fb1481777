"""Where the chunks of a sweep are computed: in this thread, in threads, or on a Dask cluster.

Every backend calls the same pure function :func:`scpm.pipeline.sweep.run_chunk`
(sweep, chunk index), in this process in its two steps (``run_chunk_later``, so that one
chunk's simulation overlaps another's events), so the rows are identical whichever
computes them. On a
``dask.distributed`` cluster each chunk is one task; a worker lost mid-task is Dask's
to reschedule (its tasks run again elsewhere). Dask is optional: ``pip install
scpm[distributed]``.
"""

from __future__ import annotations

import collections
import os
import queue
import threading
from collections.abc import Generator, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor

from scpm import _cache
from scpm.pipeline.scenario import ScenarioError
from scpm.pipeline.sweep import SweepPlan, run_chunk, run_chunk_later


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
            yield from run_chunks(sweep, chunks)


def run_chunks(sweep: SweepPlan, chunks: Iterable[int]) -> Iterator[tuple[int, list[dict]]]:
    """Yield (chunk index, rows) of each of ``chunks`` in order, each chunk's simulation
    started (in a helper thread) before the previous chunk's events are computed (in this
    one): the compiled simulation of one overlaps the other's Python and compiled work. The
    helper is needed, not only JAX's asynchronous dispatch: the XLA:CPU programs that one
    thread dispatches run one after the other. The rows are those of
    :func:`scpm.pipeline.sweep.run_chunk`.
    """
    upcoming = iter(chunks)
    current = next(upcoming, None)
    if current is None:
        return
    ahead = ThreadPoolExecutor(max_workers=1, thread_name_prefix="scpm-sweep-next")
    try:
        finish = run_chunk_later(sweep, current)
        for index in upcoming:
            following = ahead.submit(run_chunk_later, sweep, index)
            yield current, finish()
            current, finish = index, following.result()
        yield current, finish()
    finally:
        ahead.shutdown(wait=False, cancel_futures=True)


def _one_blas_thread():
    """NumPy's BLAS on one thread while this process computes chunks: a chunk's verdicts make
    BLAS calls large enough for OpenBLAS to start its own threads, which then spin between
    calls on the cores the chunks' threads (and XLA) need."""
    from threadpoolctl import threadpool_limits

    return threadpool_limits(limits=1, user_api="blas")


def _in_threads(sweep: SweepPlan, chunks: Iterable[int], workers: int) -> Iterator[tuple[int, list[dict]]]:
    """Yield (chunk index, rows) as the chunks finish in ``workers`` threads (in the order
    they finish), each thread taking the next chunk not taken and computing its chunks as
    :func:`run_chunks` does. XLA runs with the GIL released: the threads put both cores to
    work, and each one's Python overlaps compiled work.

    Stopped early (an interrupt or an error where the rows are consumed, or the generator
    closed), the chunks not yet taken are dropped and the call returns at once: the ones in
    flight (at most two a thread) cannot be stopped in the middle of an XLA computation, and
    finish in their threads with nobody to take their rows (a process that exits then waits
    for them, unless it ends with ``os._exit`` as the interrupted console script does).
    """
    from scpm._files import held_interrupts

    todo = collections.deque(chunks)
    done: queue.SimpleQueue = queue.SimpleQueue()
    stop = threading.Event()

    def taken() -> Iterator[int]:
        while not stop.is_set():
            try:
                yield todo.popleft()
            except IndexError:
                return

    def work() -> None:
        try:
            for item in run_chunks(sweep, taken()):
                if stop.is_set():
                    return
                done.put(item)
        except BaseException as exc:  # to the consumer, which raises it
            done.put(exc)
        finally:
            done.put(None)

    threads = [threading.Thread(target=work, name=f"scpm-sweep-{i}") for i in range(workers)]
    for thread in threads:
        thread.start()
    running, finished = len(threads), False
    try:
        while running:
            item = done.get()
            if item is None:
                running -= 1
            elif isinstance(item, BaseException):
                raise item
            else:
                yield item
        finished = True
    finally:
        if finished:
            for thread in threads:
                thread.join()  # every chunk is done: the threads only end
        else:
            with held_interrupts():  # a second signal is the same interrupt: it must not leave the queue running
                stop.set()
                todo.clear()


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


__all__ = ["compute_chunks", "run_chunks"]
