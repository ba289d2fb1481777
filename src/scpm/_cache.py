"""Caches that let a fresh process skip JAX's tracing and XLA's compilation.

JAX's persistent compilation cache skips XLA compilation, but every process still
traces and lowers each function, which for the SC flow's nested automatic
differentiation costs seconds. ``cached_jit`` adds the missing half: the first call
with a given (function, scpm source, JAX version, static arguments, pytree structure,
shapes) exports the lowered program with ``jax.export`` and stores it; later processes
deserialise it instead of tracing. Both caches are off until :func:`enable` is called
(the CLI does), so library users get plain ``jax.jit`` unless they opt in.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

import jax

_folder: Path | None = None
_loaded: dict[str, object] = {}
_keys: dict[tuple, str] = {}
_calls: dict[str, object] = {}  # jitted exported programs, for cached_jit's compiler_options


def enable(folder: str | os.PathLike) -> None:
    """Keep compiled programs and exported traces under ``folder``."""
    global _folder
    _folder = Path(folder)
    jax.config.update("jax_compilation_cache_dir", str(_folder / "xla"))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


@functools.cache
def _source_digest() -> str:
    """Digest of scpm's own source: an edit invalidates every exported trace."""
    digest = hashlib.sha256(jax.__version__.encode())
    for file in sorted(Path(__file__).parent.rglob("*.py")):
        digest.update(file.read_bytes())
    return digest.hexdigest()


def cached_jit(fn=None, *, static_argnames: tuple[str, ...] = (), compiler_options: dict | None = None):
    """``jax.jit`` whose traces persist across processes once :func:`enable` is called.

    Positional and keyword arguments are pytrees of arrays, except the keywords named in
    ``static_argnames``, which are static. Anything the export cannot handle falls back to
    the plain jitted function. ``compiler_options`` (XLA options, as for ``jax.jit``)
    apply to both the plain and the exported program.
    """
    if fn is None:
        return functools.partial(cached_jit, static_argnames=static_argnames, compiler_options=compiler_options)
    traced = jax.jit(fn, static_argnames=static_argnames)  # what is exported, and nests in other jits
    jitted = traced if compiler_options is None else jax.jit(fn, static_argnames=static_argnames, compiler_options=compiler_options)

    @functools.wraps(fn)
    def call(*args, **kwargs):
        if compiler_options is not None and any(isinstance(v, jax.core.Tracer) for v in jax.tree_util.tree_leaves((args, kwargs))):
            return traced(*args, **kwargs)  # inside another jit, whose options apply
        if _folder is None:
            return jitted(*args, **kwargs)
        static = {k: v for k, v in kwargs.items() if k in static_argnames}
        dynamic = {k: v for k, v in kwargs.items() if k not in static_argnames}
        leaves, treedef = jax.tree_util.tree_flatten((args, dynamic))
        leaves = [jax.numpy.asarray(leaf) for leaf in leaves]
        shapes = tuple((leaf.shape, str(leaf.dtype)) for leaf in leaves)
        memo = (treedef, shapes, tuple(sorted(static.items())))
        key = _keys.get(memo)
        if key is None:
            signature = repr((fn.__module__, fn.__qualname__, memo))
            key = _keys[memo] = hashlib.sha256((_source_digest() + signature).encode()).hexdigest()[:32]
        exported = _loaded.get(key) or _load_or_export(key, traced, treedef, leaves, static)
        if exported is None:
            return jitted(*args, **kwargs)
        if compiler_options is None:
            return exported.call(*leaves)
        run = _calls.get(key)
        if run is None:
            run = _calls[key] = jax.jit(exported.call, compiler_options=compiler_options)
        return run(*leaves)

    call.lower = jitted.lower
    call.__wrapped__ = fn
    return call


def _load_or_export(key, jitted, treedef, leaves, static):
    from jax import export

    file = _folder / "traces" / f"{key}.bin"
    try:
        if file.exists():
            exported = export.deserialize(bytearray(file.read_bytes()))
        else:
            def flat(*values):
                args, dynamic = jax.tree_util.tree_unflatten(treedef, values)
                return jitted(*args, **dynamic, **static)

            exported = export.export(jax.jit(flat))(*leaves)
            file.parent.mkdir(parents=True, exist_ok=True)
            tmp = file.with_suffix(f".{os.getpid()}.tmp")
            tmp.write_bytes(exported.serialize())
            tmp.replace(file)
    except Exception:  # noqa: BLE001 - an optional speed-up never breaks a run
        return None
    _loaded[key] = exported
    return exported
