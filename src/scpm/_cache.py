"""A cache that lets a fresh process skip JAX's tracing, lowering and XLA's compilation.

JAX's persistent compilation cache skips XLA compilation, but every process still
traces and lowers each function, which for the SC flow's nested automatic
differentiation costs about 0.1 s a program. ``cached_jit`` stores the compiled
executable itself: the first call with a given (function, scpm source, JAX version,
XLA flags, host CPU, static arguments, pytree structure, shapes) compiles the function
and serialises the executable; later processes load it (a few milliseconds) and call
it. The cache is off until :func:`enable` is called (the CLI does), so library users
get plain ``jax.jit`` unless they opt in.
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import contextvars
import functools
import hashlib
import os
import pickle
import platform
import re
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol, cast

import jax
import numpy as np

_folder: Path | None = None
_loaded: collections.OrderedDict[str, object] = collections.OrderedDict()
"""key -> loaded executable (jax.stages.Compiled), None: use plain jit; the most recently used last."""
_pending: dict[str, concurrent.futures.Future] = {}  # key -> a precompile not yet called for
_maps: dict[str, int] = {}  # key -> memory maps its loading added (0 where that cannot be read)

QUICK = {"xla_backend_optimization_level": 0}
"""XLA options of programs that run on a handful of states (event location, the
expansions at DK events, the start state): compiled without LLVM's optimisations, in a
third of the time, where their run time is a small fraction of a run's."""

_short_work: contextvars.ContextVar[bool] = contextvars.ContextVar("scpm_short_work", default=False)


@contextlib.contextmanager
def short_work(enabled: bool = True):
    """Within the block, the programs of ``cached_jit(quick_when_short=True)`` compile with
    :data:`QUICK`'s options (a program of its own): for work of a few thousand states at
    most, whose first run pays mostly for compilation. ``enabled`` False: no change."""
    token = _short_work.set(enabled or _short_work.get())
    try:
        yield
    finally:
        _short_work.reset(token)


MAP_BUDGET = 20_000
"""Memory maps the loaded programs may hold together before the least recently used
stored ones are dropped (and loaded from disk again when next called). XLA:CPU maps the
code and data of every kernel separately, about three maps each: a HEXA torque program
holds about 4 000, and Linux allows a process 65 530 maps by default (vm.max_map_count),
beyond which compilation fails with "Cannot allocate memory"."""


def enable(folder: str | os.PathLike | None) -> None:
    """Keep compiled programs under ``folder``; None stops storing them."""
    global _folder
    _folder = None if folder is None else Path(folder)


def folder() -> Path | None:
    """Where compiled programs are kept, or None when they are not stored."""
    return _folder


def loaded_programs() -> dict[str, int]:
    """Key -> memory maps of each program loaded in this process, the most recently used last."""
    return {key: _maps.get(key, 0) for key in _loaded}


def cancel_precompiles() -> None:
    """Drop the precompiles not yet started (the one compiling finishes): for a process that
    stops, which would otherwise compile its whole queue before it exits."""
    for started in _pending.values():
        started.cancel()
    _pending.clear()


def unload_all() -> None:
    """Forget every loaded program; stored ones load again from their files when next called."""
    cancel_precompiles()
    _loaded.clear()
    _maps.clear()


@functools.cache
def _environment_digest() -> str:
    """What a stored executable depends on besides its function: an edit of scpm's source,
    another JAX, other XLA flags, another backend (a GPU's program does not run on the CPU),
    another CPU (the code is compiled for its features) or another number of usable cores
    (XLA:CPU partitions parallel loops by it)."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    where = f"{jax.default_backend()} {platform.machine()} {cores}"
    digest = hashlib.sha256(f"{jax.__version__} {os.environ.get('XLA_FLAGS', '')} {where}".encode())
    try:
        with open("/proc/cpuinfo", "rb") as fh:
            digest.update(next((line for line in fh if line.startswith(b"flags")), b""))
    except OSError:
        digest.update(platform.processor().encode())
    for file in sorted(Path(__file__).parent.rglob("*.py")):
        digest.update(file.read_bytes())
    return digest.hexdigest()


class _CachedJit(Protocol):
    """What :func:`cached_jit` returns: the function, with the plain jitted one's ``lower``."""

    lower: Callable[..., Any]
    precompile: Callable[..., None]

    def __call__(self, *args: Any, **kwargs: Any) -> Any: ...


def _traced(args, kwargs) -> bool:
    """Whether a call's arguments are tracers of an enclosing trace (jit, vmap, grad)."""
    return any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves((args, kwargs)))


