"""scpm._linalg: the small-matrix routines against NumPy, and free of LAPACK calls."""

import re
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import scpm  # noqa: F401  (float64)
from scpm._linalg import det, det_small, solve_small, symmetric_eigen


@pytest.mark.parametrize("size", [1, 2, 3, 4, 5, 6])
def test_det_and_solve_agree_with_numpy(size):
    rng = np.random.default_rng(size)
    for _ in range(20):
        matrix, rhs = rng.normal(size=(size, size)), rng.normal(size=size)
        scale = np.prod(np.linalg.norm(matrix, axis=1))  # Hadamard bound: the round-off scale of det
        assert abs(float(det(jnp.asarray(matrix))) - np.linalg.det(matrix)) <= 1e-13 * scale
        assert abs(float(det_small(jnp.asarray(matrix))) - np.linalg.det(matrix)) <= 1e-13 * scale
        solution = np.asarray(solve_small(jnp.asarray(matrix), jnp.asarray(rhs)))
        np.testing.assert_allclose(matrix @ solution, rhs, atol=1e-10 * np.linalg.cond(matrix))


def test_det_of_a_singular_matrix_is_zero_without_nan():
    matrix = jnp.asarray(np.outer(np.arange(1.0, 7.0), np.ones(6)))  # rank 1, and a zero pivot on the way
    assert float(det(matrix)) == 0.0


@pytest.mark.parametrize("size", [2, 4, 6])
def test_det_lowers_without_custom_calls(size):
    # Batched LAPACK LU (jnp.linalg.det above 3 x 3) deadlocked XLA:CPU's 2-thread pool in
    # the HEXA's per-sample determinants; a stored program calling LAPACK needs jaxlib's
    # kernels initialised first. scpm's det must stay plain arithmetic.
    text = jax.jit(jax.vmap(det)).lower(jnp.ones((8, size, size))).as_text()
    assert not re.findall(r"custom_call", text)


@pytest.mark.parametrize("size", [2, 3, 4, 6])
def test_symmetric_eigen_agrees_with_lapack_on_gram_matrices_near_rank_loss(size):
    # Gram matrices A^T A as the reduced solve meets them (cond(D_x f) up to 1e9, so
    # eigenvalue ratios to 1e18), batched as in the vmapped paths and mapped as in the
    # torque loop, with the fixed sweeps and stopped once converged (the torque loop's):
    # V diagonalizes G to round-off of |G| and stays orthonormal.
    rng = np.random.default_rng(size)
    a = rng.normal(size=(64, size, size))
    a[1::2, :, 0] = a[1::2, :, 1] * (1.0 + 10.0 ** rng.uniform(-9, -3, size=(32, 1)))
    gram = np.einsum("bji,bjk->bik", a, a)
    converged = partial(symmetric_eigen, until_converged=True)
    for run in (
        jax.vmap(symmetric_eigen),
        lambda g: jax.lax.map(symmetric_eigen, g),
        jax.vmap(converged),
        lambda g: jax.lax.map(converged, g),
    ):
        values, vectors = (np.asarray(v) for v in jax.jit(run)(gram))
        scale = np.abs(gram).max(axis=(1, 2))[:, None, None]
        assert (np.abs(gram @ vectors - vectors * values[:, None, :]) / scale).max() <= 1e-15 * 8 * size
        assert np.abs(np.einsum("bji,bjk->bik", vectors, vectors) - np.eye(size)).max() <= 1e-14
        reference = np.sort(np.linalg.eigvalsh(gram), axis=1)
        np.testing.assert_allclose(np.sort(values, axis=1), reference, rtol=0, atol=1e-14 * scale[:, :, 0].max())
    text = jax.jit(jax.vmap(symmetric_eigen)).lower(jnp.asarray(gram)).as_text()
    assert not re.findall(r"custom_call", text)


def test_converged_jacobi_stops_before_the_sweeps_it_does_not_need():
    # A diagonal matrix takes no sweep (V = I exactly), where the fixed sweeps turn its
    # columns about (each rotation of a zero a_pq by 90 degrees where a_qq < a_pp); a
    # random Gram matrix still comes out diagonalized (the accuracy near rank loss: the
    # test above).
    diagonal = jnp.diag(jnp.array([3.0, 1.0, 2.0]))
    assert np.array_equal(np.asarray(symmetric_eigen(diagonal, until_converged=True)[1]), np.eye(3))
    assert not np.array_equal(np.asarray(symmetric_eigen(diagonal)[1]), np.eye(3))
    a = np.random.default_rng(7).normal(size=(3, 3))
    gram = a.T @ a
    values, vectors = (np.asarray(v) for v in symmetric_eigen(jnp.asarray(gram), until_converged=True))
    assert np.abs(gram @ vectors - vectors * values).max() <= 1e-14 * np.abs(gram).max()
