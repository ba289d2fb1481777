"""Command-line interface: the parser, built from the subcommand modules in ``scpm.commands``."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from scpm.commands.common import EXIT_BAD_INPUT, enable_caches

COMMANDS = ("simulate", "demo", "reproduce", "animate", "plan", "map", "sweep")
"""Subcommands, in the order ``scpm --help`` lists them; each is ``scpm.commands.<name>``."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="scpm",
        description="Parallel manipulators under the singularity-consistent (SC) parameterization.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"scpm.commands.{name}").add_parser(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    # The commands write figures to files: matplotlib's file backend, chosen here and not
    # by scpm.plotting, which leaves a library user's backend as it is.
    os.environ["MPLBACKEND"] = "Agg"
    args = build_parser().parse_args(argv)
    from scpm.pipeline import ScenarioError

    enable_caches()
    try:
        return args.run(args)
    except ScenarioError as exc:
        print(f"scpm: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