def cached_jit(
    fn=None, *, static_argnames: tuple[str, ...] = (), compiler_options: dict | None = None, quick_when_short: bool = False
):
    """``jax.jit`` whose compiled programs persist across processes once :func:`enable` is called.

    Positional and keyword arguments are pytrees of arrays, except the keywords named in
    ``static_argnames``, which are static. Called inside another ``jit`` it traces like
    ``jax.jit`` (the outer program's options apply). Anything the cache cannot handle
    falls back to the plain jitted function. ``compiler_options`` (XLA options, as for
    ``jax.jit``) apply to the plain and the stored program alike; ``quick_when_short``:
    :data:`QUICK`'s instead within :func:`short_work`.
    """
    if fn is None:
        return functools.partial(
            cached_jit, static_argnames=static_argnames, compiler_options=compiler_options, quick_when_short=quick_when_short
        )
    traced = jax.jit(fn, static_argnames=static_argnames)  # what nests in other jits
    jitted = (
        traced if compiler_options is None else jax.jit(fn, static_argnames=static_argnames, compiler_options=compiler_options)
    )
    quick = jax.jit(fn, static_argnames=static_argnames, compiler_options=QUICK) if quick_when_short else jitted

    keys: dict[tuple, str] = {}  # this function's (pytree, shapes, statics, tier) -> key

    def tier() -> tuple[dict | None, Any]:
        """(XLA options, plain jitted function) of a call now."""
        return (QUICK, quick) if quick_when_short and _short_work.get() else (compiler_options, jitted)

    def prepare(args, kwargs, options):
        """(key, leaves, treedef, static) of a call, or None for a call inside a trace."""
        static = {k: v for k, v in kwargs.items() if k in static_argnames}
        dynamic = {k: v for k, v in kwargs.items() if k not in static_argnames}
        leaves, treedef = jax.tree_util.tree_flatten((args, dynamic))
        if any(isinstance(leaf, jax.core.Tracer) for leaf in leaves):
            return None
        # NumPy arrays go to the executable as they are (it transfers them faster than an
        # eager conversion, which would also compile a program per new shape)
        # (a JAX array passes as it is: jnp.asarray of one costs ~50 us, a call's whole budget)
        leaves = [leaf if isinstance(leaf, (np.ndarray, jax.Array)) else jax.numpy.asarray(leaf) for leaf in leaves]
        shapes = tuple((leaf.shape, leaf.dtype, getattr(leaf, "weak_type", False)) for leaf in leaves)
        memo = (treedef, shapes, tuple(sorted(static.items())))
        key = keys.get((memo, options is QUICK))
        if key is None:
            line = getattr(getattr(fn, "__code__", None), "co_firstlineno", 0)  # tells lambdas of one scope apart
            signature = repr((fn.__module__, fn.__qualname__, line, options, memo))
            key = keys[memo, options is QUICK] = hashlib.sha256((_environment_digest() + signature).encode()).hexdigest()[:32]
        return key, leaves, treedef, static

    @functools.wraps(fn)
    def call(*args, **kwargs):
        options, plain = tier()
        if _folder is None:
            # jax.jit refuses compiler options on a jit nested in another trace
            if options is not None and _traced(args, kwargs):
                return traced(*args, **kwargs)
            return plain(*args, **kwargs)
        prepared = prepare(args, kwargs, options)
        if prepared is None:
            return traced(*args, **kwargs)
        key, leaves, treedef, static = prepared
        if key in _loaded:
            _loaded.move_to_end(key)
        else:
            before = _map_count()
            started = _pending.pop(key, None)
            if started is not None and not started.cancel():
                _loaded[key] = started.result()  # compiling in the background: wait for it
            else:
                _loaded[key] = _load_or_compile(key, traced, treedef, leaves, static, options)
            _maps[key] = max(_map_count() - before, 0)
            _drop_least_recent(_folder)
        compiled = _loaded[key]
        if compiled is None:
            return plain(*args, **kwargs)
        try:
            return compiled(*leaves)
        except jax.errors.JaxRuntimeError:
            # A stored program that does not run (a truncated or foreign file): drop it.
            _loaded[key] = None
            (_folder / "programs" / f"{key}.bin").unlink(missing_ok=True)
            return plain(*args, **kwargs)

    def precompile(*args, **kwargs) -> None:
        """Start loading or compiling the program of a call with these arguments (their
        shapes and static values) in a background thread, so that it is ready, or nearer
        ready, when the call comes. Only with the cache enabled; otherwise nothing."""
        if _folder is None:
            return
        options, _ = tier()
        prepared = prepare(args, kwargs, options)
        if prepared is None or prepared[0] in _loaded or prepared[0] in _pending:
            return
        key, leaves, treedef, static = prepared
        _pending[key] = _compiler().submit(_load_or_compile, key, traced, treedef, leaves, static, options)

    cached = cast(_CachedJit, call)
    cached.lower = jitted.lower
    cached.precompile = precompile
    call.__wrapped__ = fn
    return cached


