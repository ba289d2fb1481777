"""Checks of :func:`scpm.simulate`'s arguments, before anything is traced, compiled or allocated.

Each failed check raises :class:`scpm.errors.ArgumentError` (a ``ValueError``) whose
message starts with the argument's name, or :class:`scpm.errors.LimitError` for a run
beyond a work limit, with the estimate in the message. The limits are module-level
:class:`Limit` objects; an environment variable overrides each, read at every check:

======================  ==========================  =========  =======================================
limit                   environment variable        default    what it bounds
======================  ==========================  =========  =======================================
:data:`MAX_SAMPLES`     ``SCPM_MAX_SAMPLES``        1e7        samples of one run, duration / step + 1
:data:`MAX_MEMORY_MB`   ``SCPM_MAX_MEMORY_MB``      4096       estimated memory of one request [MB]
:data:`MAX_CORRECTION`  ``SCPM_MAX_CORRECTION``     20         closure projections per step (unrolled)
======================  ==========================  =========  =======================================

A start state must lie on the closure h(q) = 0: its first-order distance from it,
max_i |h_i(q0)| / |row_i of D_q h(q0)| (what one Gauss-Newton projection would move it,
in q's own units: path units, rad or m), may be at most :data:`CLOSURE_TOLERANCE`
times max(1, max |q0|).
"""

from __future__ import annotations

import dataclasses
import math
import os
from typing import Any

import jax.numpy as jnp
import numpy as np

from scpm._cache import QUICK, cached_jit
from scpm.errors import ArgumentError, LimitError
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.sc.nullspace import closure_and_jacobian
from scpm.sc.timelaw import TimeLaw


@dataclasses.dataclass(frozen=True)
class Limit:
    """A work limit: its default, and the environment variable that overrides it.

    Attributes
    ----------
    variable : str
        Environment variable read at every check (a positive number; empty or unset: the default).
    default : float
    what : str
        What it counts, for the messages ("samples of one run").
    """

    variable: str
    default: float
    what: str

    def value(self) -> float:
        """The limit in force: the environment variable's value, else the default."""
        text = os.environ.get(self.variable, "").strip()
        if not text:
            return self.default
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise ArgumentError(f"{self.variable}: expected a positive number ({self.what}), got {text!r}")
        return value

    def check(self, field: str, estimate: float, detail: str = "") -> None:
        """Raise :class:`LimitError` naming ``field`` when ``estimate`` exceeds the limit."""
        limit = self.value()
        if estimate > limit:
            lead = f"{detail} " if detail else ""
            raise LimitError(
                f"{field}: {lead}{estimate:.3g} {self.what}, above the limit of {limit:g} (set {self.variable} to raise it)"
            )


MAX_SAMPLES = Limit("SCPM_MAX_SAMPLES", 1e7, "samples")
MAX_MEMORY_MB = Limit("SCPM_MAX_MEMORY_MB", 4096.0, "MB of memory (estimated)")
MAX_CORRECTION = Limit("SCPM_MAX_CORRECTION", 20, "closure projections per step")

CLOSURE_TOLERANCE = 1e-6
"""Largest first-order distance of a start state from h(q) = 0, relative to max(1, max |q0|)."""

ARRAYS_KEPT = 3
"""Copies of a run's samples the memory estimate allows for (with :func:`sample_floats`,
about 1 kB per five-bar sample): what a run held when its files were written from
arrays built whole. :func:`scpm.simulate` now keeps one copy (its result), and the
``simulate`` command, which streams the samples to its files
(:func:`scpm.pipeline.stream_scenario`), about 11 floats a sample (q, the dense output's
copy of it, t and two measures): the estimate errs on the safe side for both."""


def sample_floats(mech: Mechanism, *, dynamics: bool = False) -> int:
    """Floats a run keeps per sample (the arrays of :class:`scpm.sc.trajectory.Trajectory`).

    The output x has n coordinates, or 12 for a spatial pose (n = 6: a position and a
    rotation matrix); ``dynamics`` adds the torques and what comes with them.
    """
    n, n_p = mech.n, mech.n_p
    outputs = 12 if n == 6 else n
    floats = 12 + 3 * (n + 1) + 3 * outputs + 3 * n + n_p
    return floats + (3 * n + 3 + 2 * n_p if dynamics else 0)


def run_size(mech: Mechanism, duration: float, step: float, *, dynamics: bool = False, runs: int = 1) -> tuple[float, float]:
    """(samples per run, estimated memory [MB]) of ``runs`` runs of ``duration`` [s] at ``step`` [s]."""
    samples = duration / step + 1.0
    memory = runs * samples * sample_floats(mech, dynamics=dynamics) * 8.0 * ARRAYS_KEPT / 2**20
    return samples, memory


def check_run_size(
    mech: Mechanism, duration: float, step: float, *, dynamics: bool = False, runs: int = 1, prefix: str = ""
) -> None:
    """Refuse runs beyond :data:`MAX_SAMPLES` or :data:`MAX_MEMORY_MB` (``prefix``: "motion." in a scenario)."""
    samples, memory = run_size(mech, duration, step, dynamics=dynamics, runs=runs)
    detail = f"{prefix}duration / {prefix}step + 1 = {duration:g} s / {step:g} s + 1 ="
    MAX_SAMPLES.check(f"{prefix}duration", samples, detail)
    what = f"{runs} runs of {samples:.3g} samples" if runs > 1 else f"{samples:.3g} samples"
    MAX_MEMORY_MB.check(f"{prefix}duration", memory, f"{what} of the {type(mech).__name__} need about")


