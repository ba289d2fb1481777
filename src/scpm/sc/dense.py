"""Dense output of an SC trajectory: the state between samples, and the event measures there.

q(t) between samples is one RK4 step of the SC flow from the nearest sample, projected
onto h(q) = 0 with the run's correction iterations: the same map the integrator applies,
so the dense output agrees with the samples at the sample times. ``locate_one`` finds
the sign change of an event measure (or of its time derivative, for a touching) on it:
the values and rates that the flow gives exactly at any time fix a cubic Hermite
interpolant between the bracket's ends, whose sign change is polished by safeguarded
Newton steps on the flow (:func:`scpm.sc.roots.bracketed_root`), a few passes a root where bisection
to 1e-12 s took about 40. It is compiled for all queries at once; the single-run
:class:`DenseOutput` and the batch path of :mod:`scpm.studies.batch` both call it.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from scpm._arrays import in_chunks
from scpm._batching import default_batching
from scpm._cache import QUICK, cached_jit
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.sc.integrator import project_to_closure, rk4_step, velocity
from scpm.sc.nullspace import augmented_jacobian, dk_measure, null_vector_from_jacobian, output_jacobian, row_scale
from scpm.sc.roots import bracketed_root, over_queries


def event_measures(mech: Mechanism, path: Path, q: jax.Array) -> jax.Array:
    """[dk_measure, ik_measure, joint_share] at q; each dimensionless.

    joint_share = |v_1..n|^2 / (|v_1..n|^2 + |g'|^2 v0^2) in [0, 1] vanishes exactly where
    the active joints stand still while the output moves (dual self-motion).
    """
    d_q_h = augmented_jacobian(mech, path, q)
    null = null_vector_from_jacobian(d_q_h)
    tiny = jnp.finfo(q.dtype).tiny
    x = path.point(q[0])
    joints = jnp.sum(null[1:] ** 2)
    output = jnp.sum(path.tangent(q[0]) ** 2) * null[0] ** 2
    return jnp.stack(
        [
            dk_measure(output_jacobian(mech, x, q[1:])),
            null[0] / jnp.maximum(row_scale(d_q_h), tiny),
            joints / jnp.maximum(joints + output, tiny),
        ]
    )


WINDOW = 8
"""Samples handed to the compiled dense output per query: the window around the query's
bracket (at most two steps wide), so that its programs do not depend on the number of
samples."""


def window_starts(lo: np.ndarray, t0, step, rows, xp=np) -> np.ndarray:
    """Index of the first sample of each query's window, shape (M,): three samples before
    the one nearest ``lo`` [s], within the ``rows`` samples (each >= WINDOW) of its trajectory;
    ``xp`` np or jnp (in a compiled program)."""
    centre = xp.rint((xp.asarray(lo) - t0) / step).astype(int)
    return xp.clip(centre - 3, 0, xp.maximum(xp.asarray(rows) - WINDOW, 0))


def _state_at(mech, path, law, window, first, last, t0, step, time, correction_iterations):
    """Dense output: q(time) by one RK4 step from the nearest sample, projected onto h = 0.

    ``window`` (WINDOW, n+1) holds samples first .. first + WINDOW - 1 of a trajectory
    sampled from t0 every step [s], whose last sample is ``last``.
    """
    k = jnp.clip(jnp.round((time - t0) / step).astype(int), 0, last)
    k = jnp.clip(k, first, first + window.shape[0] - 1)
    q = rk4_step(mech, path, law, window[k - first], time - (t0 + k * step))
    return project_to_closure(mech, path, q, correction_iterations)


def _measures_one(mech, path, law, window, first, last, t0, step, time, correction_iterations):
    """The event measures (3,) and their rates [1/s] at ``time`` on the dense output (what a root's passes need)."""
    q = _state_at(mech, path, law, window, first, last, t0, step, time, correction_iterations)
    dq = velocity(mech, path, law, q)
    return jax.jvp(partial(event_measures, mech, path), (q,), (dq,))


def _describe_one(mech, path, law, window, first, last, t0, step, time, correction_iterations):
    q = _state_at(mech, path, law, window, first, last, t0, step, time, correction_iterations)
    dq = velocity(mech, path, law, q)
    values, rates = jax.jvp(partial(event_measures, mech, path), (q,), (dq,))
    d_q_h = augmented_jacobian(mech, path, q)
    null = null_vector_from_jacobian(d_q_h)
    normalized = null / jnp.maximum(row_scale(d_q_h), jnp.finfo(q.dtype).tiny)
    return {
        "q": q,
        "dq": dq,
        "x": path.point(q[0]),
        "dx": path.tangent(q[0]) * dq[0],
        "values": values,
        "rates": rates,
        "null": null,
        "normalized": normalized,
    }


def locate_one(
    mech, path, law, window, first, last, t0, step, lo, hi, which, derivative, locate, time_tol, ends, skip, correction_iterations
):
    """:func:`bracketed_root` of measure ``which`` (or its rate) on the dense output (``locate``),
    or the dense output's description at lo (not ``locate``).

    ``window``, ``first``, ``last``, ``t0`` and ``step`` are the samples of the query's
    trajectory as for :func:`_state_at`; lo, hi and ``time_tol`` in s; ``ends`` (4,) the
    measure's value and rate at lo and hi where known (:func:`bracketed_root`), else NaN. Returns the root
    [s] (NaN where none is bracketed; lo when describing), the :func:`_describe_one` dict
    at lo (zeros when locating), the passes (one when describing), and the measures (3,)
    at the root of a rate (``derivative``), by one more evaluation (NaN for the root of a
    value, or where there is no root): a touching is an event only where its measure
    reaches zero there.
    """
    samples = (mech, path, law, window, first, last, t0, step)
    measures = partial(_measures_one, *samples, correction_iterations=correction_iterations)

    def evaluate(time):  # a pass needs the measure and its rate only, not the whole description
        values, rates = measures(time)
        return {}, values[which], rates[which]

    describe = partial(_describe_one, *samples, correction_iterations=correction_iterations)
    blank = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), jax.eval_shape(describe, lo))
    at_lo = jax.lax.cond(~locate & ~skip, lambda: describe(lo), lambda: blank)
    root, _, passes = bracketed_root(evaluate, lo, hi, derivative, locate, time_tol, skip | ~locate, ends)
    at_root = jax.lax.cond(
        locate & derivative & jnp.isfinite(root),
        lambda: measures(root)[0],
        lambda: jnp.full(3, jnp.nan, root.dtype),
    )
    return jnp.where(locate, root, lo), at_lo, jnp.where(locate, passes, 1), at_root


