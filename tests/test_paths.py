"""Output-link paths x = g(s): normalisation, autodiff derivatives and argument checks."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest

from scpm import CustomPath, LinePath

_DERIVATIVES = jax.jit(jax.vmap(lambda path, s: path.derivatives(s), in_axes=(None, 0)))
_POINT = jax.jit(jax.vmap(lambda path, s: path.point(s), in_axes=(None, 0)))
_TANGENT = jax.jit(jax.vmap(lambda path, s: path.tangent(s), in_axes=(None, 0)))


def _circle(s, p):
    """Circle of radius r about c, angular rate w per unit s."""
    return p["c"] + p["r"] * jnp.stack([jnp.cos(p["w"] * s + p["phase"]), jnp.sin(p["w"] * s + p["phase"])])


def circle_path(c=(0.1, 0.9), r=0.6, w=1.7, phase=0.3):
    params = {"c": jnp.asarray(c), "r": jnp.asarray(r), "w": jnp.asarray(w), "phase": jnp.asarray(phase)}
    return CustomPath(params=params, fn=_circle)


def test_line_direction_is_normalised_and_s_is_arc_length(rng):
    path = LinePath.create([0.5, -1.0], [3.0, 4.0])
    npt.assert_allclose(np.asarray(path.direction), [0.6, 0.8], rtol=1e-15)
    npt.assert_allclose(np.asarray(path.point0), [0.5, -1.0])
    assert path.dim == 2
    s = rng.uniform(-5, 5, size=(50, 2))
    p0 = np.asarray(_POINT(path, jnp.asarray(s[:, 0])))
    p1 = np.asarray(_POINT(path, jnp.asarray(s[:, 1])))
    npt.assert_allclose(np.linalg.norm(p1 - p0, axis=1), np.abs(s[:, 1] - s[:, 0]), rtol=1e-13)
    # Moving in +s goes along +direction.
    npt.assert_allclose(p1 - p0, (s[:, 1] - s[:, 0])[:, None] * np.array([0.6, 0.8]), atol=1e-13)


def test_line_path_in_three_dimensions():
    path = LinePath.create([0.0, 0.0, 1.0], [0.0, 2.0, 0.0])
    assert path.dim == 3
    npt.assert_allclose(np.asarray(path.point(jnp.asarray(1.5))), [0.0, 1.5, 1.0])


def test_line_derivatives(line_path, rng):
    s = rng.uniform(-3, 3, 20)
    g, g1, g2 = (np.asarray(v) for v in _DERIVATIVES(line_path, jnp.asarray(s)))
    npt.assert_allclose(g, np.column_stack([s, np.ones_like(s)]), atol=1e-15)
    npt.assert_allclose(g1, np.tile([1.0, 0.0], (20, 1)), atol=1e-15)
    npt.assert_allclose(g2, 0.0, atol=1e-15)


@pytest.mark.parametrize(
    "path",
    [LinePath.create([0.2, -0.3], [0.3, 2.0]), circle_path(), circle_path(c=(-1.0, 2.0), r=2.5, w=-0.4, phase=2.0)],
    ids=["line", "circle", "circle2"],
)
def test_derivatives_match_finite_differences(path, rng):
    s = rng.uniform(-3, 3, 30)
    h = 1e-4
    g, g1, g2 = (np.asarray(v) for v in _DERIVATIVES(path, jnp.asarray(s)))
    gp, gm = (np.asarray(_POINT(path, jnp.asarray(s + d))) for d in (h, -h))
    npt.assert_allclose(g, np.asarray(_POINT(path, jnp.asarray(s))), rtol=0, atol=1e-15)
    scale = np.max(np.abs(g1)) + 1.0
    npt.assert_allclose(g1, (gp - gm) / (2 * h), rtol=0, atol=1e-7 * scale)
    npt.assert_allclose(g2, (gp - 2 * g + gm) / h**2, rtol=0, atol=1e-5 * scale)
    npt.assert_allclose(np.asarray(_TANGENT(path, jnp.asarray(s))), g1, rtol=1e-14, atol=1e-15)


def test_circle_derivatives_are_analytic(rng):
    c, r, w, phase = np.array([0.1, 0.9]), 0.6, 1.7, 0.3
    path = circle_path(c=c, r=r, w=w, phase=phase)
    assert path.dim == 2
    s = rng.uniform(-4, 4, 40)
    g, g1, g2 = (np.asarray(v) for v in _DERIVATIVES(path, jnp.asarray(s)))
    angle = w * s + phase
    npt.assert_allclose(g, c + r * np.column_stack([np.cos(angle), np.sin(angle)]), rtol=1e-14, atol=1e-15)
    npt.assert_allclose(g1, r * w * np.column_stack([-np.sin(angle), np.cos(angle)]), rtol=1e-13, atol=1e-15)
    npt.assert_allclose(g2, -r * w**2 * np.column_stack([np.cos(angle), np.sin(angle)]), rtol=1e-13, atol=1e-15)
    # |g'| = r |w| is constant; g'' points to the centre.
    npt.assert_allclose(np.linalg.norm(g1, axis=1), r * abs(w), rtol=1e-14)
    npt.assert_allclose(np.einsum("ij,ij->i", g2, g - c), -(r**2) * w**2, rtol=1e-13)


def test_custom_path_new_params_change_result():
    """params are pytree leaves: the same compiled function honours new values."""
    a, b = circle_path(r=0.5), circle_path(r=2.0)
    s = jnp.zeros(3)
    ga = np.asarray(_POINT(a, s))
    gb = np.asarray(_POINT(b, s))
    npt.assert_allclose(gb - np.array([0.1, 0.9]), 4.0 * (ga - np.array([0.1, 0.9])), rtol=1e-14)


@pytest.mark.parametrize("direction", [[0.0, 0.0], [0.0, -0.0]])
def test_zero_direction_raises(direction):
    with pytest.raises(ValueError, match=r"^direction:"):
        LinePath.create([0.0, 1.0], direction)


def test_tiny_direction_is_only_a_direction():
    path = LinePath.create([0.0, 1.0], [1e-200, 0.0])
    npt.assert_allclose(np.asarray(path.direction), [1.0, 0.0], rtol=1e-15)


@pytest.mark.parametrize("direction", [[1.0, 0.0, 0.0], [1.0], [[1.0, 0.0]]])
def test_direction_shape_mismatch_raises(direction):
    with pytest.raises(ValueError, match=r"^direction:"):
        LinePath.create([0.0, 1.0], direction)


@pytest.mark.parametrize(
    "point",
    [[np.nan, 1.0], [0.0, np.inf], 1.0, [[0.0, 1.0]]],
    ids=["nan", "inf", "scalar", "matrix"],
)
def test_bad_point_raises(point):
    with pytest.raises(ValueError, match=r"^point:"):
        LinePath.create(point, [1.0, 0.0])


# A non-finite direction must be reported against path.direction, not path.point.
@pytest.mark.parametrize("direction", [[np.nan, 1.0], [1.0, np.inf]], ids=["nan", "inf"])
def test_non_finite_direction_names_direction(direction):
    with pytest.raises(ValueError, match=r"^direction:"):
        LinePath.create([0.0, 1.0], direction)


# A huge but finite direction must not overflow the norm into a zero direction
# (a degenerate path with D_s g = 0).
def test_huge_direction_is_normalised_not_zeroed():
    try:
        path = LinePath.create([0.0, 1.0], [1e300, 1e300])
    except ValueError as err:
        assert str(err).startswith("direction:")
    else:
        npt.assert_allclose(np.linalg.norm(np.asarray(path.direction)), 1.0, rtol=1e-14)
