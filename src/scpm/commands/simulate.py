"""``scpm simulate SCENARIO --out DIR``: trajectory, events and (optionally) a figure."""

from __future__ import annotations

import importlib
import threading
import time
from pathlib import Path as FilePath

from scpm._files import relocated
from scpm.commands.common import EXIT_FAILED, EXIT_OK, check_output_folder, output_path, result_set


def add_parser(commands) -> None:
    sim = commands.add_parser("simulate", help="simulate a scenario file and write its trajectory and events")
    sim.add_argument("scenario", type=FilePath, help="scenario file (TOML)")
    sim.add_argument("--out", type=output_path, required=True, help="folder for trajectory.npz, trajectory.csv, events.json")
    sim.add_argument("--go-on", action="store_true", help="do not stop at a stationary point")
    sim.add_argument("--figure", action="store_true", help="also draw trajectory.png")
    sim.set_defaults(run=run)


def run(args) -> int:
    return simulate_and_write(args.scenario, args.out, go_on=args.go_on, figure=args.figure)


def simulate_and_write(scenario_file: FilePath, out: FilePath, *, go_on: bool, figure: bool) -> int:
    """Load, simulate, write the results (and the figure) as one set into ``out``, print the event table.

    The samples go to the files block by block as they are computed
    (:func:`scpm.pipeline.stream_scenario`, :class:`scpm.io.results.TrajectoryWriter`);
    only the figure keeps them all.
    """
    from scpm.io.results import TrajectoryWriter, format_events
    from scpm.io.scenario import load_scenario
    from scpm.pipeline import stream_scenario
    from scpm.sc.simulate import KeptSamples

    out = check_output_folder(out)
    if figure:
        # matplotlib's import (~0.6 s) overlaps the simulation, which mostly runs in XLA
        # with the GIL released.
        plotting = threading.Thread(target=importlib.import_module, args=("scpm.plotting",), daemon=True)
        plotting.start()
    scenario = load_scenario(scenario_file)
    kept = KeptSamples() if figure else None
    with result_set(out) as folder:
        with TrajectoryWriter(folder, mechanism=scenario.mechanism) as writer:

            def consume(first, total, arrays):
                writer(first, total, arrays)
                if kept is not None:
                    kept(first, total, arrays)

            started = time.perf_counter()
            run = stream_scenario(scenario, consume, stop_at_stationary=False if go_on else None)
            elapsed = time.perf_counter() - started - writer.seconds  # the run's own time, not the writing's
            files = writer.finish(run.events)
        if kept is not None:
            plotting.join()
            from scpm.plotting import trajectory_figure

            files["trajectory.png"] = trajectory_figure(
                run.result(kept.arrays),
                scenario.mechanism,
                scenario.path,
                folder / "trajectory.png",
                title=f"{scenario.name}: {run.message}",
            )
    files = relocated(files, folder, out)
    print(format_events(run, mechanism=scenario.mechanism))
    print(
        f"\n{len(run.t)} samples over {run.t[-1]:.2f} s in {elapsed:.2f} s; "
        f"max closure residual {run.max_residual:.1e}. {run.message}"
    )
    print("wrote " + ", ".join(str(f) for f in files.values()))
    return EXIT_OK if run.success else EXIT_FAILED