# correction_iterations is an argument, not static: the torque verdicts' expansion states,
# projected more often than a run's samples, come from the same program
@cached_jit(static_argnames=("batching",), compiler_options=QUICK)
def _locate(
    mech,
    path,
    law,
    window,
    first,
    last,
    t0,
    step,
    lo,
    hi,
    which,
    derivative,
    ends,
    locate,
    time_tol,
    row,
    correction_iterations,
    batching,
):
    def one(query, skip):
        window, first, lo, hi, which, derivative, ends = query
        return locate_one(
            mech,
            path,
            law,
            window,
            first,
            last,
            t0,
            step,
            lo,
            hi,
            which,
            derivative,
            locate,
            time_tol,
            ends,
            skip,
            correction_iterations,
        )

    return over_queries(one, (window, first, lo, hi, which, derivative, ends), row, batching)


QUERIES = 64
"""Queries per call of the location program: one batch shape, so it compiles once."""


def _queries(
    model,
    windows,
    first,
    scalars,
    lo,
    hi,
    which,
    derivative,
    locate,
    time_tol,
    iterations,
    batching,
    *,
    ends=None,
    precompile=False,
):
    """``_locate`` over the queries (leading axis of windows, first, lo, hi, which,
    derivative and ``ends``, NaN where not given) in chunks of :data:`QUERIES`; scalars =
    (last, t0, step). With ``precompile``, start compiling its program instead (on the first
    query's shapes)."""

    def run(window, first, lo, hi, which, derivative, ends, row):
        program = _locate.precompile if precompile else _locate
        return program(
            *model,
            window,
            first,
            *(np.asarray(v) for v in scalars),
            lo,
            hi,
            which,
            derivative,
            ends,
            np.asarray(locate),
            np.asarray(time_tol),
            row,
            np.asarray(iterations, np.int32),
            batching=batching,
        )

    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    which, derivative = np.asarray(which, dtype=int), np.asarray(derivative, dtype=bool)
    ends = np.full((len(lo), 4), np.nan) if ends is None else np.asarray(ends, dtype=float)
    columns = (windows, np.asarray(first), lo, hi, which, derivative, ends, np.arange(len(lo)))
    if precompile:
        return run(*(np.repeat(c[:1], QUERIES, axis=0) for c in columns))
    return in_chunks(run, *columns, sizes=(QUERIES,))


def steps_from(mech, path, law, states, offsets, correction_iterations: int) -> dict[str, np.ndarray]:
    """The dense output's map from given states: ``states[j]`` (n+1,) moved by one RK4 step of
    ``offsets[j]`` [s], then ``correction_iterations`` projections onto h = 0, with the
    fields of :meth:`DenseOutput.describe` at each; states (M, n+1), offsets (M,).

    The location program's work (no program of its own): each query's window holds its
    state alone, so that the step is the offset exactly.
    """
    states = np.asarray(states, dtype=float)
    windows = np.repeat(states[:, None], WINDOW, axis=1)
    zeros = np.zeros(len(states), dtype=int)
    return _queries(
        (mech, path, law),
        windows,
        zeros,
        (0, 0.0, 1.0),
        offsets,
        offsets,
        zeros,
        zeros,
        False,
        1e-12,
        correction_iterations,
        default_batching(),
    )[1]


