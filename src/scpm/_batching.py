"""How a compiled program maps a function over a batch: the runs of a sweep, the queries of
the root finder, the points of a singularity map.

On a CPU, ``lax.map`` runs one item after the other, each in its own native loop: a run or
a query whose loop ends early does not wait for the slowest of its batch, and the loops'
intermediates stay in cache. On a GPU (or any accelerator) the same loop runs one item per
step on a device built for thousands of lanes, so there ``vmap`` computes the batch at
once (a while loop then runs as long as its slowest lane). The choice is made when a
program is traced, from the backend JAX uses, or from ``SCPM_BATCHING`` (``map`` or
``vmap``) to time one against the other (``benchmarks/sweep_throughput.py --batching``).
A program's results are the same either way, to round-off.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import jax

from scpm.errors import ArgumentError

MODES = ("map", "vmap")
"""``map``: ``lax.map``, one item after the other; ``vmap``: the batch at once."""

ENVIRONMENT = "SCPM_BATCHING"


def default_batching() -> str:
    """``SCPM_BATCHING`` where set, else ``map`` on a CPU and ``vmap`` on an accelerator."""
    chosen = os.environ.get(ENVIRONMENT, "").strip()
    if chosen:
        return check_batching(chosen, ENVIRONMENT)
    return "map" if jax.default_backend() == "cpu" else "vmap"


def check_batching(mode: str, field: str = "batching") -> str:
    """``mode`` if it is one of :data:`MODES`, else an ArgumentError naming ``field``."""
    if mode not in MODES:
        raise ArgumentError(f"{field}: expected one of {', '.join(MODES)}, got {mode!r}")
    return mode


def over_batch(fn: Callable[[Any], Any], items: Any, batching: str) -> Any:
    """``fn`` over the leading axis of the pytree ``items``, stacked as ``jax.vmap(fn)(items)``
    gives it, by ``lax.map`` or ``vmap`` as ``batching`` says (:data:`MODES`)."""
    if check_batching(batching) == "vmap":
        return jax.vmap(fn)(items)
    return jax.lax.map(fn, items)


__all__ = ["ENVIRONMENT", "MODES", "check_batching", "default_batching", "over_batch"]
