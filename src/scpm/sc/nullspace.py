"""The SC formulation: augmented coordinates and the null-space function (section 2.1).

With q = [s, theta_a] (eq. (6)) the closure becomes h(q) = f(g(s), theta_a) = 0
(eq. (7)), its tangent-space map D_q h = [D_s f | D_theta f] is n x (n+1) (eq. (8)),
and every solution of D_q h q' = 0 is q' = b n(q) (eq. (9)).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from scpm._linalg import det
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path


def closure(mech: Mechanism, path: Path, q: Array) -> Array:
    """h(q) = f(g(s), theta_a), eq. (7); q shape (n+1,), result shape (n,)."""
    return mech.constraint(path.point(q[0]), q[1:])


def closure_and_jacobian(mech: Mechanism, path: Path, q: Array) -> tuple[Array, Array]:
    """(D_q h, h) from two forward-mode passes; shapes (n, n+1), (n,).

    For the class of the paper D_theta f is diagonal (Proposition 1): row i depends on
    theta_ai alone. So one directional derivative along s gives the column j_s, and
    one along all of theta_a at once gives every j_aai, whatever n: two passes where a
    dense Jacobian would take n + 1. ``dense_augmented_jacobian`` is the check.
    """
    h = lambda u: closure(mech, path, u)  # noqa: E731
    along_s = jnp.zeros_like(q).at[0].set(1.0)
    along_theta = jnp.ones_like(q).at[0].set(0.0)
    value, j_s = jax.jvp(h, (q,), (along_s,))
    _, j_aa = jax.jvp(h, (q,), (along_theta,))
    return jnp.concatenate([j_s[:, None], jnp.diag(j_aa)], axis=1), value


def augmented_jacobian(mech: Mechanism, path: Path, q: Array) -> Array:
    """D_q h = [D_s f | D_theta f], shape (n, n+1), with D_theta f diagonal by construction."""
    return closure_and_jacobian(mech, path, q)[0]


def dense_augmented_jacobian(mech: Mechanism, path: Path, q: Array) -> Array:
    """D_q h by a full forward-mode Jacobian, shape (n, n+1): checks the diagonal structure."""
    return jax.jacfwd(lambda u: closure(mech, path, u))(q)


def output_jacobian(mech: Mechanism, q_x: Array, theta_a: Array) -> Array:
    """D_x f at (x, theta_a), shape (n, n): singular at DK singularities.

    Taken in the mechanism's chart at x (``Mechanism.retract``): plain coordinates for
    planar outputs, twist coordinates for a spatial pose, so that no parameterization
    singularity of the orientation enters det D_x f.
    """
    chart = jnp.zeros(mech.n, dtype=q_x.dtype)
    return jax.jacfwd(lambda xi: mech.constraint(mech.retract(q_x, xi), theta_a))(chart)


def null_vector_from_jacobian(d_q_h: Array) -> Array:
    """Eq. (10) from D_q h, whose columns 1..n must form a diagonal D_theta f.

    v0 = prod_k j_aak and v_i = -j_si prod_{k != i} j_aak; shape (n+1,). The products
    are written out over the static n, without division, so they hold where some
    j_aak = 0 and fuse into plain arithmetic inside compiled loops.
    """
    n = d_q_h.shape[0]
    j_s = [d_q_h[i, 0] for i in range(n)]
    j_aa = [d_q_h[i, i + 1] for i in range(n)]

    def product(values):
        out = jnp.ones((), dtype=d_q_h.dtype)
        for v in values:
            out = out * v
        return out

    v0 = product(j_aa)
    v = [-j_s[i] * product(j_aa[:i] + j_aa[i + 1 :]) for i in range(n)]
    return jnp.stack([v0, *v])


def null_vector(mech: Mechanism, path: Path, q: Array) -> Array:
    """Null-space function n(q) of eq. (10), shape (n+1,)."""
    return null_vector_from_jacobian(augmented_jacobian(mech, path, q))


def null_vector_minors(mech: Mechanism, path: Path, q: Array) -> Array:
    """General null-space function: signed maximal minors of D_q h, shape (n+1,).

    n_k = (-1)^k det(D_q h without column k). It spans Ker D_q h for any n x (n+1)
    matrix of full rank and equals eq. (10) when D_theta f is diagonal. It uses the
    dense Jacobian, so it is an independent route to eq. (10).
    """
    d_q_h = dense_augmented_jacobian(mech, path, q)
    size = d_q_h.shape[1]
    minors = [(-1.0) ** k * jnp.linalg.det(jnp.delete(d_q_h, k, axis=1, assume_unique_indices=True)) for k in range(size)]
    return jnp.stack(minors)


def row_scale(d_q_h: Array) -> Array:
    """prod_i |row_i of D_q h|: by Hadamard's inequality it bounds every |n_k|.

    Dividing n by it gives a dimensionless null vector with elements in [-1, 1], on
    which "zero" can be decided with one tolerance for any mechanism and units.
    """
    return jnp.prod(jnp.linalg.norm(d_q_h, axis=1))


def dk_measure(d_x_f: Array) -> Array:
    """det D_x f / prod_i |row_i of D_x f|, in [-1, 1]: zero exactly at DK singularities."""
    return dk_determinant_and_measure(d_x_f)[1]


def dk_determinant_and_measure(d_x_f: Array) -> tuple[Array, Array]:
    """(det D_x f, :func:`dk_measure`) from one determinant."""
    norms = jnp.linalg.norm(d_x_f, axis=1)
    determinant = det(d_x_f)
    return determinant, determinant / jnp.maximum(jnp.prod(norms), jnp.finfo(d_x_f.dtype).tiny)
