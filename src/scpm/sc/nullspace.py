"""The SC formulation: augmented coordinates and the null-space function (section 2.1).

With q = [s, theta_a] (eq. (6)) the closure becomes h(q) = f(g(s), theta_a) = 0
(eq. (7)), its tangent-space map D_q h = [D_s f | D_theta f] is n x (n+1) (eq. (8)),
and every solution of D_q h q' = 0 is q' = b n(q) (eq. (9)).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from scpm.mechanisms.base import Mechanism
from scpm.paths import Path


def closure(mech: Mechanism, path: Path, q: Array) -> Array:
    """h(q) = f(g(s), theta_a), eq. (7); q shape (n+1,), result shape (n,)."""
    return mech.constraint(path.point(q[0]), q[1:])


def augmented_jacobian(mech: Mechanism, path: Path, q: Array) -> Array:
    """D_q h = [D_s f | D_theta f] by forward-mode autodiff, shape (n, n+1)."""
    return jax.jacfwd(lambda u: closure(mech, path, u))(q)


def output_jacobian(mech: Mechanism, q_x: Array, theta_a: Array) -> Array:
    """D_x f at (x, theta_a), shape (n, n): singular at DK singularities."""
    return jax.jacfwd(mech.constraint, argnums=0)(q_x, theta_a)


def _products_without_each(values: Array) -> Array:
    """prod_{k != i} values[k] for each i, without division (safe where values[i] = 0)."""
    ones = jnp.ones((1,), dtype=values.dtype)
    before = jnp.cumprod(jnp.concatenate([ones, values[:-1]]))
    after = jnp.cumprod(jnp.concatenate([ones, values[::-1][:-1]]))[::-1]
    return before * after


def null_vector_from_jacobian(d_q_h: Array) -> Array:
    """Eq. (10) from D_q h, whose columns 1..n must form a diagonal D_theta f.

    v0 = prod_k j_aak and v_i = -j_si prod_{k != i} j_aak; shape (n+1,).
    """
    j_s = d_q_h[:, 0]
    j_aa = jnp.diagonal(d_q_h[:, 1:])
    return jnp.concatenate([jnp.prod(j_aa)[None], -j_s * _products_without_each(j_aa)])


def null_vector(mech: Mechanism, path: Path, q: Array) -> Array:
    """Null-space function n(q) of eq. (10), shape (n+1,)."""
    return null_vector_from_jacobian(augmented_jacobian(mech, path, q))


def null_vector_minors(mech: Mechanism, path: Path, q: Array) -> Array:
    """General null-space function: signed maximal minors of D_q h, shape (n+1,).

    n_k = (-1)^k det(D_q h without column k). It spans Ker D_q h for any n x (n+1)
    matrix of full rank and equals eq. (10) when D_theta f is diagonal.
    """
    d_q_h = augmented_jacobian(mech, path, q)
    size = d_q_h.shape[1]
    minors = [
        (-1.0) ** k * jnp.linalg.det(jnp.delete(d_q_h, k, axis=1, assume_unique_indices=True))
        for k in range(size)
    ]
    return jnp.stack(minors)


def row_scale(d_q_h: Array) -> Array:
    """prod_i |row_i of D_q h|: by Hadamard's inequality it bounds every |n_k|.

    Dividing n by it gives a dimensionless null vector with elements in [-1, 1], on
    which "zero" can be decided with one tolerance for any mechanism and units.
    """
    return jnp.prod(jnp.linalg.norm(d_q_h, axis=1))


def dk_measure(d_x_f: Array) -> Array:
    """det D_x f / prod_i |row_i of D_x f|, in [-1, 1]: zero exactly at DK singularities."""
    norms = jnp.linalg.norm(d_x_f, axis=1)
    return jnp.linalg.det(d_x_f) / jnp.maximum(jnp.prod(norms), jnp.finfo(d_x_f.dtype).tiny)