@functools.cache
def _compiler() -> concurrent.futures.ThreadPoolExecutor:
    """The one background thread of :func:`cached_jit`'s ``precompile``: XLA compiles
    without holding the GIL, so on a machine of two cores one compilation runs beside the
    main thread's tracing and computing."""
    return concurrent.futures.ThreadPoolExecutor(max_workers=1, thread_name_prefix="scpm-compile")


def _map_count() -> int:
    """Memory maps of this process (Linux), else 0."""
    try:
        with open("/proc/self/maps", "rb") as fh:
            return sum(1 for _ in fh)
    except OSError:
        return 0


def _drop_least_recent(folder: Path) -> None:
    """Drop loaded programs, least recently used first, until they hold at most
    ``MAP_BUDGET`` maps; only stored ones (under ``folder``: a reload is a file read, not
    a compilation), never the newest."""
    held = sum(_maps.get(key, 0) for key in _loaded)
    for key in list(_loaded)[:-1]:
        if held <= MAP_BUDGET:
            break
        if _loaded[key] is not None and (folder / "programs" / f"{key}.bin").exists():
            del _loaded[key]
            held -= _maps.pop(key, 0)


@functools.cache
def _lapack_ready() -> bool:
    """Initialise jaxlib's LAPACK kernels, which a process otherwise does when it first
    lowers a LAPACK call: a loaded executable that calls them before would jump to a null
    pointer (a segfault, e.g. the HEXA's 6 x 6 determinants)."""
    try:
        from jax._src.lib import lapack

        lapack._lapack.initialize()
        return True
    except Exception:  # noqa: BLE001 - another jaxlib: such programs are just not stored
        return False


def _custom_calls(compiled) -> set[str]:
    """The custom-call targets of a compiled program (e.g. ``lapack_dgetrf_ffi``)."""
    return set(re.findall(r'custom_call_target="([^"]+)"', compiled.as_text()))


def _storable(targets: set[str]) -> bool:
    """Whether a loaded copy of a program with these custom calls can run in a fresh
    process: no custom calls but LAPACK's, and those only once ``_lapack_ready``."""
    return all(t.startswith("lapack_") for t in targets) and (not targets or _lapack_ready())


def _load_or_compile(key, traced, treedef, leaves, static, compiler_options):
    """The stored program under ``key``, else a fresh compilation (stored for the next
    process); None where neither works, so that the caller falls back to plain jit."""
    from jax.experimental import serialize_executable

    file = _folder / "programs" / f"{key}.bin"
    if file.exists():
        try:
            uses_lapack, payload = pickle.loads(file.read_bytes())
            if uses_lapack:  # only then: initialising LAPACK imports SciPy's (~0.1 s of a warm run)
                _lapack_ready()
            return serialize_executable.deserialize_and_load(*payload)
        except Exception:  # noqa: BLE001 - a damaged file: compile afresh below
            file.unlink(missing_ok=True)

    def flat(*values):
        args, dynamic = jax.tree_util.tree_unflatten(treedef, values)
        return traced(*args, **dynamic, **static)

    flat.__name__ = flat.__qualname__ = getattr(traced, "__name__", "flat")  # the program's name in JAX's logs and profiles

    try:
        compiled = jax.jit(flat, compiler_options=compiler_options).lower(*leaves).compile()
    except Exception:  # noqa: BLE001 - an optional speed-up never breaks a run
        return None
    try:
        targets = _custom_calls(compiled)
        if not _storable(targets):
            return compiled
        file.parent.mkdir(parents=True, exist_ok=True)
        tmp = file.with_suffix(f".{os.getpid()}.{threading.get_ident()}.tmp")
        tmp.write_bytes(pickle.dumps((bool(targets), serialize_executable.serialize(compiled))))
        tmp.replace(file)  # atomic: a concurrent process never reads half a file
    except Exception:  # noqa: BLE001 - not storable (or a read-only cache): still use it here
        pass
    return compiled
