"""Command-line interface: parse, call the library, write files. No science here."""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import threading
import time
from importlib import resources
from pathlib import Path as FilePath

EXIT_BAD_INPUT = 2


def _enable_caches() -> None:
    """Persist traced and compiled programs between runs (``SCPM_CACHE_DIR`` overrides the folder)."""
    from scpm import _cache

    folder = os.environ.get("SCPM_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "scpm"
    )
    _cache.enable(folder)


def bundled_scenario(name: str) -> FilePath:
    """Path of a scenario file shipped with scpm (``scpm/scenarios/NAME.toml``)."""
    return FilePath(str(resources.files("scpm") / "scenarios" / f"{name}.toml"))


def _simulate_and_write(scenario_file: FilePath, out: FilePath, *, go_on: bool, figure: bool) -> int:
    from scpm.io.results import format_events, write_results
    from scpm.io.scenario import load_scenario, run_scenario

    if figure:
        # matplotlib's import (~0.6 s) overlaps the simulation, which mostly runs in XLA
        # with the GIL released.
        plotting = threading.Thread(target=importlib.import_module, args=("scpm.plotting",), daemon=True)
        plotting.start()
    scenario = load_scenario(scenario_file)
    started = time.perf_counter()
    result = run_scenario(scenario, stop_at_stationary=False if go_on else None)
    elapsed = time.perf_counter() - started
    files = write_results(result, out)
    if figure:
        plotting.join()
        from scpm.plotting import trajectory_figure

        files["trajectory.png"] = trajectory_figure(
            result, scenario.mechanism, scenario.path, out / "trajectory.png", title=f"{scenario.name}: {result.message}"
        )
    print(format_events(result))
    print(
        f"\n{len(result.t)} samples over {result.t[-1]:.2f} s in {elapsed:.2f} s; "
        f"max closure residual {result['residual'].max():.1e}. {result.message}"
    )
    print("wrote " + ", ".join(str(f) for f in files.values()))
    return 0 if result.success else 1


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="scpm",
        description="Parallel manipulators under the singularity-consistent (SC) parameterization.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = commands.add_parser("simulate", help="simulate a scenario file and write its trajectory and events")
    sim.add_argument("scenario", type=FilePath, help="scenario file (TOML)")
    sim.add_argument("--out", type=FilePath, required=True, help="folder for trajectory.npz, trajectory.csv, events.json")
    sim.add_argument("--go-on", action="store_true", help="do not stop at a stationary point")
    sim.add_argument("--figure", action="store_true", help="also draw trajectory.png")

    demo = commands.add_parser("demo", help="run the bundled five-bar example and draw its figure")
    demo.add_argument("--out", type=FilePath, default=FilePath("scpm-demo"), help="output folder (default: scpm-demo)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from scpm.io.scenario import ScenarioError

    _enable_caches()
    try:
        if args.command == "simulate":
            return _simulate_and_write(args.scenario, args.out, go_on=args.go_on, figure=args.figure)
        if args.command == "demo":
            return _simulate_and_write(bundled_scenario("demo"), args.out, go_on=False, figure=True)
    except ScenarioError as exc:
        print(f"scpm: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    return EXIT_BAD_INPUT
