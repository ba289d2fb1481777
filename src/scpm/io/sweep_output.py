"""A sweep's output folder: the manifest, one result file per chunk, resume, the table.

``sweep.json`` records which sweep the folder holds (its fingerprint); each chunk's
rows go to ``chunks/NNNNN.json`` atomically as the chunk finishes, and ``summary.csv``
is written atomically from them once all are there. An interrupted sweep run again
with ``resume`` computes only the chunks without a file.
"""

from __future__ import annotations

import json
from pathlib import Path as FilePath

from scpm._files import atomic_write_text
from scpm.io.sweep_file import Sweep
from scpm.io.sweep_table import write_table
from scpm.pipeline import ScenarioError
from scpm.pipeline.sweep_schedule import compute_chunks


def chunk_file(out: FilePath, index: int) -> FilePath:
    """Result file of chunk ``index`` under the output folder ``out``."""
    return FilePath(out) / "chunks" / f"{index:05d}.json"


def write_chunk(out: FilePath, sweep: Sweep, index: int, rows: list[dict]) -> None:
    """Record one chunk's rows atomically (a reader sees the whole chunk or none)."""
    file = chunk_file(out, index)
    file.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(file, json.dumps({"fingerprint": sweep.fingerprint, "chunk": index, "rows": rows}))


def read_chunk(out: FilePath, sweep: Sweep, index: int) -> list[dict] | None:
    """The rows of a finished chunk of this same sweep, or None."""
    try:
        doc = json.loads(chunk_file(out, index).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if doc.get("fingerprint") != sweep.fingerprint or doc.get("chunk") != index:
        return None
    return doc["rows"]


def prepare_output(out: FilePath, sweep: Sweep, *, resume: bool) -> list[int]:
    """Create ``out`` and return the chunks still to compute.

    Without ``resume`` an earlier sweep's chunk files there are removed; with it, the
    chunks of the same sweep (same fingerprint) are kept and skipped.
    """
    out = FilePath(out)
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    manifest = out / "sweep.json"
    if resume and manifest.exists():
        try:
            old = json.loads(manifest.read_text(encoding="utf-8"))
        except ValueError:
            old = {}
        if old.get("fingerprint") != sweep.fingerprint:
            raise ScenarioError(
                f"--resume: {out} holds a different sweep (edit the sweep file back, or start afresh without --resume)"
            )
    if not resume:
        for stale in (out / "chunks").glob("*.json"):
            stale.unlink()
    record = {
        "name": sweep.name,
        "fingerprint": sweep.fingerprint,
        "runs": len(sweep.runs),
        "chunk": sweep.chunk,
        "chunks": sweep.n_chunks,
    }
    atomic_write_text(manifest, json.dumps(record, indent=2))
    return [i for i in range(sweep.n_chunks) if read_chunk(out, sweep, i) is None]


def collect_rows(out: FilePath, sweep: Sweep) -> list[dict]:
    """Every run's row from the chunk files, in run order; every chunk must be done."""
    rows = []
    for index in range(sweep.n_chunks):
        chunk = read_chunk(out, sweep, index)
        if chunk is None:
            raise RuntimeError(f"chunk {index} of the sweep has no result file")
        rows += chunk
    return rows


def run_sweep(
    sweep: Sweep,
    out: str | FilePath,
    *,
    resume: bool = False,
    scheduler: str | None = None,
    progress: bool = True,
    workers: int = 1,
) -> tuple[FilePath, list[dict], list[int]]:
    """Run every missing chunk (in-process, or on a Dask scheduler) and write the table.

    Returns (path of summary.csv, rows, indices of the chunks computed by this call).
    """
    from tqdm import tqdm

    out = FilePath(out)
    todo = prepare_output(out, sweep, resume=resume)
    total = sum(len(sweep.chunk_runs(i)) for i in todo)
    bar = tqdm(total=total, unit="run", desc=sweep.name, disable=not progress, dynamic_ncols=True)
    try:
        for index, rows in compute_chunks(sweep, todo, scheduler=scheduler, workers=workers):
            write_chunk(out, sweep, index, rows)
            bar.update(len(rows))
    finally:
        bar.close()
    rows = collect_rows(out, sweep)
    return write_table(out / "summary.csv", sweep, rows), rows, todo


__all__ = ["chunk_file", "collect_rows", "prepare_output", "read_chunk", "run_sweep", "write_chunk"]
