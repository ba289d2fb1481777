"""The Dask backend: the sweep's chunks as tasks on a ``dask.distributed`` cluster.

Each task is :func:`scpm.studies.sweep.run_chunk` (sweep, chunk index): the same pure
function as the in-process run, so the rows are identical. The client writes each
chunk's result file as its task completes; a worker lost mid-task is Dask's to
reschedule (its tasks run again elsewhere). Dask is optional: ``pip install
scpm[distributed]``.
"""

from __future__ import annotations

import os


def _task(sweep, index: int, cache_folder: str | None):
    # Workers are separate processes: they share the client's compilation caches, so
    # only the first process to need a program compiles it.
    if cache_folder:
        from scpm import _cache

        if _cache._folder is None:
            _cache.enable(cache_folder)
    from scpm.studies.sweep import run_chunk

    return run_chunk(sweep, index)


def run_chunks_distributed(sweep, chunks, address: str):
    """Yield (chunk index, rows) as the chunks finish on the cluster at ``address``."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        from scpm.pipeline import ScenarioError

        raise ScenarioError("--scheduler: Dask is not installed (pip install 'scpm[distributed]')") from None
    from scpm import _cache

    folder = None if _cache._folder is None else os.fspath(_cache._folder)
    with Client(address, timeout="30s") as client:
        futures = {
            client.submit(_task, sweep, i, folder, key=f"scpm-{sweep.fingerprint}-chunk-{i}", retries=2): i for i in chunks
        }
        for future in as_completed(futures):
            yield futures[future], future.result()
