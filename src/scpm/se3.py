"""Rotations and rigid poses for spatial output links: SO(3) helpers and the twist chart.

A spatial pose is carried as a flat 12-vector x = [p, R.ravel()] (position p [m] and
the rotation matrix R, row-major): a representation without parameterization
singularities, so that h(q) = f(g(s), theta_a) and D_s f never see an Euler angle.
Derivatives with respect to the pose go through the twist chart at x,

    retract(x, xi) = [p + xi[:3], exp(hat(xi[3:])) R],        xi in R^6,

whose velocity at xi = 0 is the twist (p', omega), omega the angular velocity in the
base frame (hat(omega) = R' R^T), and whose acceleration at xi = 0 is the twist's
rate (the chart is a second-order retraction: d/dt of J_l(xi) xi' at xi = 0 adds
(1/2) xi' x xi' = 0). D_x f in this chart is an n x 6 matrix that is singular only
at the mechanism's own DK singularities.

Every function is JAX-traceable and differentiable to any order, including at the
identity (``exp_so3`` switches to its Taylor series near 0 with the double-``where``
guard, so no NaN leaks into derivatives).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

_SMALL = 1e-2  # theta^2 below which exp uses its series: the next term is below 1e-18


def hat(w: Array) -> Array:
    """The skew matrix of w, shape (3, 3): hat(w) v = w x v."""
    zero = jnp.zeros((), dtype=w.dtype)
    return jnp.stack(
        [
            jnp.stack([zero, -w[2], w[1]]),
            jnp.stack([w[2], zero, -w[0]]),
            jnp.stack([-w[1], w[0], zero]),
        ]
    )


def vee(matrix: Array) -> Array:
    """The vector of the skew part of a (3, 3) matrix, shape (3,); vee(hat(w)) = w."""
    return 0.5 * jnp.stack([matrix[2, 1] - matrix[1, 2], matrix[0, 2] - matrix[2, 0], matrix[1, 0] - matrix[0, 1]])


def exp_so3(w: Array) -> Array:
    """Rodrigues' formula exp(hat(w)) = I + A hat(w) + B hat(w)^2, shape (3, 3).

    A = sin(t) / t and B = (1 - cos t) / t^2 with t = |w|, both written as functions of
    t^2, by their series below t^2 = 1e-2: smooth at w = 0 with exact derivatives.
    """
    t2 = jnp.dot(w, w)
    small = t2 < _SMALL
    safe = jnp.where(small, 1.0, t2)  # the closed form never sees t = 0, not even in a derivative
    t = jnp.sqrt(safe)
    a_closed, b_closed = jnp.sin(t) / t, (1.0 - jnp.cos(t)) / safe
    a_series = 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0 * (1.0 - t2 / 42.0 * (1.0 - t2 / 72.0)))
    b_series = 0.5 * (1.0 - t2 / 12.0 * (1.0 - t2 / 30.0 * (1.0 - t2 / 56.0 * (1.0 - t2 / 90.0))))
    a = jnp.where(small, a_series, a_closed)
    b = jnp.where(small, b_series, b_closed)
    k = hat(w)
    return jnp.eye(3, dtype=w.dtype) + a * k + b * (k @ k)


def log_so3(rotation) -> np.ndarray:
    """Rotation vector w with exp_so3(w) = rotation, |w| <= pi; NumPy, for checks and guesses.

    Not used inside the SC flow (it is not smooth at |w| = pi).
    """
    r = np.asarray(rotation, dtype=float)
    cos_t = np.clip(0.5 * (np.trace(r) - 1.0), -1.0, 1.0)
    t = np.arccos(cos_t)
    skew = 0.5 * np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    if t < 1e-6:
        return skew * (1.0 + t * t / 6.0)
    if np.pi - t < 1e-6:
        # Near a half turn the skew part vanishes: take the axis from R + I.
        sym = 0.5 * (r + np.eye(3))
        axis = sym[np.argmax(np.diag(sym))]
        return t * axis / np.linalg.norm(axis)
    return t / np.sin(t) * skew


def pose_vector(position: Array, rotation: Array) -> Array:
    """The flat pose [p, R.ravel()], shape (12,)."""
    return jnp.concatenate([position, rotation.reshape(9)])


def pose_parts(x: Array) -> tuple[Array, Array]:
    """(p (3,), R (3, 3)) of a flat pose (12,)."""
    return x[:3], x[3:12].reshape(3, 3)


def retract_pose(x: Array, xi: Array) -> Array:
    """The twist chart [p + xi[:3], exp(hat(xi[3:])) R], shape (12,); xi shape (6,) [m, rad]."""
    p, r = pose_parts(x)
    return pose_vector(p + xi[:3], exp_so3(xi[3:]) @ r)


def twist_from_rate(x: Array, dx: Array) -> Array:
    """Twist (p', omega), shape (6,), from the rate dx (12,) of the flat pose x.

    omega = vee(R' R^T) [rad/s] in the base frame; the skew part is taken, so a rate
    slightly off the tangent space of SO(3) gives the nearest twist.
    """
    _, r = pose_parts(x)
    _, dr = pose_parts(dx)
    return jnp.concatenate([dx[:3], vee(dr @ r.T)])


def pose_difference(x_a, x_b) -> np.ndarray:
    """(p_a - p_b, log(R_a R_b^T)), shape (6,): the chart coordinates of x_a at x_b; NumPy."""
    a, b = np.asarray(x_a, dtype=float), np.asarray(x_b, dtype=float)
    return np.concatenate([a[:3] - b[:3], log_so3(a[3:].reshape(3, 3) @ b[3:].reshape(3, 3).T)])


def newton_direct_kinematics(mech, theta_a: Array, x_guess: Array, iterations: int = 30) -> tuple[Array, Array]:
    """Direct kinematics from a nearby guess: Newton on f(x, theta_a) = 0 in the mechanism's chart.

    x <- retract(x, -(D_x f)^-1 f) with D_x f in the chart at x (twist coordinates for
    a spatial pose), a fixed number of iterations (traceable). Converges
    quadratically to the assembly mode nearest the guess, away from DK singularities.

    Returns
    -------
    x : Array, like x_guess
    residual : Array, shape ()
        max_i |f_i| at the returned pose.
    """

    def step(_, x):
        jac = jax.jacfwd(lambda xi: mech.constraint(mech.retract(x, xi), theta_a))(jnp.zeros(mech.n, dtype=x.dtype))
        return mech.retract(x, -jnp.linalg.solve(jac, mech.constraint(x, theta_a)))

    x = jax.lax.fori_loop(0, iterations, step, x_guess)
    return x, jnp.max(jnp.abs(mech.constraint(x, theta_a)))


def rotation_about(axis, angle: float) -> np.ndarray:
    """exp(angle hat(axis / |axis|)), NumPy, shape (3, 3)."""
    axis = np.asarray(axis, dtype=float)
    return np.asarray(exp_so3(jnp.asarray(angle * axis / np.linalg.norm(axis))))


__all__ = [
    "exp_so3",
    "hat",
    "log_so3",
    "newton_direct_kinematics",
    "pose_difference",
    "pose_parts",
    "pose_vector",
    "retract_pose",
    "rotation_about",
    "twist_from_rate",
    "vee",
]
