"""One call from a start state to a trajectory with its singularity events.

:func:`simulate` keeps every sample's quantities in its result. :func:`simulate_streamed`
hands them to a consumer in blocks of :data:`BLOCK` samples as they are computed and
keeps only what the events and the error estimates need (q, t and two measures per
sample), so that a long run written to files needs memory for one block of quantities,
not for all of them. Both compute the same numbers, bit for bit: a block is a whole
number of the per-sample programs' largest chunk (:data:`scpm._arrays.CHUNKS`), so each
chunk is the one a single call over all the samples would make.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Mapping

import numpy as np

from scpm._arrays import CHUNKS
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.sc.accuracy import TOLERANCE, Accuracy, accuracy, closure_error
from scpm.sc.arguments import check_simulate
from scpm.sc.dense import DenseOutput
from scpm.sc.events import Event, EventOptions, find_events
from scpm.sc.integrator import (
    STATUS_MESSAGES,
    SimulationResult,
    Status,
    integrate,
    sample_trajectory,
    sample_trajectory_precompile,
)
from scpm.sc.timelaw import TimeLaw
from scpm.sc.trajectory import Trajectory

BLOCK = 4 * CHUNKS[0]
"""Samples per block of :func:`simulate_streamed` (16384): a whole number of the
per-sample programs' largest chunk, so that blocks give the numbers of one call over all
samples. Read at each call (a test may set it smaller)."""

SampleConsumer = Callable[[int, int, dict[str, np.ndarray]], None]
"""``consume(first, total, arrays)``: the quantities of samples ``first`` to
``first + m - 1`` of a run of ``total`` samples, by name, each of leading size m: ``t``
[s], every array of :class:`~scpm.sc.trajectory.Trajectory` but ``q`` (with ``ik_measure``),
and any ``extra`` arrays of :func:`simulate_streamed`. Blocks come in order, each
starting where the one before ended."""


@dataclasses.dataclass(frozen=True)
class StreamedRun:
    """A run whose samples' quantities went to a consumer (:func:`simulate_streamed`).

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times [s].
    q : ndarray, shape (N, n+1)
        Samples of [s, theta_a].
    events, status, message, sol, accuracy
        As :class:`~scpm.sc.integrator.SimulationResult`'s.
    max_residual : float
        Largest closure residual max_i |f_i| over the samples (units of f: m for the five-bar).
    """

    t: np.ndarray
    q: np.ndarray
    events: list[Event]
    status: Status
    message: str
    sol: DenseOutput | None
    accuracy: Accuracy | None
    max_residual: float

    @property
    def success(self) -> bool:
        """Whether the run is finite and within its error tolerance."""
        return self.status not in (Status.NON_FINITE, Status.INACCURATE)

    def result(self, arrays: Mapping[str, np.ndarray]) -> SimulationResult:
        """The run as a :class:`~scpm.sc.integrator.SimulationResult` whose samples are
        ``arrays`` (:attr:`KeptSamples.arrays`: Trajectory fields by name, leading size N)."""
        fields = {name: values for name, values in arrays.items() if name not in ("t", "q")}
        return SimulationResult(
            trajectory=Trajectory(t=self.t, q=self.q, **fields),
            events=self.events,
            status=self.status,
            message=self.message,
            sol=self.sol,
            accuracy=self.accuracy,
        )


class KeptSamples:
    """A :data:`SampleConsumer` that keeps every block.

    ``arrays``: name -> array of leading size ``total``, allocated at the first block and
    filled block by block (``t`` is not kept: the run has it).
    """

    def __init__(self) -> None:
        self.arrays: dict[str, np.ndarray] = {}

    def __call__(self, first: int, total: int, arrays: Mapping[str, np.ndarray]) -> None:
        for name, values in arrays.items():
            if name == "t":
                continue
            if name not in self.arrays:
                self.arrays[name] = np.empty((total, *values.shape[1:]), dtype=values.dtype)
            self.arrays[name][first : first + len(values)] = values


def sample_blocks(
    mech: Mechanism, path: Path, law: TimeLaw, q: np.ndarray, *, block: int | None = None
) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """:func:`scpm.sc.integrator.sample_trajectory` over consecutive blocks of q (N, n+1).

    Yields (first row, the block's arrays) with ``ik_measure`` added (the first element
    of the normalised null vector). ``block`` (default :data:`BLOCK`) must be a multiple
    of :data:`scpm._arrays.CHUNKS` [0], so that the numbers are those of one call over q.
    """
    block = BLOCK if block is None else block
    if block <= 0 or block % CHUNKS[0]:
        raise ValueError(f"block: must be a positive multiple of {CHUNKS[0]}, got {block}")
    for first in range(0, len(q), block):
        arrays = sample_trajectory(mech, path, law, q[first : first + block])
        arrays["ik_measure"] = arrays["null_normalized"][:, 0]
        yield first, arrays


def precompile_simulation(
    mech: Mechanism, path: Path, law: TimeLaw, q0, *, step: float = 0.01, correction_iterations: int = 1
) -> None:
    """Start compiling the programs :func:`simulate` needs after the integration (the
    samples' quantities, the event location) in the background, in the order it needs
    them; with the program cache enabled (``scpm._cache.cached_jit.precompile``)."""
    size = np.shape(q0)[0]
    sample_trajectory_precompile(mech, path, law, size)
    DenseOutput(mech, path, law, [0.0, step], np.zeros((2, size)), correction_iterations).precompile()


def simulate(
    mech: Mechanism,
    path: Path,
    law: TimeLaw,
    q0,
    *,
    duration: float = 20.0,
    step: float | str = 0.01,
    correction_iterations: int = 1,
    stop_at_stationary: bool = True,
    stationary_tol: float = 1e-6,
    event_options: EventOptions = EventOptions(),
    tolerance: float = TOLERANCE,
) -> SimulationResult:
    """Integrate q' = b n(q) with RK4 and find the singularity events.

    Parameters
    ----------
    mech, path, law
        The mechanism, the output path x = g(s) and the time law of b.
    q0 : array_like, shape (n+1,)
        Start [s, theta_a]; it should satisfy h(q0) = 0.
    duration : float
        Length of the time window [s].
    step : float or "auto"
        RK4 step [s]; the paper uses 0.01. "auto": the largest step that meets
        ``tolerance`` (:func:`automatic_step`).
    correction_iterations : int
        Gauss-Newton projections onto h(q) = 0 after each step (the closed-loop
        command generator); 0 integrates open loop and lets the residual drift.
    stop_at_stationary : bool
        Stop at the approach to a stationary point (|n| / prod |rows of D_q h| below
        ``stationary_tol``), which the exact flow never leaves; with False the
        discrete motion runs on past it.
    tolerance : float
        Of the run's integration and closure error estimates, relative to its size
        (:mod:`scpm.sc.accuracy`); past it the status is ``INACCURATE`` and the message
        says which step would do.

    Returns
    -------
    SimulationResult
        Samples every ``step`` seconds, time-major, with events, status, the dense
        output ``sol`` and the error estimates ``accuracy``.
    """
    kept = KeptSamples()
    run = simulate_streamed(
        mech,
        path,
        law,
        q0,
        kept,
        duration=duration,
        step=step,
        correction_iterations=correction_iterations,
        stop_at_stationary=stop_at_stationary,
        stationary_tol=stationary_tol,
        event_options=event_options,
        tolerance=tolerance,
    )
    return run.result(kept.arrays)


def simulate_streamed(
    mech: Mechanism,
    path: Path,
    law: TimeLaw,
    q0,
    consume: SampleConsumer,
    *,
    extra: Callable[[np.ndarray], Mapping[str, np.ndarray]] | None = None,
    duration: float = 20.0,
    step: float | str = 0.01,
    correction_iterations: int = 1,
    stop_at_stationary: bool = True,
    stationary_tol: float = 1e-6,
    event_options: EventOptions = EventOptions(),
    tolerance: float = TOLERANCE,
) -> StreamedRun:
    """:func:`simulate`, its samples' quantities handed to ``consume`` block by block.

    Parameters
    ----------
    consume : SampleConsumer
        Called with each block of :data:`BLOCK` samples (the last one shorter), in order.
    extra : callable, optional
        More arrays for a block from its states q (m, n+1) (the torques), each of
        leading size m; they go to ``consume`` with the block's own.

    The other parameters are :func:`simulate`'s. Besides one block, the run keeps per
    sample q (n+1 floats, and the dense output's copy), t and the two measures the
    events are found from.
    """
    q0 = check_simulate(**locals())  # locals() here: the arguments; refusals before any tracing
    if step == "auto":
        step = automatic_step(
            mech,
            path,
            law,
            q0,
            duration=duration,
            tolerance=tolerance,
            correction_iterations=correction_iterations,
            stop_at_stationary=stop_at_stationary,
            stationary_tol=stationary_tol,
            event_options=event_options,
        )
    step = float(step)
    if not (math.isfinite(step) and step > 0):
        raise ValueError(f"step: must be a positive number of seconds, got {step}")
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration: must be a positive number of seconds, got {duration}")
    n_steps = max(1, int(round(duration / step)))
    precompile_simulation(mech, path, law, q0, step=step, correction_iterations=correction_iterations)
    q, n_valid, status = integrate(
        mech,
        path,
        law,
        q0,
        step,
        n_steps=n_steps,
        correction_iterations=correction_iterations,
        stop_at_stationary=stop_at_stationary,
        stationary_tol=stationary_tol,
    )
    q = q[:n_valid]
    t = step * np.arange(n_valid)
    measures = {"dk_measure": np.empty(n_valid), "ik_measure": np.empty(n_valid)}
    closures, residuals = [], []
    for first, arrays in sample_blocks(mech, path, law, q):
        rows = len(arrays["residual"])
        if extra is not None:
            arrays.update(extra(q[first : first + rows]))
        consume(first, n_valid, {"t": t[first : first + rows], **arrays})
        for name, kept in measures.items():
            kept[first : first + rows] = arrays[name]
        # The estimates are maxima over the samples: the largest of the blocks' (a NaN
        # in any block stays a NaN, as in one maximum over all samples).
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            closures.append(closure_error(arrays["residual"], arrays["null_vector"], arrays["null_normalized"]))
        residuals.append(np.max(arrays["residual"]))
    sol = DenseOutput(mech, path, law, t, q, correction_iterations, event_options.time_tol) if n_valid >= 2 else None
    events = find_events(
        mech,
        path,
        law,
        t,
        q,
        measures=measures,
        stationary_index=n_valid - 1 if status == Status.STATIONARY_POINT else None,
        correction_iterations=correction_iterations,
        options=event_options,
        dense=sol,
    )
    estimate = accuracy(sol, q, float(np.max(closures)), step, tolerance)
    message = STATUS_MESSAGES[status]
    if status != Status.NON_FINITE and not estimate.accurate:
        status, message = Status.INACCURATE, estimate.message()
    return StreamedRun(
        t=t,
        q=q,
        events=events,
        status=status,
        message=message,
        sol=sol,
        accuracy=estimate,
        max_residual=float(np.max(residuals)),
    )


def _discard(first: int, total: int, arrays: Mapping[str, np.ndarray]) -> None:
    """A :data:`SampleConsumer` that keeps nothing (a trial run needs its estimates only)."""


def automatic_step(
    mech: Mechanism, path: Path, law: TimeLaw, q0, *, duration: float, tolerance: float = TOLERANCE, **options
) -> float:
    """The largest step [s] whose run meets ``tolerance``, by trial runs: from the paper's
    0.01 s (or duration / 10), each next step is the one the last run's error estimate
    points to (:meth:`~scpm.sc.accuracy.Accuracy.step_for_tolerance`), until a run is
    accurate and the next step would be less than 25 % longer. At most 5 runs; the
    largest accurate step found (the smallest tried when none was).

    ``options`` are :func:`simulate`'s other keywords.
    """
    step, accurate = min(0.01, duration / 10.0), []
    tried = []
    for _ in range(5):
        run = simulate_streamed(mech, path, law, q0, _discard, duration=duration, step=step, tolerance=tolerance, **options)
        estimate = run.accuracy
        tried.append(step)
        if estimate is not None and estimate.accurate:
            accurate.append(step)
        following = duration / 10.0 if estimate is None else min(estimate.step_for_tolerance(), duration / 10.0)
        if estimate is not None and estimate.accurate and following <= 1.25 * step:
            break
        step = following
    return max(accurate) if accurate else min(tried)
