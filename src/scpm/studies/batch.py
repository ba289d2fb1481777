"""Batched SC runs: many trajectories of one structure, events and torques, in compiled code.

The single-run pipeline (``simulate``, ``find_events``, ``with_dynamics``) post-processes
each run in Python. Here a chunk of B runs that share their static structure (mechanism
kind, path kind, time law, number of steps, correction, dynamics layout) is one
compiled program over the stacked pytrees of the runs:

1. the compiled RK4 loop (``integrate_sampled``) over the runs, on a CPU by ``lax.map``,
   each run one native loop (vectorising several runs per loop was slower on XLA:CPU),
   on an accelerator vmapped (:mod:`scpm._batching`), with the
   per-sample event measures, closure residual, cond(D_x f) and, with dynamics, the
   torques of (17)-(20) at every sample, reduced to the run's peak |tau|, min/max
   cond and max residual inside the program;
2. the events of all runs located and classified together by
   :func:`scpm.sc.events.locate_events`, the implementation ``find_events`` uses (the
   samples screened for candidates on the device, :func:`scpm.sc.events.candidate_bits`), on a
   dense output of many runs (the same compiled root finder, ``scpm.sc.dense.locate_one``,
   mapped over candidates by ``scpm.sc.roots.over_queries``, each with its run's model
   and a window of its samples);
3. torque verdicts by the single run's rule (``torque_verdicts``): the expansion states,
   their D and N and the verdict in one compiled call per block of DK events
   (:func:`scpm.dynamics.singular_limit.traced_verdicts`), the rare events whose root
   cluster must be found one by one in NumPy (``verdicts_from_terms``).

So event counts, kinds and verdicts follow the single-run rules exactly (the tests
check them run by run). Located candidates and DK events go in blocks of ``BLOCK``, the
last one padded (its padding skipped), so a sweep compiles each program once per
structure.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from scpm._arrays import in_chunks
from scpm._batching import default_batching, over_batch
from scpm._cache import cached_jit
from scpm.dynamics.analysis import inverse_dynamics
from scpm.dynamics.singular_limit import (
    VERDICTS,
    expansion_states,
    expansion_terms,
    traced_verdicts,
    verdicts_from_terms,
)
from scpm.mechanisms.base import trig_once
from scpm.sc.dense import WINDOW, event_measures, locate_one, window_starts
from scpm.sc.events import EVENT_KINDS, EventOptions, LocatedEvents, candidate_bits, candidates_from_bits, locate_events
from scpm.sc.integrator import Status, integrate_sampled
from scpm.sc.nullspace import closure, output_jacobian
from scpm.sc.roots import over_queries
from scpm.studies.maps import determinant, gram_eigenvalues

KINDS = [kind.value for kind in EVENT_KINDS]
"""Event kinds, in the order of the codes of ``LocatedEvents.kind``."""


@dataclasses.dataclass(frozen=True)
class Structure:
    """What the runs of one compiled batch share (static arguments)."""

    n_steps: int
    correction_iterations: int
    stop_at_stationary: bool
    event_options: EventOptions
    with_dynamics: bool
    batching: str = dataclasses.field(default_factory=default_batching)
    """How the programs map over runs and queries (:data:`scpm._batching.MODES`)."""


def _cond(mech, path, q):
    """cond(D_x f) at q (>= 1, finite: capped where sigma_min underflows)."""
    d_x_f = output_jacobian(mech, path.point(q[0]), q[1:])
    descending = gram_eigenvalues(d_x_f.T @ d_x_f)
    tiny = jnp.finfo(q.dtype).tiny
    sigma_max = jnp.sqrt(descending[0])
    sigma_min = jnp.abs(determinant(d_x_f)) / jnp.maximum(jnp.prod(jnp.sqrt(descending[:-1])), tiny)
    return sigma_max / jnp.maximum(sigma_min, sigma_max * jnp.finfo(q.dtype).eps ** 2 + tiny)


def _sample_values(path, law, params):
    """The function of (mech, q) to the event measures (3,), closure residual, cond(D_x f) and,
    with ``params``, max |tau_i| at a sample, for :func:`scpm.sc.integrator.integrate_sampled`."""

    def sample(mech, q):
        out = {
            "measures": event_measures(mech, path, q),
            "residual": jnp.max(jnp.abs(closure(mech, path, q))),
            "cond": _cond(mech, path, q),
        }
        if params is not None:
            out["peak_tau"] = jnp.max(jnp.abs(inverse_dynamics(mech, params, path, law, q)["tau"]))
        return out

    return sample


@cached_jit(static_argnames=("n_steps", "correction_iterations", "stop_at_stationary", "batching"))
def simulate_chunk(mech, path, law, params, q0, step, *, n_steps, correction_iterations, stop_at_stationary, batching="map"):
    """Integrate a batch of runs and reduce each to its summary numbers.

    Parameters
    ----------
    mech, path, law : pytrees with leaves of leading size B
    params : DynamicParameters with leading size B, or None (no torques)
    q0 : Array, shape (B, n+1)
    step : Array, shape (B,)
        RK4 step of each run [s].
    batching : str
        ``map`` (a CPU's) or ``vmap`` (an accelerator's), :mod:`scpm._batching`.

    Returns
    -------
    dict
        ``q`` (B, n_steps+1, n+1), ``measures`` (B, n_steps+1, 3) = [dk_measure,
        ik_measure, joint_share], ``n_valid`` (B,), ``status`` (B,), ``max_residual``,
        ``min_cond``, ``max_cond`` (B,), and with ``params``: ``peak_tau`` (B,) =
        max |tau_i| over samples and actuators [N m], ``t_peak_tau`` (B,) [s].
    """

    def one(args):
        mech, path, law, params, q0, step = args
        qs, per, n_valid, status = integrate_sampled(
            mech,
            path,
            law,
            q0,
            step,
            _sample_values(path, law, params),
            n_steps=n_steps,
            correction_iterations=correction_iterations,
            stop_at_stationary=stop_at_stationary,
        )
        valid = jnp.arange(n_steps + 1) < n_valid
        out = {
            "q": qs,
            "measures": per["measures"],
            "n_valid": n_valid,
            "status": status,
            "max_residual": jnp.max(jnp.where(valid, per["residual"], -jnp.inf)),
            "min_cond": jnp.min(jnp.where(valid, per["cond"], jnp.inf)),
            "max_cond": jnp.max(jnp.where(valid, per["cond"], -jnp.inf)),
        }
        if params is not None:
            peak = jnp.where(valid, per["peak_tau"], -jnp.inf)
            out["peak_tau"] = jnp.max(peak)
            out["t_peak_tau"] = jnp.argmax(peak) * step
        return out

    return over_batch(one, (mech, path, law, params, q0, step), batching)


# -- dense output over candidates of many runs --------------------------------------------
@cached_jit(static_argnames=("correction_iterations", "batching"))
def _locate_many(
    models, q, n_valid, step, runs, lo, hi, which, derivative, ends, locate, time_tol, row, *, correction_iterations, batching
):
    """``scpm.sc.dense.locate_one`` over queries of many runs: ``models`` (mech, path, law
    with leaves (B, ...)), the samples ``q`` (B, N+1, n+1), ``n_valid`` and ``step`` (B,) of a
    chunk's runs; ``runs`` (the query's run), lo, hi, which, derivative and row (M,), ends
    (M, 4), locate and time_tol scalars. Each query's model and window of samples are
    gathered here."""
    rows = q.shape[1]
    step = step[runs]
    first = jnp.minimum(window_starts(lo, 0.0, step, jnp.minimum(n_valid[runs], rows), jnp), rows - WINDOW)
    window = q[runs[:, None], first[:, None] + jnp.arange(WINDOW)[None, :]]
    mech, path, law = jax.tree_util.tree_map(lambda leaf: leaf[runs], models)
    count = runs.shape[0]
    queries = (
        mech,
        path,
        law,
        window,
        first,
        jnp.full(count, rows - 1),
        jnp.zeros(count),
        step,
        lo,
        hi,
        which,
        derivative,
        jnp.full(count, locate),
        jnp.full(count, time_tol),
        ends,
    )
    return over_queries(
        lambda query, skip: locate_one(*query, skip, correction_iterations=correction_iterations), queries, row, batching
    )


BLOCK = 1024
"""Located candidates and verdict states per compiled call: one shape, so each program
compiles once per structure (its compilation costs seconds), and few calls per chunk (each
costs its Python set-up); a call's padding rows are skipped, not computed."""


