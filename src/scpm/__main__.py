"""``python -m scpm`` and the ``scpm`` console script."""

import signal
import sys

from scpm.cli import main as _cli_main


def main() -> None:
    if hasattr(signal, "SIGPIPE"):  # `scpm ... | head` ends quietly, as other CLI tools do
        signal.signal(signal.SIGPIPE, signal.SIG_DFL)
    sys.exit(_cli_main())


if __name__ == "__main__":
    main()
