"""The null-space function n(q) of eq. (10) and its relation to D_q h (eqs. (8), (9))."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest

from scpm import CustomPath, LinePath
from scpm.sc.nullspace import (
    augmented_jacobian,
    closure,
    dk_measure,
    null_vector,
    null_vector_from_jacobian,
    null_vector_minors,
    output_jacobian,
    row_scale,
)

MECHANISMS = ["five_bar", "five_bar_asym"]


def _circle(s, p):
    return p["c"] + p["r"] * jnp.stack([jnp.cos(p["w"] * s), jnp.sin(p["w"] * s)])


CIRCLE = CustomPath(params={"c": jnp.array([0.1, 0.9]), "r": jnp.asarray(0.6), "w": jnp.asarray(1.7)}, fn=_circle)
PATHS = {
    "line": LinePath.create([0.2, -0.3], [0.3, 2.0]),  # slanted, non-unit direction given
    "circle": CIRCLE,
}

_JAC = jax.jit(jax.vmap(augmented_jacobian, in_axes=(None, None, 0)))
_NULL = jax.jit(jax.vmap(null_vector, in_axes=(None, None, 0)))
_MINORS = jax.jit(jax.vmap(null_vector_minors, in_axes=(None, None, 0)))
_IK = jax.jit(jax.vmap(lambda mech, x, wm: mech.inverse_kinematics(x, wm), in_axes=(None, 0, 0)))
_REACH = jax.jit(jax.vmap(lambda mech, x: mech.reach_margin(x), in_axes=(None, 0)))
_POINT = jax.jit(jax.vmap(lambda path, s: path.point(s), in_axes=(None, 0)))
_CLOSURE = jax.jit(jax.vmap(closure, in_axes=(None, None, 0)))


def _rate(mech, path, q, b):
    """(d/dt h along q' = b n(q), n(q)) by a Jacobian-vector product."""
    n = null_vector(mech, path, q)
    return jax.jvp(lambda u: closure(mech, path, u), (q,), (b * n,))[1], n


_RATE = jax.jit(jax.vmap(_rate, in_axes=(None, None, 0, None)))


@pytest.fixture(params=MECHANISMS)
def mech(request):
    return request.getfixturevalue(request.param)


@pytest.fixture(params=sorted(PATHS))
def path(request):
    return PATHS[request.param]


def random_states(rng, count):
    """Arbitrary q = [s, theta_a]: not on the closure (the identities are algebraic)."""
    return np.column_stack([rng.uniform(-3.0, 3.0, count), rng.uniform(-np.pi, np.pi, (count, 2))])


def states_on_closure(mech, path, rng, count):
    """q with h(q) = 0: s where g(s) is reachable with margin, theta_a by IK."""
    s = rng.uniform(-3.0, 3.0, 20 * count)
    x = np.asarray(_POINT(path, jnp.asarray(s)))
    ok = np.all(np.asarray(_REACH(mech, jnp.asarray(x))) > 0.05, axis=1)
    s, x = s[ok][:count], x[ok][:count]
    assert len(s) == count, "not enough reachable path points"
    wm = rng.choice([-1.0, 1.0], size=(count, 2))
    theta = np.asarray(_IK(mech, jnp.asarray(x), jnp.asarray(wm)))
    return np.column_stack([s, theta])


def test_null_vector_annihilated_by_augmented_jacobian(mech, path, rng):
    q = random_states(rng, 200)
    jac = np.asarray(_JAC(mech, path, jnp.asarray(q)))
    null = np.asarray(_NULL(mech, path, jnp.asarray(q)))
    assert null.shape == (200, 3)
    residual = np.linalg.norm(np.einsum("kij,kj->ki", jac, null), axis=1)
    scale = np.linalg.norm(jac, axis=(1, 2)) * np.linalg.norm(null, axis=1)
    assert np.all(scale > 0)
    npt.assert_array_less(residual, 1e-12 * scale)


def test_null_vector_matches_eq_10_by_hand(mech, path, rng):
    """v0 = j_aa1 j_aa2, v1 = -j_s1 j_aa2, v2 = -j_s2 j_aa1 for n = 2."""
    q = random_states(rng, 50)
    jac = np.asarray(_JAC(mech, path, jnp.asarray(q)))
    null = np.asarray(_NULL(mech, path, jnp.asarray(q)))
    j_s, a1, a2 = jac[:, :, 0], jac[:, 0, 1], jac[:, 1, 2]
    expected = np.column_stack([a1 * a2, -j_s[:, 0] * a2, -j_s[:, 1] * a1])
    npt.assert_allclose(null, expected, rtol=1e-13, atol=1e-13 * np.max(np.abs(expected)))


def test_null_vector_equals_signed_minors(mech, path, rng):
    q = random_states(rng, 200)
    null = np.asarray(_NULL(mech, path, jnp.asarray(q)))
    minors = np.asarray(_MINORS(mech, path, jnp.asarray(q)))
    jac = np.asarray(_JAC(mech, path, jnp.asarray(q)))
    scale = np.maximum(row_scale_np(jac), np.linalg.norm(null, axis=1))
    npt.assert_array_less(np.linalg.norm(null - minors, axis=1), 1e-12 * scale)


def row_scale_np(jac):
    return np.prod(np.linalg.norm(jac, axis=2), axis=1)


def test_null_vector_from_jacobian_general_diagonal_matrix(rng):
    """Eq. (10) on a random 3 x 4 [j_s | diag]: D n = 0 and equal to numpy's minors."""
    for _ in range(20):
        j_s = rng.normal(size=3)
        diag = rng.normal(size=3)
        d = np.column_stack([j_s, np.diag(diag)])
        null = np.asarray(null_vector_from_jacobian(jnp.asarray(d)))
        npt.assert_allclose(d @ null, 0.0, atol=1e-13 * np.linalg.norm(d) * np.linalg.norm(null))
        minors = np.array([(-1.0) ** k * np.linalg.det(np.delete(d, k, axis=1)) for k in range(4)])
        npt.assert_allclose(null, minors, rtol=1e-12, atol=1e-14)


def test_null_vector_from_jacobian_with_a_zero_diagonal_entry():
    """At an IK singularity (j_aa1 = 0) eq. (10) must not divide by zero."""
    d = jnp.array([[2.0, 0.0, 0.0], [3.0, 0.0, 5.0]])
    null = np.asarray(null_vector_from_jacobian(d))
    npt.assert_array_equal(null, [0.0, -10.0, 0.0])
    npt.assert_allclose(np.asarray(d) @ null, 0.0, atol=0)


def test_null_vector_is_tangent_to_closure(mech, path, rng):
    """On h(q) = 0, moving along q' = b n(q) keeps h constant to first order."""
    q = states_on_closure(mech, path, rng, 100)
    assert np.max(np.abs(np.asarray(_CLOSURE(mech, path, jnp.asarray(q))))) < 1e-12
    jac = np.asarray(_JAC(mech, path, jnp.asarray(q)))
    for b in (1.0, -2.5):
        dh, n = (np.asarray(v) for v in _RATE(mech, path, jnp.asarray(q), b))
        assert np.all(np.linalg.norm(n, axis=1) > 0)
        scale = abs(b) * np.linalg.norm(jac, axis=(1, 2)) * np.linalg.norm(n, axis=1)
        npt.assert_array_less(np.linalg.norm(dh, axis=1), 1e-12 * scale)
    # A finite step along n leaves only a second-order residual, h = O(|step|^2), while a
    # step of the same size in a random direction leaves a first-order one.
    n = np.asarray(_NULL(mech, path, jnp.asarray(q)))
    delta = 1e-5 * n / np.linalg.norm(n, axis=1, keepdims=True)
    along = np.abs(np.asarray(_CLOSURE(mech, path, jnp.asarray(q + delta)))).max(axis=1)
    npt.assert_array_less(along, 100.0 * 1e-10)
    random_dir = rng.normal(size=q.shape)
    random_dir *= 1e-5 / np.linalg.norm(random_dir, axis=1, keepdims=True)
    across = np.abs(np.asarray(_CLOSURE(mech, path, jnp.asarray(q + random_dir)))).max(axis=1)
    assert np.median(across) > 1e3 * np.median(along)


def test_null_vector_at_workspace_boundary(five_bar, line_path):
    """Trivial self-motion (section 2.2): at the reach limit v0 = 0 but n != 0."""
    # Leg 1 stretched out: |x - A1| = l1 + m1 = 2 on y = 1 gives x = 1 - sqrt(3).
    s = 1.0 - np.sqrt(3.0)
    x = np.array([s, 1.0])
    theta = np.asarray(_IK(five_bar, jnp.asarray(x[None]), jnp.array([[1.0, -1.0]])))[0]
    q = jnp.asarray(np.concatenate([[s], theta]))[None]
    assert np.max(np.abs(np.asarray(_CLOSURE(five_bar, line_path, q)))) < 1e-12
    jac = np.asarray(_JAC(five_bar, line_path, q))[0]
    null = np.asarray(_NULL(five_bar, line_path, q))[0]
    scaled = null / row_scale_np(jac[None])[0]
    assert abs(scaled[0]) < 1e-7  # v0 = det D_theta f = 0: the IK singularity
    assert abs(scaled[1]) > 1e-3  # leg 1 still moves: not a stationary point
    npt.assert_allclose(jac @ null, 0.0, atol=1e-12 * np.linalg.norm(jac) * np.linalg.norm(null))


def test_row_scale_bounds_null_vector(mech, path, rng):
    """Hadamard: |n_k| <= prod_i |row_i of D_q h|."""
    q = random_states(rng, 200)
    jac = np.asarray(_JAC(mech, path, jnp.asarray(q)))
    null = np.asarray(_NULL(mech, path, jnp.asarray(q)))
    scale = np.asarray(jax.vmap(row_scale)(jnp.asarray(jac)))
    npt.assert_allclose(scale, row_scale_np(jac), rtol=1e-14)
    npt.assert_array_less(np.abs(null).max(axis=1), scale * (1 + 1e-12))


def test_dk_measure_in_unit_interval_and_zero_at_dk_singularity(five_bar):
    rng = np.random.default_rng(7)
    d = rng.normal(size=(50, 2, 2))
    values = np.asarray(jax.jit(jax.vmap(dk_measure))(jnp.asarray(d)))
    assert np.all(np.abs(values) <= 1.0)
    npt.assert_allclose(values, np.linalg.det(d) / np.prod(np.linalg.norm(d, axis=2), axis=1), rtol=1e-12)
    # Rods collinear: arms straight up, B1 = (1, 1), B2 = (-1, 1), output between them at (0, 1).
    measure = jax.jit(lambda mech, x, th: (mech.constraint(x, th), dk_measure(output_jacobian(mech, x, th))))
    x = jnp.array([0.0, 1.0])
    f, value = measure(five_bar, x, jnp.array([np.pi / 2, np.pi / 2]))
    assert np.max(np.abs(np.asarray(f))) < 1e-15
    assert abs(float(value)) < 1e-15
    # Rods perpendicular (B2 = (0, 0) below the output): the measure is +-1.
    f, value = measure(five_bar, x, jnp.array([np.pi / 2, 0.0]))
    assert np.max(np.abs(np.asarray(f))) < 1e-15
    assert abs(float(value)) == pytest.approx(1.0, rel=1e-14)
