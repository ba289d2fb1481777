"""``python -m scpm``; the ``scpm`` console script enters through ``_scpm_console`` (which
sets the signal handlers before this package is imported) and ends here."""

import os
import signal
import sys


def _exiting(signum: int, frame=None) -> None:
    """SIGINT or SIGTERM once the command is over (its results in place, its lines printed,
    an interrupted one's line included): the process only exits, so it does at once, with
    the signal's code (128 + its number) and what it printed flushed."""
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except Exception:  # noqa: BLE001 - a stream closed or mid-write: exit regardless
            pass
    os._exit(128 + signum)


def main() -> None:
    """``scpm ARGS`` (``sys.argv``): exits with the command's code."""
    from scpm.cli import main as cli_main
    from scpm.errors import EXIT_INTERRUPTED

    if hasattr(signal, "SIGPIPE"):  # `scpm ... | head` ends quietly, as other CLI tools do
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    # Once the command is over a signal only cuts the exit short (_exiting): not the handlers
    # from before the command, whose "nothing written" would no longer be true.
    code = cli_main(then=_exiting)
    if code in EXIT_INTERRUPTED.values():
        # Interrupted: the command has cleaned up and said what it left, so end now. Python's
        # exit would first wait for the threads still at work, whose results nobody takes
        # (the chunks an interrupted `scpm sweep --workers N` had in flight: an XLA
        # computation cannot be stopped midway; a program compiling for later), then
        # finalize modules that a daemon thread may still be importing (matplotlib, for
        # --figure).
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    # python -m scpm: the package is imported by now (a signal during that import gets
    # Python's defaults); the console's handlers cover the rest of the start-up.
    import _scpm_console

    _scpm_console.hold_signals()
    main()
