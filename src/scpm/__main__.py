"""``python -m scpm`` and the ``scpm`` console script."""

import sys

from scpm.cli import main as _cli_main


def main() -> None:
    sys.exit(_cli_main())


if __name__ == "__main__":
    main()
