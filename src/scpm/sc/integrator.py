"""Compiled fixed-step integration of q' = b n(q) with closed-loop correction.

The paper integrates with classic RK4 at 0.01 s and keeps the solution on h(q) = 0 with
the command generator of its reference 18. Here the command generator closes the loop
on the position error after every step: a minimum-norm Gauss-Newton projection of q
onto h(q) = 0, which works at IK singularities too (it moves s as well as theta_a).

Only q travels through the compiled ``lax.scan``; every derived quantity (x, its
derivatives, determinants, passive joints) is evaluated afterwards, vectorised over
the samples, so the per-step path stays as short as the C reference.
"""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable
from functools import partial
from typing import TYPE_CHECKING, Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

from scpm._arrays import CHUNKS, in_chunks
from scpm._cache import cached_jit
from scpm._linalg import solve_spd
from scpm.mechanisms.base import Mechanism, trig_once
from scpm.paths import Path
from scpm.sc.nullspace import (
    augmented_jacobian,
    closure,
    closure_and_jacobian,
    dk_determinant_and_measure,
    null_vector_from_jacobian,
    output_jacobian,
    row_scale,
)
from scpm.sc.timelaw import TimeLaw
from scpm.sc.trajectory import Trajectory

if TYPE_CHECKING:
    from scpm.sc.accuracy import Accuracy
    from scpm.sc.dense import DenseOutput
    from scpm.sc.events import Event


class Status(enum.IntEnum):
    """Why an integration ended."""

    COMPLETED = 0
    STATIONARY_POINT = 1
    NON_FINITE = 2
    INACCURATE = 3
    """The run ended, but its error estimates exceed the tolerance (``SimulationResult.accuracy``)."""


STATUS_MESSAGES = {
    Status.COMPLETED: "The end of the time window was reached.",
    Status.STATIONARY_POINT: "The motion reached a stationary point (n(q) = 0) and stopped there.",
    Status.NON_FINITE: "The state became non-finite; the trajectory ends at the last finite sample.",
    Status.INACCURATE: "The run's error estimates exceed the tolerance; a smaller step would do.",
}


def velocity(mech: Mechanism, path: Path, law: TimeLaw, q: Array) -> Array:
    """The autonomous vector field q' = b(q) n(q), eq. (9); shape (n+1,)."""
    d_q_h = augmented_jacobian(mech, path, q)
    null = null_vector_from_jacobian(d_q_h)
    return law.b(q, null, path.tangent(q[0])) * null


def stationary_measure(mech: Mechanism, path: Path, q: Array) -> Array:
    """|n(q)| / prod_i |row_i of D_q h|, dimensionless; 0 at a stationary point."""
    d_q_h = augmented_jacobian(mech, path, q)
    return jnp.linalg.norm(null_vector_from_jacobian(d_q_h)) / jnp.maximum(row_scale(d_q_h), jnp.finfo(q.dtype).tiny)


def project_to_closure(mech: Mechanism, path: Path, q: Array, iterations: int | Array = 1) -> Array:
    """Minimum-norm Gauss-Newton steps q <- q - D_q h^T (D_q h D_q h^T)^-1 h(q).

    A relative damping of 1e-14 keeps the solve finite where D_q h loses rank
    (stationary points); elsewhere it changes nothing at float64 precision. The solve
    is an unrolled LDL^T: a LAPACK call would keep XLA:CPU from compiling the
    integration loop natively (8x slower per step). Several steps are one loop for
    mechanisms of :data:`ROLLED_FROM` degrees of freedom or more (traced once), and so
    are an ``iterations`` given as an array (a count the program takes as an argument).
    """

    def newton(q):
        jac, residual = closure_and_jacobian(mech, path, q)
        gram = jac @ jac.T
        damping = 1e-14 * jnp.trace(gram) / gram.shape[0] + jnp.finfo(q.dtype).tiny
        return q - jac.T @ solve_spd(gram + damping * jnp.eye(gram.shape[0]), residual)

    if isinstance(iterations, jax.Array) or (iterations > 1 and mech.n >= ROLLED_FROM):
        return jax.lax.fori_loop(0, iterations, lambda _, u: newton(u), q)
    for _ in range(iterations):
        q = newton(q)
    return q


ROLLED_FROM = 6
"""Degrees of freedom from which :func:`rk4_step` rolls its four stages into one loop
(and :func:`project_to_closure` its Newton steps).

Each stage evaluates the flow, and each Newton step the closure's Jacobian, whose code for
a six-leg robot (nested autodiff of the legs' closure) is large: inline copies of it
dominate the XLA compile time of the programs of a user's first run, and rolled they
compile once, with no slower a step. A small mechanism's flow compiles quickly, and there
a loop costs time every step (its stages no longer fuse), so the five-bar, 3-RRR and
Delta keep the unrolled stages."""

