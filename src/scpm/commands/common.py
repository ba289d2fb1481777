"""What several subcommands share: exit codes, the compilation caches, bundled scenarios."""

from __future__ import annotations

import os

EXIT_OK = 0
EXIT_FAILED = 1
"""The run went through but did not reach its goal (the simulation turned non-finite)."""
EXIT_BAD_INPUT = 2


def enable_caches() -> None:
    """Persist compiled programs between runs (``SCPM_CACHE_DIR`` overrides the folder)."""
    from scpm import _cache

    folder = os.environ.get("SCPM_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "scpm"
    )
    _cache.enable(folder)