class DenseOutput:
    """q(t) of a sampled SC trajectory at any time in its window, compiled once per model.

    ``result.sol`` of :func:`scpm.simulate` is one; as scipy's ``OdeSolution``, calling it
    gives the state: ``result.sol(t)`` has shape (n+1,) for a scalar t and (len(t), n+1)
    for an array. :meth:`describe` gives the state with its rates, event measures and null
    vectors; :meth:`roots` locates sign changes of the measures.

    Parameters
    ----------
    mech, path, law
        The model the trajectory was simulated with.
    t : ndarray, shape (N,)
        Uniformly spaced sample times [s].
    q : ndarray, shape (N, n+1)
        Samples of [s, theta_a].
    correction_iterations : int
        Closure projections after the RK4 step, as in the simulation.
    time_tol : float
        Tolerance of :meth:`roots` on the root's time [s].
    """

    def __init__(self, mech, path, law, t, q, correction_iterations: int = 1, time_tol: float = 1e-12):
        t = np.asarray(t, dtype=float)
        q = np.asarray(q, dtype=float)
        self.t_span = (float(t[0]), float(t[-1]))
        self.model = (mech, path, law)
        self.t0, self.step = float(t[0]), float(t[1] - t[0])
        # q itself where it holds a whole window (a long run's samples are not copied)
        self.samples = q if len(q) >= WINDOW else np.concatenate([q, np.repeat(q[-1:], WINDOW - len(q), axis=0)])
        self.last = len(q) - 1
        self.correction_iterations = correction_iterations
        self.time_tol = float(time_tol)
        self.batching = default_batching()

    def __call__(self, t) -> np.ndarray:
        """q at time(s) t [s]: shape (n+1,) for a scalar, (len(t), n+1) for an array."""
        times = np.asarray(t, dtype=float)
        q = self.describe(np.atleast_1d(times))["q"]
        return q[0] if times.ndim == 0 else q

    def _run(self, lo, hi, which, derivative, locate: bool, *, ends=None, precompile: bool = False):
        first = window_starts(lo, self.t0, self.step, len(self.samples))
        windows = self.samples[first[:, None] + np.arange(WINDOW)]
        return _queries(
            self.model,
            windows,
            first,
            (self.last, self.t0, self.step),
            lo,
            hi,
            which,
            derivative,
            locate,
            self.time_tol,
            self.correction_iterations,
            self.batching,
            ends=ends,
            precompile=precompile,
        )

    def precompile(self) -> None:
        """Start compiling the location program in the background (``cached_jit.precompile``)."""
        self._run(np.array([self.t0]), np.array([self.t0]), np.zeros(1, int), np.zeros(1, bool), False, precompile=True)

    def describe(self, times) -> dict[str, np.ndarray]:
        """The dense output at each time, arrays of leading size len(times).

        ``q``, ``dq`` (n+1,); ``x``, ``dx`` (n,); ``values`` and ``rates`` of the event
        measures [dk_measure, ik_measure, joint_share] (3,) and their time derivatives
        [1/s]; ``null`` = n(q) and ``normalized`` = n(q) / prod |rows of D_q h| (n+1,).
        """
        times = np.asarray(times, dtype=float)
        zeros = np.zeros(len(times), dtype=int)
        return self._run(times, times, zeros, zeros.astype(bool), False)[1]

    def roots(self, lo, hi, which, derivative) -> np.ndarray:
        """Sign changes of measure ``which`` (or its rate) in [lo, hi] [s], to ``time_tol``; NaN where none.

        On the cubic Hermite interpolant of the measure, then polished by safeguarded
        Newton steps on the dense output (:func:`locate_one`).
        """
        return self.roots_and_passes(lo, hi, which, derivative)[0]

    def roots_and_passes(self, lo, hi, which, derivative, ends=None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`roots`, and the evaluations of the dense output each root took (int, same
        shape); ``ends`` as for :meth:`roots_and_values`."""
        found, passes, _ = self._roots(lo, hi, which, derivative, ends)
        return found, passes

    def roots_and_values(self, lo, hi, which, derivative, ends=None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`roots`, and the event measures [dk_measure, ik_measure, joint_share] at
        each root of a rate (``derivative``), shape (len(lo), 3); NaN in the rows of a
        value's root and where there is no root.

        ``ends`` (len(lo), 4), optional: where a row is finite, the measure's value and rate
        at lo and hi, known to bracket a sign change, which stand for the root's first two
        passes (:func:`scpm.sc.roots.bracketed_root`)."""
        found, _, values = self._roots(lo, hi, which, derivative, ends)
        return found, values

    def _roots(self, lo, hi, which, derivative, ends=None):
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        if lo.size == 0:
            return lo, np.zeros(0, int), np.zeros((0, 3))
        if np.any(hi - lo > 2.0 * self.step * (1.0 + 1e-9)):
            raise ValueError("roots: brackets [lo, hi] must be at most two sample steps wide")
        found, _, passes, values = self._run(lo, hi, which, derivative, True, ends=ends)
        return found, passes, values
