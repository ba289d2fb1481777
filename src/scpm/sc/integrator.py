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
from functools import partial
from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from scpm._cache import cached_jit
from scpm._linalg import det, solve_spd
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.sc.nullspace import (
    augmented_jacobian,
    closure,
    closure_and_jacobian,
    dk_measure,
    null_vector_from_jacobian,
    output_jacobian,
    row_scale,
)
from scpm.sc.timelaw import TimeLaw
from scpm.sc.trajectory import Trajectory

if TYPE_CHECKING:
    from scpm.sc.dense import DenseOutput
    from scpm.sc.events import Event


class Status(enum.IntEnum):
    """Why an integration ended."""

    COMPLETED = 0
    STATIONARY_POINT = 1
    NON_FINITE = 2


STATUS_MESSAGES = {
    Status.COMPLETED: "The end of the time window was reached.",
    Status.STATIONARY_POINT: "The motion reached a stationary point (n(q) = 0) and stopped there.",
    Status.NON_FINITE: "The state became non-finite; the trajectory ends at the last finite sample.",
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


def project_to_closure(mech: Mechanism, path: Path, q: Array, iterations: int = 1) -> Array:
    """Minimum-norm Gauss-Newton steps q <- q - D_q h^T (D_q h D_q h^T)^-1 h(q).

    A relative damping of 1e-14 keeps the solve finite where D_q h loses rank
    (stationary points); elsewhere it changes nothing at float64 precision. The solve
    is an unrolled LDL^T: a LAPACK call would keep XLA:CPU from compiling the
    integration loop natively (8x slower per step).
    """
    for _ in range(iterations):
        jac, residual = closure_and_jacobian(mech, path, q)
        gram = jac @ jac.T
        damping = 1e-14 * jnp.trace(gram) / gram.shape[0] + jnp.finfo(q.dtype).tiny
        q = q - jac.T @ solve_spd(gram + damping * jnp.eye(gram.shape[0]), residual)
    return q


def rk4_step(mech: Mechanism, path: Path, law: TimeLaw, q: Array, step: Array) -> Array:
    """One classic fourth-order Runge-Kutta step of q' = b n(q)."""
    field = partial(velocity, mech, path, law)
    k1 = field(q)
    k2 = field(q + 0.5 * step * k1)
    k3 = field(q + 0.5 * step * k2)
    k4 = field(q + step * k3)
    return q + (step / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@cached_jit(static_argnames=("n_steps", "correction_iterations", "stop_at_stationary", "unroll"))
def integrate(
    mech: Mechanism,
    path: Path,
    law: TimeLaw,
    q0: Array,
    step: Array,
    *,
    n_steps: int,
    correction_iterations: int = 1,
    stop_at_stationary: bool = True,
    stationary_tol: float | Array = 1e-6,
    unroll: int = 1,
) -> tuple[Array, Array, Array]:
    """Integrate n_steps RK4 steps from q0, compiled.

    Returns
    -------
    q : Array, shape (n_steps + 1, n+1)
        Samples, q[0] = q0. After a stop the state is held constant.
    n_valid : Array, shape ()
        Number of meaningful samples (int).
    status : Array, shape ()
        A :class:`Status` code.
    """

    def body(carry, _):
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
        return (q_next, status, n_valid + running.astype(n_valid.dtype)), q_next

    init = (q0, jnp.asarray(Status.COMPLETED, dtype=jnp.int32), jnp.asarray(1, dtype=jnp.int32))
    (_, status, n_valid), qs = jax.lax.scan(body, init, None, length=n_steps, unroll=unroll)
    return jnp.concatenate([q0[None], qs]), n_valid, status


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
        "det_dk": det(d_x_f),
        "det_ik": det(d_q_h[:, 1:]),
        "dk_measure": dk_measure(d_x_f),
        "null_normalized": null / jnp.maximum(scale, jnp.finfo(q.dtype).tiny),
        "residual": jnp.max(jnp.abs(closure(mech, path, q))),
    }


@cached_jit
def sample_trajectory(mech: Mechanism, path: Path, law: TimeLaw, q: Array) -> dict[str, Array]:
    """:func:`sample` at every row of q, shape (N, n+1); arrays of leading size N."""
    return jax.vmap(sample, in_axes=(None, None, None, 0))(mech, path, law, q)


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
    """

    trajectory: Trajectory
    events: list[Event]
    status: Status
    message: str
    sol: DenseOutput | None = None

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
        return self.status != Status.NON_FINITE