class _Dense:
    """Dense output for query times of many runs: each query carries its run's model and sample window."""

    def __init__(self, models, q, n_valid, step, correction_iterations, time_tol, batching: str | None = None):
        # on the device once: each call of the located program then moves only its queries
        self.models = jax.device_put(models)  # (mech, path, law), leaves (B, ...)
        self.q = jax.device_put(q)  # (B', N+1, n+1), B' >= B
        self.n_valid = jax.device_put(n_valid)
        self.step = jax.device_put(step)  # (B,)
        self.correction_iterations = correction_iterations
        self.time_tol = float(time_tol)
        self.batching = default_batching() if batching is None else batching

    def _run(self, runs, lo, hi, which, derivative, locate: bool, ends=None):
        columns = [np.asarray(a) for a in (runs, lo, hi, which, derivative)]
        columns.append(np.full((len(columns[0]), 4), np.nan) if ends is None else np.asarray(ends, dtype=float))
        columns.append(np.arange(len(columns[0])))
        if not len(columns[0]):
            return np.zeros(0), None, np.zeros(0, int), np.zeros((0, 3))
        return in_chunks(partial(self._run_block, locate=locate), *columns, sizes=(BLOCK,))

    def _run_block(self, runs, lo, hi, which, derivative, ends, row, *, locate: bool):
        return _locate_many(
            self.models,
            self.q,
            self.n_valid,
            self.step,
            runs,
            lo,
            hi,
            which.astype(int),
            derivative.astype(bool),
            ends,
            locate,
            self.time_tol,
            row,
            correction_iterations=self.correction_iterations,
            batching=self.batching,
        )

    def describe(self, runs, times):
        """The dense output of run ``runs[i]`` at ``times[i]`` (keys of ``DenseOutput.describe``)."""
        times = np.asarray(times, dtype=float)
        zeros = np.zeros(len(times), int)
        return self._run(np.asarray(runs), times, times, zeros, zeros.astype(bool), False)[1]

    def roots(self, runs, lo, hi, which, derivative):
        """As ``DenseOutput.roots``: the sign change of measure ``which`` (or its rate) in [lo, hi]; NaN where none."""
        return self.roots_and_passes(runs, lo, hi, which, derivative)[0]

    def roots_and_passes(self, runs, lo, hi, which, derivative):
        """:meth:`roots`, and the evaluations of the dense output each root took."""
        found, passes, _ = self._roots(runs, lo, hi, which, derivative)
        return found, passes

    def roots_and_values(self, runs, lo, hi, which, derivative, ends=None):
        """As ``DenseOutput.roots_and_values``: the roots, and the measures (M, 3) at the roots of rates."""
        found, _, values = self._roots(runs, lo, hi, which, derivative, ends)
        return found, values

    def _roots(self, runs, lo, hi, which, derivative, ends=None):
        runs, lo, hi = np.asarray(runs), np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        if lo.size == 0:
            return lo, np.zeros(0, int), np.zeros((0, 3))
        which, derivative = np.asarray(which, dtype=int), np.asarray(derivative, dtype=bool)
        found, _, passes, values = self._run(runs, lo, hi, which, derivative, True, ends)
        return found, passes, values