def check_correction(iterations: Any, field: str = "correction_iterations") -> int:
    """A number of closure projections per step: an integer in [0, :data:`MAX_CORRECTION`]."""
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 0:
        raise ArgumentError(f"{field}: expected a non-negative integer, got {iterations!r}")
    # Each projection is unrolled into the compiled step: compile time grows with the count.
    MAX_CORRECTION.check(field, int(iterations))
    return int(iterations)


def positive_number(name: str, value: Any, unit: str = "") -> float:
    """``value`` as a finite float > 0; ArgumentError naming ``name`` otherwise."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = math.nan
    if isinstance(value, bool) or not (math.isfinite(number) and number > 0):
        raise ArgumentError(f"{name}: must be a positive number{' of ' + unit if unit else ''}, got {value!r}")
    return number


@cached_jit(compiler_options=QUICK)
def _closure_distance(mech: Mechanism, path: Path, q):
    """max_i |h_i(q)| / |row_i of D_q h(q)|: the first-order distance of q from h = 0."""
    jac, h = closure_and_jacobian(mech, path, q)
    norms = jnp.maximum(jnp.linalg.norm(jac, axis=1), jnp.finfo(q.dtype).tiny)
    return jnp.max(jnp.abs(h) / norms)


def closure_distance(mech: Mechanism, path: Path, q0) -> float:
    """The first-order distance of q0 from h(q) = 0 [q's units: path units, rad or m]."""
    return float(_closure_distance(mech, path, np.asarray(q0, dtype=float)))


def check_start(mech: Mechanism, path: Path, q0: Any) -> np.ndarray:
    """q0 as a float array of shape (n+1,), finite and on the closure; ArgumentError naming ``q0``."""
    n = mech.n
    try:
        start = np.asarray(q0, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"q0: expected {n + 1} numbers [s, theta_a], got {q0!r}") from None
    if start.shape != (n + 1,):
        raise ArgumentError(
            f"q0: expected shape ({n + 1},), [s and {n} actuated coordinates] of the {type(mech).__name__}, got shape {start.shape}"
        )
    if not np.all(np.isfinite(start)):
        raise ArgumentError(f"q0: must be finite, got {start.tolist()}")
    distance = closure_distance(mech, path, start)
    tolerance = CLOSURE_TOLERANCE * max(1.0, float(np.max(np.abs(start))))
    if not distance <= tolerance:
        raise ArgumentError(
            f"q0: not on the closure h(q) = 0: {distance:.3g} away from it to first order (|h_i| / |row_i of D_q h|, "
            f"in q's units), above the tolerance {tolerance:.3g}; build it with scpm.sc.start.start_state(mechanism, path, s, "
            "working_mode=...)"
        )
    return start


def check_simulate(
    mech: Any,
    path: Any,
    law: Any,
    q0: Any,
    *,
    duration: Any,
    step: Any,
    correction_iterations: Any,
    stationary_tol: Any,
    event_options: Any,
    **options: Any,
) -> np.ndarray:
    """Check the arguments of :func:`scpm.simulate` in the user's terms; returns q0 as a float array.

    Called as ``check_simulate(**locals())`` at the top of ``simulate``: ``options`` takes
    its other arguments (``stop_at_stationary``, ...), which need no check here. Types first (``mech`` a Mechanism, ``path`` a Path of the mechanism's dimension,
    ``law`` a TimeLaw, ``event_options`` an EventOptions), then the numbers and the work
    limits, then q0 on the closure: the one check that compiles (a small program, once
    per mechanism structure).
    """
    from scpm.sc.events import EventOptions  # events imports the dense output; this module stays light

    for name, value, kind in (("mech", mech, Mechanism), ("path", path, Path), ("law", law, TimeLaw)):
        if not isinstance(value, kind):
            raise ArgumentError(f"{name}: expected a {kind.__name__}, got {type(value).__name__} {value!r:.60}")
    if not isinstance(event_options, EventOptions):
        raise ArgumentError(f"event_options: expected an EventOptions, got {type(event_options).__name__}")
    if path.dim != mech.n:
        raise ArgumentError(
            f"path: a {path.dim}-D path for a {type(mech).__name__} with {mech.n} output coordinates: they must agree"
        )
    duration = positive_number("duration", duration, "seconds")
    if not (isinstance(step, str) and step == "auto"):  # "auto" is the integrator's to choose
        step = positive_number("step", step, "seconds")
        check_run_size(mech, duration, step)
    check_correction(correction_iterations)
    positive_number("stationary_tol", stationary_tol)
    if "tolerance" in options:
        positive_number("tolerance", options["tolerance"])
    return check_start(mech, path, q0)


__all__ = [
    "ARRAYS_KEPT",
    "CLOSURE_TOLERANCE",
    "MAX_CORRECTION",
    "MAX_MEMORY_MB",
    "MAX_SAMPLES",
    "Limit",
    "check_correction",
    "check_run_size",
    "check_simulate",
    "check_start",
    "closure_distance",
    "positive_number",
    "run_size",
    "sample_floats",
]
