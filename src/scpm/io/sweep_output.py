"""A sweep's output folder: the manifest, one result file per chunk, resume, the table.

``sweep.json`` records which sweep the folder holds (its fingerprint); each chunk's
rows go to ``chunks/NNNNN.json`` atomically as the chunk finishes, and ``summary.csv``
is written atomically from them once all are there. An interrupted sweep run again
with ``resume`` computes only the chunks without a file.

The command computes in the output folder itself where that holds no finished results
(it is new, empty, or an unfinished sweep); over a finished one it computes in the
sibling ``.NAME.sweep-partial`` and puts that in its place only when the sweep is done,
so that the finished results stay as they were until then (:func:`working_folder`).
"""

from __future__ import annotations

import contextlib
import json
import shutil
from pathlib import Path as FilePath

from scpm._files import atomic_write_text
from scpm.io.sweep_file import Sweep
from scpm.io.sweep_table import finite_row, write_table
from scpm.pipeline import ScenarioError
from scpm.pipeline.sweep_schedule import compute_chunks


def chunk_file(out: FilePath, index: int) -> FilePath:
    """Result file of chunk ``index`` under the output folder ``out``."""
    return FilePath(out) / "chunks" / f"{index:05d}.json"


def write_chunk(out: FilePath, sweep: Sweep, index: int, rows: list[dict]) -> None:
    """Record one chunk's rows atomically (a reader sees the whole chunk or none)."""
    file = chunk_file(out, index)
    file.parent.mkdir(parents=True, exist_ok=True)
    # allow_nan=False: a NaN would make the file JSON no reader accepts; finite_row flags it first
    doc = {"fingerprint": sweep.fingerprint, "chunk": index, "rows": [finite_row(row) for row in rows]}
    atomic_write_text(file, json.dumps(doc, allow_nan=False))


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


def partial_folder(out: FilePath) -> FilePath:
    """Where a sweep computes beside a folder of finished results: ``.NAME.sweep-partial``."""
    out = FilePath(out)
    return out.with_name(f".{out.name}.sweep-partial")


def _fingerprint(folder: FilePath) -> str | None:
    """The fingerprint of the sweep ``folder`` holds (its ``sweep.json``), or None."""
    try:
        return json.loads((folder / "sweep.json").read_text(encoding="utf-8")).get("fingerprint")
    except (OSError, ValueError, AttributeError):
        return None


def working_folder(out: FilePath, sweep: Sweep, *, resume: bool) -> FilePath:
    """The folder this run of ``sweep`` computes its chunks in: ``out`` itself where it is
    new, empty or an unfinished sweep (``sweep.json`` and ``chunks/`` alone), else its
    :func:`partial_folder` (``out`` holds finished results, or another command's).

    With ``resume``, a partial folder of the same sweep is continued, else ``out``'s own
    chunks are; a different sweep in either is refused (``--resume: ...``). Without it, a
    stale partial folder is removed.
    """
    out, partial = FilePath(out), partial_folder(out)
    if resume:
        found = {folder: _fingerprint(folder) for folder in (partial, out)}
        for folder, fingerprint in found.items():
            if fingerprint == sweep.fingerprint:
                return folder
        for folder, fingerprint in found.items():
            if fingerprint is not None:
                raise ScenarioError(
                    f"--resume: {folder} holds a different sweep (edit the sweep file back, or start afresh without --resume)"
                )
    shutil.rmtree(partial, ignore_errors=True)
    # In place only where nothing but an unfinished sweep is there: the chunks never mix
    # with finished results or with the files of another command's run.
    entries = [e.name for e in out.iterdir() if not e.name.startswith(".")] if out.is_dir() else []
    return out if set(entries) <= {"sweep.json", "chunks"} else partial


def finished_chunks(folder: FilePath, sweep: Sweep) -> int:
    """How many chunks of ``sweep`` have their result file in ``folder``."""
    return sum(read_chunk(folder, sweep, i) is not None for i in range(sweep.n_chunks))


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
    # closing: an interrupt while a chunk is written stops the computing of the others now,
    # not when the suspended generator is collected (in threads: the pending chunks are cancelled)
    with bar, contextlib.closing(compute_chunks(sweep, todo, scheduler=scheduler, workers=workers)) as computed:
        for index, rows in computed:
            write_chunk(out, sweep, index, rows)
            bar.update(len(rows))
    rows = collect_rows(out, sweep)
    return write_table(out / "summary.csv", sweep, rows), rows, todo


__all__ = [
    "chunk_file",
    "collect_rows",
    "finished_chunks",
    "partial_folder",
    "prepare_output",
    "read_chunk",
    "run_sweep",
    "working_folder",
    "write_chunk",
]