@dataclasses.dataclass(frozen=True)
class ChunkEvents:
    """The events of every run of a simulated chunk, flat, in time order within each run.

    Attributes
    ----------
    located : LocatedEvents
        Runs, times, kinds, sources and contacts, and the dense output at each event.
    verdicts : ndarray of int, shape (M,)
        Each event's torque verdict as an index into
        :data:`scpm.dynamics.singular_limit.VERDICTS`; -1 where it has none (not a DK
        event, or no dynamics).
    """

    located: LocatedEvents
    verdicts: np.ndarray

    def kind_counts(self, n_runs: int) -> np.ndarray:
        """Events of each kind per run, shape (n_runs, len(KINDS)), columns in :data:`KINDS` order."""
        return _counts(self.located.runs, self.located.kind, n_runs, len(KINDS))

    def verdict_counts(self, n_runs: int) -> np.ndarray:
        """Events of each torque verdict per run, shape (n_runs, len(VERDICTS))."""
        has = self.verdicts >= 0
        return _counts(self.located.runs[has], self.verdicts[has], n_runs, len(VERDICTS))


def _counts(runs: np.ndarray, codes: np.ndarray, n_runs: int, n_codes: int) -> np.ndarray:
    return np.bincount(runs * n_codes + codes, minlength=n_runs * n_codes).reshape(n_runs, n_codes)


