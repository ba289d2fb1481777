"""What several subcommands share: exit codes, the compilation caches, ``--out``, bundled scenarios.

``--out`` is checked before any work starts (:func:`check_output_folder`,
:func:`check_output_file`): it must name a folder (a file for ``animate``) that can be
created or replaced, and an existing folder may hold only what scpm writes, since the
new result set replaces it as a whole (:func:`result_set`).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path as FilePath

from scpm._files import folder_set
from scpm.errors import EXIT_BAD_INPUT, EXIT_FAILED, EXIT_OK, OutputError

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FAILED",
    "EXIT_OK",
    "RESULT_NAMES",
    "check_output_file",
    "check_output_folder",
    "enable_caches",
    "output_path",
    "result_set",
]

RESULT_NAMES = frozenset(
    {
        "trajectory.npz",
        "trajectory.csv",
        "events.json",
        "trajectory.png",
        "plan.json",
        "plan.png",
        "map.npz",
        "map.png",
        "summary.csv",
        "summary.png",
        "sweep.json",
        "chunks",
        "REPORT.md",
    }
)
"""Every name a command writes into its output folder; a folder holding anything else
(but these, the ``extra`` names of a command and scpm's temporary files) is not replaced."""


M_ARENA_MAX = -8
"""glibc's ``mallopt`` parameter of the number of malloc arenas (malloc.h)."""

MALLOC_ARENAS = 2
"""Arenas of a command's process. glibc gives each thread that allocates its own arena (up
to 8 per core), and XLA's compiler and runtime threads keep theirs, about 45 MB of
resident memory among them after a first run's compilations; two serve a 2-core run's
threads as fast."""


def limit_malloc_arenas(arenas: int = MALLOC_ARENAS) -> None:
    """Cap glibc's malloc arenas for the threads created from now on (``MALLOC_ARENA_MAX``,
    where set, wins); nothing where the C library is not glibc."""
    if "MALLOC_ARENA_MAX" in os.environ:
        return
    try:
        import ctypes

        ctypes.CDLL(None).mallopt(M_ARENA_MAX, arenas)
    except (OSError, AttributeError):  # not glibc (macOS, Windows, musl): their own allocators
        pass


def enable_caches() -> None:
    """Persist compiled programs between runs (``SCPM_CACHE_DIR`` overrides the folder), and
    cap the process's malloc arenas (:func:`limit_malloc_arenas`)."""
    from scpm import _cache

    limit_malloc_arenas()

    folder = os.environ.get("SCPM_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "scpm"
    )
    _cache.enable(folder)


def output_path(text: str) -> FilePath:
    """``--out``'s argparse type: a path, never the empty string (which pathlib reads as ".")."""
    if not text.strip():
        raise argparse.ArgumentTypeError("must name a folder, got an empty string")
    return FilePath(text)


def _is_scpm_file(name: str, extra: Iterable[str]) -> bool:
    # .NAME.PID.tmp[.suffix], .NAME.PID.old and .scpm-probe.*: scpm's own temporary names
    temporary = name.startswith(".") and (".tmp" in name or name.endswith(".old") or name.startswith(".scpm-probe."))
    return name in RESULT_NAMES or name in extra or temporary


def _writable(folder: FilePath) -> str | None:
    """Why nothing can be created in ``folder``, or None. A real probe (a folder made and
    removed), since permission bits say nothing for root, /proc or a read-only mount."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".scpm-probe.", dir=folder))
    except OSError as exc:
        return exc.strerror or str(exc)
    return None


def _creatable(target: FilePath, option: str) -> None:
    """Refuse ``target`` when its nearest existing ancestor is no folder, or not writable."""
    ancestor = target.parent
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{option}: cannot create {target}: {ancestor} is a file, not a folder")
    reason = _writable(ancestor)
    if reason is not None:
        raise OutputError(f"{option}: cannot create {target} in {ancestor} ({reason})")


def check_output_folder(out: FilePath, *, extra: Iterable[str] = (), option: str = "--out") -> FilePath:
    """The folder a command will replace with its result set; raises :class:`OutputError`.

    ``out`` must be creatable, or an existing writable folder that holds only scpm's
    results (:data:`RESULT_NAMES` and ``extra``), and neither the current folder nor
    one that holds it. A symbolic link is followed: the folder it points to is replaced.
    """
    extra = set(extra)
    if not str(out).strip():
        raise OutputError(f"{option}: must name a folder, got an empty string")
    out = FilePath(out)
    if out.is_symlink():
        out = out.resolve()
    absolute = FilePath(os.path.abspath(out))
    if FilePath.cwd().is_relative_to(absolute):
        raise OutputError(f"{option}: {out} is the current folder or holds it; name a folder for the results")
    if not out.exists():
        _creatable(absolute, option)
        return out
    if not out.is_dir():
        raise OutputError(f"{option}: {out} is a file, not a folder")
    foreign = sorted(entry.name for entry in out.iterdir() if not _is_scpm_file(entry.name, extra))
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more" if len(foreign) > 3 else "")
        raise OutputError(
            f"{option}: {out} holds files scpm did not write ({shown}); the results replace the folder "
            "as a whole: name a new or empty folder"
        )
    for folder in (absolute, absolute.parent):  # the new set goes beside it, the old one is emptied
        reason = _writable(folder)
        if reason is not None:
            raise OutputError(f"{option}: cannot replace {out}: nothing can be written in {folder} ({reason})")
    return out


def check_output_file(file: FilePath, *, option: str = "--out") -> FilePath:
    """A file a command will write (atomically): not a folder, its folder creatable; raises :class:`OutputError`."""
    if not str(file).strip():
        raise OutputError(f"{option}: must name a file, got an empty string")
    file = FilePath(file)
    if file.is_dir():
        raise OutputError(f"{option}: {file} is a folder; name the file to write")
    _creatable(FilePath(os.path.abspath(file)), option)
    return file


@contextlib.contextmanager
def result_set(out: FilePath, *, option: str = "--out") -> Iterator[FilePath]:
    """:func:`scpm._files.folder_set` for a command: yields the temporary folder to write
    into; a write that fails (a full disk, a permission) is an :class:`OutputError` that
    says the previous folder is as it was."""
    existed = FilePath(out).exists()
    try:
        with folder_set(out) as tmp:
            yield tmp
    except OSError as exc:
        reason = exc.strerror or str(exc)
        left = f"{out} is as it was" if existed else "nothing written"
        raise OutputError(f"{option}: cannot write the results to {out} ({reason}); {left}") from exc
