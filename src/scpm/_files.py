"""Writing files and folders all or nothing: atomic files, atomic result sets, interrupts held over the renames.

A file is written under a temporary sibling name and renamed over the target
(:func:`atomic_write`). A command's result set, a folder of several files, is written
into a temporary sibling folder that replaces the old folder in one step when complete
(:func:`folder_set`), so stale files of an earlier run never mix with new ones and a
failure leaves the previous folder as it was. The CLI's handler of SIGINT and SIGTERM
(:func:`interrupt`) holds a signal that arrives while the renames or the clean-up run
(:func:`deferred_interrupts`) and raises it as :class:`scpm.errors.Interrupted` after
them. A signal that lands where Python swallows the exception (a gc callback) is sent
again (:func:`resend_swallowed`).
"""

from __future__ import annotations

import contextlib
import os
import re
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path as FilePath

from scpm.errors import Interrupted

_deferring = 0
_pending: int | None = None


def interrupt(signum: int, frame=None) -> None:
    """Signal handler (SIGINT, SIGTERM): raise :class:`Interrupted`, or, inside
    :func:`deferred_interrupts`, hold the signal until the section ends."""
    global _pending
    if _deferring:
        _pending = signum
        return
    raise Interrupted(signum)


def resend_swallowed(unraisable) -> bool:
    """For ``sys.unraisablehook``: an :class:`Interrupted` (any ``KeyboardInterrupt``) that
    :func:`interrupt` raised where Python cannot pass it on, and would only print it as
    "Exception ignored in ..." and carry on (the signal landed in a gc callback, such as
    JAX's ``_xla_gc_callback``, or in a ``__del__``), is sent again 10 ms later from
    another thread, to land in code that can raise it. True where it was one (nothing is
    printed), False for the previous hook to report."""
    if not (isinstance(unraisable.exc_type, type) and issubclass(unraisable.exc_type, KeyboardInterrupt)):
        return False
    signum = getattr(unraisable.exc_value, "signum", signal.SIGINT)

    def resend() -> None:
        time.sleep(0.01)  # the gc pass or the finalizer is over by then
        os.kill(os.getpid(), signum)

    # a daemon: a process that ends meanwhile does not wait for it
    threading.Thread(target=resend, name="scpm-resend-signal", daemon=True).start()
    return True


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """A section that :func:`interrupt` does not break into: a signal that arrives within
    it is raised when it ends (nested sections: when the outermost ends)."""
    global _deferring, _pending
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
        if not _deferring and _pending is not None:
            signum, _pending = _pending, None
            raise Interrupted(signum)


@contextlib.contextmanager
def held_interrupts() -> Iterator[list[int]]:
    """A section that :func:`interrupt` does not break into and that raises nothing after:
    the signal that arrived within it, if any, is in the yielded list when it ends, for
    the caller to act on (one that is already handling an interrupt takes a second one as
    the same)."""
    global _deferring, _pending
    held: list[int] = []
    outer, _pending = _pending, None  # an enclosing section's signal stays that section's
    _deferring += 1
    try:
        yield held
    finally:
        _deferring -= 1
        if _pending is not None:
            held.append(_pending)
        _pending = outer


@contextlib.contextmanager
def handed_over() -> Iterator[None]:
    """A section that swaps signal handlers: a SIGINT or SIGTERM that :func:`interrupt`
    receives within it is sent again when it ends, to whichever handler is in place then
    (:func:`signal.raise_signal`), so that none is lost or goes to a handler on its way out."""
    with held_interrupts() as held:
        yield
    for signum in held:
        signal.raise_signal(signum)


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
        with deferred_interrupts():
            tmp.unlink(missing_ok=True)
    return file