@cached_jit
def _screen(measures, n_valid, screen):
    """:func:`scpm.sc.events.candidate_bits` of a chunk's samples, on the device: measures
    (B', N, 3) of B' >= B runs, n_valid (B,); bits (B, N - 1)."""
    count = n_valid.shape[0]
    return candidate_bits(measures[:count, :, :2], n_valid, screen, jnp)


def chunk_events(models, q, measures, n_valid, status, step, structure: Structure, params=None) -> ChunkEvents:
    """Events and torque verdicts of every run of a simulated chunk, by ``locate_events`` and
    ``verdicts_from_terms`` (the single run's rules, for all runs at once).

    ``q`` (B', N, n+1) and ``measures`` (B', N, 3) are the samples of B' >= B runs, on the
    device, where the candidates are screened and the events' programs read their windows;
    ``n_valid``, ``status`` and ``step`` (B,) those of the first B runs, the chunk's."""
    dense = _Dense(
        models, q, n_valid, step, structure.correction_iterations, structure.event_options.time_tol, structure.batching
    )
    options = structure.event_options
    bits = _screen(measures, n_valid, options.screen)
    measures = np.asarray(measures)[: len(n_valid)]  # read at a few samples: on the host
    t = np.arange(measures.shape[1])[None, :] * step[:, None]
    stationary = status == Status.STATIONARY_POINT
    found = locate_events(dense, t, measures, n_valid, stationary, options, candidates=candidates_from_bits(np.asarray(bits)))
    verdicts = np.full(len(found.runs), -1)
    if params is not None:
        dk = np.nonzero(found.is_dk)[0]
        verdicts[dk] = _verdicts(dense, params, found, dk)
    return ChunkEvents(found, verdicts)


@cached_jit(static_argnames=("batching",))
def _expansion_verdicts(models, params, runs, q, row, *, batching):
    """Per DK event (state q (E, n+1) of run ``runs`` (E,), whose models and dynamic
    parameters are gathered here from the chunk's ``models`` and ``params``): its torque
    verdict, by
    :func:`scpm.dynamics.singular_limit.traced_verdicts` on D and N of
    :func:`scpm.dynamics.singular_limit.expansion_terms` at the states of
    :func:`scpm.dynamics.singular_limit.expansion_states`.

    Returns the verdict indices (E,), whether each is final (E,), and the offsets, D and N
    (for those that are not). The states' dynamics run one per iteration of a native loop,
    as the torque loop does. ``row`` numbers the events as
    :func:`scpm.sc.roots.over_queries` reads it (padding skipped).
    """

    def one(event, skip):
        mech, params, path, law, q = event

        def terms():
            offsets, states = expansion_states(mech, path, law, q)

            def body(carried, u):
                carried = jax.lax.optimization_barrier(carried)
                d = inverse_dynamics(carried, params, path, law, u)
                return carried, expansion_terms(d["d_x_f"], d["rhs"], d["d_theta_f"], jnp)

            with trig_once():
                det, numerator = jax.lax.scan(body, mech, states)[1]
            return offsets, det, numerator

        blank = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), jax.eval_shape(terms))
        return jax.lax.cond(skip, lambda: blank, terms)

    mech, path, law = jax.tree_util.tree_map(lambda leaf: leaf[runs], models)
    params = jax.tree_util.tree_map(lambda leaf: leaf[runs], params)
    offsets, det, numerator = over_queries(one, (mech, params, path, law, q), row, batching)
    codes, final = traced_verdicts(offsets, det, numerator)
    return codes, final, offsets, det, numerator


def _verdicts(dense: _Dense, params, found: LocatedEvents, dk: np.ndarray) -> np.ndarray:
    """Torque verdicts (indices into VERDICTS) of the DK events ``dk`` (indices into ``found``):
    in the compiled program, but those whose root cluster must be found one by one in NumPy
    (:func:`scpm.dynamics.singular_limit.verdicts_from_terms`)."""
    if not dk.size:
        return np.zeros(0, int)

    params = jax.device_put(params)

    def block(runs, q, row):
        return _expansion_verdicts(dense.models, params, runs, q, row, batching=dense.batching)

    columns = (found.runs[dk], found.described["q"][dk], np.arange(dk.size))
    codes, final, offsets, det, numerator = in_chunks(block, *columns, sizes=(BLOCK,))
    redo = ~final
    if redo.any():
        codes[redo] = verdicts_from_terms(offsets[redo], det[redo], numerator[redo])
    return codes
