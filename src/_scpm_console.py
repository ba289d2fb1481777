"""The ``scpm`` console script's entry point: SIGINT and SIGTERM end it with the CLI's one
line from its first moment on.

A top-level module, outside the ``scpm`` package, on purpose: the console script runs
``from <module> import main``, and for any module of the package Python first runs
``scpm/__init__.py``, whose import of JAX takes about a second, before a line of that
module could set a handler. A signal there gave a ``KeyboardInterrupt`` traceback (or
was swallowed by a callback of JAX's, and the command ran on), and SIGTERM killed the
process with no line. This module imports only the standard library's ``os`` and
``signal``; :func:`main` sets the handlers, then imports the package. The package itself
is unchanged for library users (importing it still enables float64 at once).

Before the command starts nothing has been written, so a signal then writes
``scpm: interrupted; nothing written`` and ends the process at once (``os._exit``: an
exception raised in the middle of importing JAX's extension modules would leave them
half initialised, with nothing of them worth cleaning up). From the moment the command
starts :func:`scpm.cli.main` has its own handlers, which say what was left on disk.

What no entry point can cover is the interpreter's own start-up before it runs this
module (``site`` and the ``.pth`` files of the environment: 0.1-0.3 s on a busy machine),
where Python's defaults apply.
"""

import os
import signal

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _before_the_command(signum: int, frame=None) -> None:
    """SIGINT or SIGTERM before the command has started: one line, exit 128 + the signal's number."""
    os.write(2, b"scpm: interrupted; nothing written\n")
    os._exit(128 + signum)


def hold_signals() -> None:
    """Until :func:`scpm.cli.main` sets its own, SIGINT and SIGTERM end the process with
    ``scpm: interrupted; nothing written`` and exit 130 or 143."""
    for sig in _SIGNALS:
        signal.signal(sig, _before_the_command)


def main() -> None:
    """The ``scpm`` console script: ``scpm ARGS`` (exits with the command's code)."""
    hold_signals()
    from scpm.__main__ import main as console  # scpm/__init__.py, JAX: about a second

    console()