def atomic_write_text(file: str | os.PathLike, text: str) -> FilePath:
    """``file`` with ``text`` (UTF-8), written atomically."""
    return atomic_write(file, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def _sibling(folder: FilePath, kind: str, pid: int | None = None) -> FilePath:
    """``.NAME.PID.tmp`` (a set being written) or ``.NAME.PID.old`` (the set it replaces) beside ``folder``."""
    return folder.with_name(f".{folder.name}.{os.getpid() if pid is None else pid}.{kind}")


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # someone else's process: alive
        return True
    return True


def recover(folder: str | os.PathLike) -> None:
    """Clean up after a run killed outright (SIGKILL, power loss) while it wrote ``folder``.

    Temporary sets (``.NAME.PID.tmp``) of processes that no longer run are removed; where
    ``folder`` itself is missing (the run died between its two renames) the previous set
    it had moved aside (``.NAME.PID.old``) is put back.
    """
    folder = FilePath(folder)
    if not folder.parent.is_dir():
        return
    pattern = re.compile(rf"^\.{re.escape(folder.name)}\.(\d+)\.(tmp|old)$")
    for entry in sorted(folder.parent.iterdir()):
        match = pattern.match(entry.name)
        if match is None or (int(match[1]) != os.getpid() and _pid_alive(int(match[1]))):
            continue  # not ours to touch: another live run's set
        if match[2] == "old" and not folder.exists():
            os.rename(entry, folder)
        else:
            _remove(entry)


def _remove(path: FilePath) -> None:
    """Remove a folder tree, or a file or link (rmtree refuses links), ignoring what is gone."""
    if path.is_symlink() or path.is_file():
        path.unlink(missing_ok=True)
    else:
        shutil.rmtree(path, ignore_errors=True)


def _make_parents(folder: FilePath) -> list[FilePath]:
    """Create ``folder`` and its missing ancestors; returns those created, outermost first."""
    missing = []
    while not folder.exists():
        missing.append(folder)
        folder = folder.parent
    for created in reversed(missing):
        created.mkdir()
    return missing[::-1]


def replace_folder(new: FilePath, folder: FilePath) -> None:
    """Put the folder ``new`` in the place of ``folder`` (which may be missing), by renames
    within one parent: ``folder`` -> ``.NAME.PID.old``, ``new`` -> ``folder``, then the old
    one is removed. A failed rename puts the old folder back."""
    if not (folder.exists() or folder.is_symlink()):
        os.rename(new, folder)
        return
    backup = _sibling(folder, "old")
    _remove(backup)
    os.rename(folder, backup)
    try:
        os.rename(new, folder)
    except BaseException:
        os.rename(backup, folder)
        raise
    _remove(backup)


@contextlib.contextmanager
def folder_set(folder: str | os.PathLike) -> Iterator[FilePath]:
    """Write a result set: yields an empty temporary sibling of ``folder`` to write into,
    which replaces ``folder`` as a whole when the block completes.

    On an error or an interrupt the temporary folder is removed, with any parents of
    ``folder`` this call created, and ``folder`` is left as it was. The renames and the
    clean-up run with interrupts held (:func:`deferred_interrupts`).
    """
    folder = FilePath(folder)
    recover(folder)
    created = _make_parents(folder.parent)
    tmp = _sibling(folder, "tmp")
    try:
        with deferred_interrupts():
            tmp.mkdir()
        yield tmp
        with deferred_interrupts():
            replace_folder(tmp, folder)
    except Interrupted as exc:
        if not tmp.exists():  # held over the renames: the set is in place, whole
            exc.note = f"the results were written to {folder} in full before it"
            raise
        _discard(tmp, created)
        raise
    except BaseException:
        _discard(tmp, created)
        raise


def _discard(tmp: FilePath, created: list[FilePath]) -> None:
    """Remove a temporary set and the parent folders :func:`folder_set` created for it."""
    with deferred_interrupts():
        shutil.rmtree(tmp, ignore_errors=True)
        for parent in reversed(created):
            with contextlib.suppress(OSError):
                parent.rmdir()


def relocated(files: dict[str, FilePath], tmp: FilePath, folder: FilePath) -> dict[str, FilePath]:
    """The paths ``files`` (written under ``tmp`` of :func:`folder_set`) will have under ``folder``."""
    return {name: FilePath(folder) / FilePath(path).relative_to(tmp) for name, path in files.items()}
