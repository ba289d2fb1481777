"""Command-line interface: the parser, built from the subcommand modules in ``scpm.commands``,
and the one error boundary of the commands.

A user-facing error (:class:`scpm.errors.ScpmError`) is printed as one line,
``scpm: error: MESSAGE``, with its exit code (2: bad input, 1: a result refused); a
command-line syntax error likewise, as ``scpm COMMAND: error: ...``. SIGINT and SIGTERM
end a command with one line, ``scpm: interrupted; ...`` (what was left on disk), and
exit 130 or 143. Any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import signal
import sys
import threading
from collections.abc import Iterator

from scpm.commands.common import EXIT_BAD_INPUT, enable_caches
from scpm.errors import ScpmError

COMMANDS = ("simulate", "demo", "reproduce", "animate", "plan", "map", "sweep")
"""Subcommands, in the order ``scpm --help`` lists them; each is ``scpm.commands.<name>``."""


class _Parser(argparse.ArgumentParser):
    """argparse with its errors on one line (the usage is one ``--help`` away)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="scpm",
        description="Parallel manipulators under the singularity-consistent (SC) parameterization.",
    )
    commands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        importlib.import_module(f"scpm.commands.{name}").add_parser(commands)
    return parser


@contextlib.contextmanager
def _signals_raise(then=None) -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`scpm.errors.Interrupted` (held over the renames of a
    result set, :func:`scpm._files.deferred_interrupts`) while a command runs; afterwards
    the handler ``then`` takes over (default: the handlers from before). A signal that
    arrives while the handlers are swapped goes to the ones in place after the swap
    (:func:`scpm._files.handed_over`); one at the first swap raises out of the ``with``.
    One that Python would swallow (raised in a gc callback) is sent again
    (:func:`scpm._files.resend_swallowed`). Only the main thread can set handlers:
    elsewhere (a command called from a thread) the signals keep theirs."""
    from scpm import _files

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    unraisable = sys.unraisablehook

    def resend_swallowed(report) -> None:  # an interrupt raised in a gc callback: sent again, not lost
        if not _files.resend_swallowed(report):
            unraisable(report)

    sys.unraisablehook = resend_swallowed
    previous = {}
    try:
        with _files.handed_over():
            for sig in (signal.SIGINT, signal.SIGTERM):
                previous[sig] = signal.signal(sig, _files.interrupt)
        yield
    finally:
        with _files.handed_over():
            for sig, handler in previous.items():
                signal.signal(sig, handler if then is None else then)
        sys.unraisablehook = unraisable


def main(argv: list[str] | None = None, *, then=None) -> int:
    """Run ``scpm ARGV`` and return its exit code (0 done, 1 goal not reached, 2 bad input,
    130 / 143 interrupted by SIGINT / SIGTERM).

    ``then``: the handler of SIGINT and SIGTERM once the command is over (a
    :func:`signal.signal` handler; default: the ones it found). The console script passes its
    own: the handlers it found there are for the moments before a command.
    """
    # The commands write figures to files: matplotlib's file backend, chosen here and not
    # by scpm.plotting, which leaves a library user's backend as it is.
    os.environ["MPLBACKEND"] = "Agg"
    code = None
    try:
        with _signals_raise(then):
            code = _command(argv)
    except KeyboardInterrupt as exc:
        if code is not None:  # the command was over: the signal came as the handlers were handed back, theirs to handle
            raise
        return _interrupted(exc)  # at the first swap of the handlers, before the command started
    return code


def _command(argv: list[str] | None) -> int:
    """Parse ``argv`` and run the command: its exit code, a user-facing error or an interrupt as one line."""
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as exc:  # --help, or a syntax error already printed
            return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
        enable_caches()
        return args.run(args)
    except ScpmError as exc:
        print(f"scpm: error: {exc.one_line()}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        return _interrupted(exc)


def _interrupted(exc: KeyboardInterrupt) -> int:
    """Print ``scpm: interrupted; NOTE`` and return the exit code of the signal. A second
    signal while the line is printed is the same interrupt (not a traceback)."""
    from scpm import _cache, _files
    from scpm.errors import Interrupted

    _cache.cancel_precompiles()  # the exit would otherwise wait for the programs queued for later
    interrupted = exc if isinstance(exc, Interrupted) else Interrupted(signal.SIGINT)
    with _files.held_interrupts():
        print(f"scpm: interrupted; {interrupted.note}", file=sys.stderr)
    return interrupted.exit_code
