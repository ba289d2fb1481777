"""``scpm sweep SWEEP.toml --out DIR``: a parameter sweep, in-process or on a Dask cluster.

Writes ``DIR/summary.csv`` (one row per run), ``DIR/chunks/*.json`` (per-chunk results,
for ``--resume``), ``DIR/sweep.json`` and ``DIR/summary.png``. Over a folder of finished
results the sweep computes in ``.DIR.sweep-partial`` beside it and replaces ``DIR`` when
done (:func:`scpm.io.sweep_output.working_folder`); an interrupt keeps the finished
chunks for ``--resume`` and says where they are. With ``--workers N`` an interrupt ends
the command at once: the chunks not started are cancelled, and the ones in flight (an
XLA computation cannot be stopped midway) are abandoned, their rows not written.
"""

from __future__ import annotations

import shutil
from pathlib import Path as FilePath

from scpm.commands.common import EXIT_OK, check_output_folder, output_path


def add_parser(commands) -> None:
    cmd = commands.add_parser("sweep", help="run a parameter sweep (batched SC runs with events and torques)")
    cmd.add_argument("sweep", type=FilePath, help="sweep file (TOML)")
    cmd.add_argument("--out", type=output_path, required=True, help="folder for summary.csv, summary.png and chunk results")
    cmd.add_argument("--resume", action="store_true", help="keep the finished chunks of an interrupted run of this sweep")
    cmd.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler (tcp://host:port); default: run in-process")
    cmd.add_argument("--workers", type=int, default=1, help="in-process: chunks computed at once, in threads (default 1)")
    cmd.add_argument("--no-progress", action="store_true", help="no progress bar")
    cmd.set_defaults(run=run)


def run(args) -> int:
    from scpm._files import deferred_interrupts, held_interrupts, recover, replace_folder
    from scpm.errors import Interrupted, OutputError
    from scpm.io.sweep_file import load_sweep
    from scpm.io.sweep_output import run_sweep, working_folder
    from scpm.pipeline import ScenarioError

    out = check_output_folder(args.out)
    if args.workers < 1:
        raise ScenarioError(f"--workers: expected a positive number, got {args.workers}")
    sweep = load_sweep(args.sweep)
    recover(out)
    work = working_folder(out, sweep, resume=args.resume)
    existed = work.exists()
    try:
        file, rows, computed = run_sweep(
            sweep, work, resume=args.resume, scheduler=args.scheduler, progress=not args.no_progress, workers=args.workers
        )
        from scpm.plotting.sweeps import sweep_figure

        figure = sweep_figure(sweep, rows, work / "summary.png")
        if work != out:
            with deferred_interrupts():
                replace_folder(work, out)
            file, figure = out / file.name, out / figure.name
    except KeyboardInterrupt as exc:
        interrupted = exc if isinstance(exc, Interrupted) else Interrupted()
        with held_interrupts():  # a second signal while the chunks are counted is the same interrupt
            interrupted.note = _kept(work, out, sweep, existed)
        raise interrupted from None
    except OSError as exc:
        raise OutputError(f"--out: cannot write the sweep's results to {work} ({exc.strerror or exc})") from exc
    failed = sum(row["status"] == "error" for row in rows)
    print(f"{len(rows)} runs ({failed} failed to start) in {sweep.n_chunks} chunks; computed chunks {computed}")
    print(f"wrote {file}, {figure}")
    return EXIT_OK


def _kept(work: FilePath, out: FilePath, sweep, existed: bool) -> str:
    """What an interrupt leaves: the finished chunks for --resume, or nothing (a folder
    this run created and nothing finished in it is removed)."""
    from scpm._files import deferred_interrupts
    from scpm.io.sweep_output import finished_chunks

    done = finished_chunks(work, sweep) if work.exists() else 0
    unchanged = f"; {out} is as it was" if work != out and out.exists() else ""
    if done == 0 and not existed:
        with deferred_interrupts():
            shutil.rmtree(work, ignore_errors=True)
        return f"nothing written{unchanged}"
    return f"{done} of {sweep.n_chunks} chunks are kept in {work}: run the same command with --resume to continue{unchanged}"
