"""``scpm sweep SWEEP.toml --out DIR``: a parameter sweep, in-process or on a Dask cluster.

Writes ``DIR/summary.csv`` (one row per run), ``DIR/chunks/*.json`` (per-chunk results,
for ``--resume``), ``DIR/sweep.json`` and ``DIR/summary.png``.
"""

from __future__ import annotations

from pathlib import Path as FilePath

from scpm.commands.common import EXIT_OK


def add_parser(commands) -> None:
    cmd = commands.add_parser("sweep", help="run a parameter sweep (batched SC runs with events and torques)")
    cmd.add_argument("sweep", type=FilePath, help="sweep file (TOML)")
    cmd.add_argument("--out", type=FilePath, required=True, help="folder for summary.csv, summary.png and chunk results")
    cmd.add_argument("--resume", action="store_true", help="keep the finished chunks of an interrupted run of this sweep")
    cmd.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler (tcp://host:port); default: run in-process")
    cmd.add_argument("--workers", type=int, default=1, help="in-process: chunks computed at once, in threads (default 1)")
    cmd.add_argument("--no-progress", action="store_true", help="no progress bar")
    cmd.set_defaults(run=run)


def run(args) -> int:
    from scpm.io.sweep_file import load_sweep
    from scpm.io.sweep_output import run_sweep
    from scpm.pipeline import ScenarioError

    sweep = load_sweep(args.sweep)
    if args.workers < 1:
        raise ScenarioError(f"--workers: expected a positive number, got {args.workers}")
    file, rows, computed = run_sweep(
        sweep, args.out, resume=args.resume, scheduler=args.scheduler, progress=not args.no_progress, workers=args.workers
    )
    from scpm.plotting.sweeps import sweep_figure

    figure = sweep_figure(sweep, rows, args.out / "summary.png")
    failed = sum(row["status"] == "error" for row in rows)
    print(f"{len(rows)} runs ({failed} failed to start) in {sweep.n_chunks} chunks; computed chunks {computed}")
    print(f"wrote {file}, {figure}")
    return EXIT_OK