_STAGE_NODES = (0.0, 0.5, 0.5, 1.0)
_STAGE_WEIGHTS = (1.0, 2.0, 2.0, 1.0)


def _rk4_rolled(field, q: Array, step: Array) -> Array:
    """:func:`rk4_step` as one ``fori_loop`` over the stages, so the flow is traced once.

    Stage i evaluates k_i = field(q + c_i step k_(i-1)) (k_0 = 0) and adds w_i k_i to the
    sum in stage order, the same operations as the unrolled k1 + 2 k2 + 2 k3 + k4.
    """
    nodes, weights = jnp.asarray(_STAGE_NODES, q.dtype), jnp.asarray(_STAGE_WEIGHTS, q.dtype)

    def stage(i, carry):
        k, total = carry
        k = field(q + nodes[i] * step * k)
        return k, total + weights[i] * k

    zero = jnp.zeros_like(q)
    _, total = jax.lax.fori_loop(0, len(_STAGE_NODES), stage, (zero, zero))
    return q + (step / 6.0) * total


def rk4_step(mech: Mechanism, path: Path, law: TimeLaw, q: Array, step: Array) -> Array:
    """One classic fourth-order Runge-Kutta step of q' = b n(q); q shape (n+1,), step [s].

    Rolled into a loop over the stages for mechanisms of :data:`ROLLED_FROM` degrees
    of freedom or more (a static choice, by the mechanism's class)."""
    field = partial(velocity, mech, path, law)
    if mech.n >= ROLLED_FROM:
        return _rk4_rolled(field, q, step)
    k1 = field(q)
    k2 = field(q + 0.5 * step * k1)
    k3 = field(q + 0.5 * step * k2)
    k4 = field(q + step * k3)
    return q + (step / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _advance(mech, path, law, carry, step, correction_iterations, stop_at_stationary, stationary_tol):
    """One step of the integration loop: (q, status, n_valid) -> the same after an RK4
    step and its projection. A stop (stationary point, non-finite state) holds q."""
    q, status, n_valid = carry
    running = status == Status.COMPLETED
    if stop_at_stationary:
        at_stationary = stationary_measure(mech, path, q) < stationary_tol
        status = jnp.where(running & at_stationary, Status.STATIONARY_POINT, status)
        running = status == Status.COMPLETED
    q_next = rk4_step(mech, path, law, q, step)
    if correction_iterations:
        q_next = project_to_closure(mech, path, q_next, correction_iterations)
    finite = jnp.all(jnp.isfinite(q_next))
    status = jnp.where(running & ~finite, Status.NON_FINITE, status)
    running = status == Status.COMPLETED
    q_next = jnp.where(running, q_next, q)
    return q_next, status, n_valid + running.astype(n_valid.dtype)


def _start(q0: Array) -> tuple[Array, Array, Array]:
    return q0, jnp.asarray(Status.COMPLETED, dtype=jnp.int32), jnp.asarray(1, dtype=jnp.int32)


def integrate_sampled(
    mech: Mechanism,
    path: Path,
    law: TimeLaw,
    q0: Array,
    step: Array,
    sample: Callable[[Mechanism, Array], Any],
    *,
    n_steps: int,
    correction_iterations: int = 1,
    stop_at_stationary: bool = True,
    stationary_tol: float | Array = 1e-6,
) -> tuple[Array, Any, Array, Array]:
    """:func:`integrate` as a traceable function of a static ``n_steps``, for use inside
    another compiled program (the batch path maps it over runs), with ``sample(mech, q)`` (a
    pytree of arrays) evaluated at every sample in the same loop.

    Returns the samples (n_steps + 1, n+1), the pytree of ``sample``'s values with leaves of
    leading size n_steps + 1, n_valid and status (as :func:`integrate`).

    A sample's values and the step from it read the same joint angles' (cos, sin) pairs and
    Jacobians: in one loop body under ``trig_once`` XLA computes them once. The mechanism
    rides in the carry behind an optimization barrier, for the reason the torque loop
    gives (:func:`scpm.dynamics.analysis.inverse_dynamics_batch`): its reads stay in the loop.
    """

    def body(carried, _):
        mech, carry = carried
        mech = jax.lax.optimization_barrier(mech)
        values = sample(mech, carry[0])
        after = _advance(mech, path, law, carry, step, correction_iterations, stop_at_stationary, stationary_tol)
        return (mech, after), (carry[0], values)

    with trig_once():
        (mech, (q, status, n_valid)), (qs, values) = jax.lax.scan(body, (mech, _start(q0)), None, length=n_steps)
        last = sample(mech, q)
    values = jax.tree_util.tree_map(lambda every, end: jnp.concatenate([every, end[None]]), values, last)
    return jnp.concatenate([qs, q[None]]), values, n_valid, status


STEPS_PER_CALL = 16384
"""RK4 steps per call of the compiled integration loop. The programs serve every duration
and step, and a call's fixed cost (dispatch and transfers) stays small beside its steps'
time even for the five-bar, the cheapest step."""


@cached_jit(static_argnames=("correction_iterations", "stop_at_stationary"))
def _full_block(mech, path, law, q, status, n_valid, step, stationary_tol, *, correction_iterations, stop_at_stationary):
    """STEPS_PER_CALL steps from q as one ``lax.scan``, the fastest loop XLA:CPU compiles:
    (samples (STEPS_PER_CALL, n+1), q, status, n_valid)."""

    def body(carry, _):
        carry = _advance(mech, path, law, carry, step, correction_iterations, stop_at_stationary, stationary_tol)
        return carry, carry[0]

    (q, status, n_valid), buffer = jax.lax.scan(body, (q, status, n_valid), None, length=STEPS_PER_CALL)
    return buffer, q, status, n_valid


@cached_jit(static_argnames=("correction_iterations", "stop_at_stationary"), quick_when_short=True)
def _partial_block(
    mech, path, law, q, status, n_valid, step, stationary_tol, n_steps, *, correction_iterations, stop_at_stationary
):
    """Up to n_steps < STEPS_PER_CALL steps from q, a ``while_loop`` that ends at a stop:
    as :func:`_full_block`, rows past the last step unset. About 15 % slower per step than
    the scan, whose trip count XLA knows; it takes only a run's last, partial block."""

    def running(loop):
        i, (_, status, _), _ = loop
        return (i < n_steps) & (status == Status.COMPLETED)

    def body(loop):
        i, carry, buffer = loop
        carry = _advance(mech, path, law, carry, step, correction_iterations, stop_at_stationary, stationary_tol)
        return i + 1, carry, buffer.at[i].set(carry[0])

    start = (jnp.asarray(0, jnp.int32), (q, status, n_valid), jnp.zeros((STEPS_PER_CALL, q.shape[0]), q.dtype))
    _, (q, status, n_valid), buffer = jax.lax.while_loop(running, body, start)
    return buffer, q, status, n_valid


def integrate(
    mech: Mechanism,
    path: Path,
    law: TimeLaw,
    q0: ArrayLike,
    step: ArrayLike,
    *,
    n_steps: int,
    correction_iterations: int = 1,
    stop_at_stationary: bool = True,
    stationary_tol: ArrayLike = 1e-6,
) -> tuple[np.ndarray, int, Status]:
    """Integrate n_steps RK4 steps of q' = b n(q) from q0, compiled.

    The loop runs in calls of :data:`STEPS_PER_CALL` steps to two compiled programs per
    model structure (whole and partial blocks), whatever ``n_steps``; it ends at a stop.

    Returns
    -------
    q : ndarray, shape (n_steps + 1, n+1)
        Samples, q[0] = q0. After a stop the state is held constant.
    n_valid : int
        Number of meaningful samples.
    status : Status
        Why the integration ended.
    """
    # NumPy into the first call (no eager conversions); device arrays from call to call
    start = np.asarray(q0, dtype=float)
    step, tol = np.asarray(step, dtype=float), np.asarray(stationary_tol, dtype=float)
    options = {"correction_iterations": correction_iterations, "stop_at_stationary": stop_at_stationary}
    carry = (start, np.asarray(Status.COMPLETED, np.int32), np.asarray(1, np.int32))
    samples = np.empty((n_steps + 1, start.shape[0]))
    samples[0] = start
    for first in range(0, n_steps, STEPS_PER_CALL):
        count = min(n_steps - first, STEPS_PER_CALL)
        if count == STEPS_PER_CALL:
            buffer, *carry = _full_block(mech, path, law, *carry, step, tol, **options)
        else:
            buffer, *carry = _partial_block(mech, path, law, *carry, step, tol, np.asarray(count, np.int32), **options)
        samples[first + 1 : first + 1 + count] = np.asarray(buffer)[:count]
        if int(carry[1]) != Status.COMPLETED:
            break
    n_valid = int(carry[2])
    samples[n_valid:] = samples[n_valid - 1]  # held after a stop
    return samples, n_valid, Status(int(carry[1]))


def sample(mech: Mechanism, path: Path, law: TimeLaw, q: Array) -> dict[str, Array]:
    """Every derived quantity at one state q, shape (n+1,); exact derivatives by autodiff.

    q' = b n(q) and q'' = D_q(b n) q' (a Jacobian-vector product), so the
    accelerations are those of the SC flow itself, not finite differences.
    """
    field = partial(velocity, mech, path, law)
    d_q_h = augmented_jacobian(mech, path, q)
    null = null_vector_from_jacobian(d_q_h)
    dq, ddq = jax.jvp(field, (q,), (field(q),))
    x, g_prime, g_second = path.derivatives(q[0])
    theta_a = q[1:]
    d_x_f = output_jacobian(mech, x, theta_a)
    scale = row_scale(d_q_h)
    det_dk, dk = dk_determinant_and_measure(d_x_f)
    return {
        "s": q[0],
        "x": x,
        "dx": g_prime * dq[0],
        "ddx": g_second * dq[0] ** 2 + g_prime * ddq[0],
        "ds": dq[0],
        "dds": ddq[0],
        "theta_a": theta_a,
        "dtheta_a": dq[1:],
        "ddtheta_a": ddq[1:],
        "theta_p": mech.passive_joints(x, theta_a),
        "null_vector": null,
        "b": law.b(q, null, g_prime),
        "det_dk": det_dk,
        "det_ik": null[0],  # det D_theta f: D_theta f is diagonal, and v0 is its product
        "dk_measure": dk,
        "null_normalized": null / jnp.maximum(scale, jnp.finfo(q.dtype).tiny),
        "residual": jnp.max(jnp.abs(closure(mech, path, q))),
    }


@cached_jit(quick_when_short=True)
def _sample_rows(mech: Mechanism, path: Path, law: TimeLaw, q: Array) -> dict[str, Array]:
    return jax.vmap(sample, in_axes=(None, None, None, 0))(mech, path, law, q)


def sample_trajectory(mech: Mechanism, path: Path, law: TimeLaw, q) -> dict[str, np.ndarray]:
    """:func:`sample` at every row of q, shape (N, n+1); NumPy arrays of leading size N.

    Compiled for a few chunk sizes (:data:`scpm._arrays.CHUNKS`), whatever N.
    """
    return in_chunks(lambda part: _sample_rows(mech, path, law, part), np.asarray(q, dtype=float))


def sample_trajectory_precompile(mech: Mechanism, path: Path, law: TimeLaw, size: int) -> None:
    """Start compiling :func:`sample_trajectory`'s smaller chunk in the background; ``size`` = n+1."""
    _sample_rows.precompile(mech, path, law, np.zeros((CHUNKS[-1], size)))


@dataclasses.dataclass(frozen=True)
class SimulationResult:
    """A simulated SC trajectory. Every array is time-major, shape (N, ...).

    Attributes
    ----------
    trajectory : Trajectory
        The samples, named arrays with shapes and units (:class:`scpm.sc.trajectory.Trajectory`);
        ``result["x"]`` is ``result.trajectory.x``.
    events : list of Event
        Singularity events in time order.
    status : Status
    message : str
    sol : DenseOutput, optional
        The dense output: ``sol(t)`` is q at any time t [s] of the window, shape (n+1,)
        (or (len(t), n+1) for an array of times), as scipy's ``solve_ivp`` gives.
    accuracy : Accuracy, optional
        The run's integration and closure error estimates (:mod:`scpm.sc.accuracy`);
        past their tolerance the status is ``INACCURATE``.
    """

    trajectory: Trajectory
    events: list[Event]
    status: Status
    message: str
    sol: DenseOutput | None = None
    accuracy: Accuracy | None = None

    @property
    def t(self) -> np.ndarray:
        """Sample times [s], shape (N,)."""
        return self.trajectory.t

    @property
    def q(self) -> np.ndarray:
        """Samples of [s, theta_a], shape (N, n+1)."""
        return self.trajectory.q

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        """The trajectory's arrays by name, ``t`` and ``q`` included."""
        return self.trajectory.arrays()

    def __getitem__(self, name: str) -> np.ndarray:
        value = getattr(self.trajectory, name, None) if name in Trajectory.__dataclass_fields__ else None
        if value is None:
            raise KeyError(name)
        return value

    @property
    def success(self) -> bool:
        """Whether the run is finite and within its error tolerance."""
        return self.status not in (Status.NON_FINITE, Status.INACCURATE)
