"""One atomic file write for every writer of scpm (results, reports, figures, sweeps)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path as FilePath


def temporary_sibling(file: str | os.PathLike) -> FilePath:
    """A temporary name beside ``file``: the same folder (so the rename is atomic) and the
    same suffix (writers such as savefig and ffmpeg choose the format from it)."""
    file = FilePath(file)
    return file.with_name(f".{file.stem}.{os.getpid()}.tmp{file.suffix}")


def atomic_write(file: str | os.PathLike, write: Callable[[FilePath], object]) -> FilePath:
    """Call ``write(tmp)`` to write a temporary sibling of ``file``, then rename it to ``file``.

    A failure or an interrupt leaves ``file`` as it was and no temporary file behind.
    """
    file = FilePath(file)
    tmp = temporary_sibling(file)
    try:
        write(tmp)
        os.replace(tmp, file)
    finally:
        tmp.unlink(missing_ok=True)
    return file


def atomic_write_text(file: str | os.PathLike, text: str) -> FilePath:
    """``file`` with ``text`` (UTF-8), written atomically."""
    return atomic_write(file, lambda tmp: tmp.write_text(text, encoding="utf-8"))
