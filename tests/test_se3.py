"""SO(3)/SE(3) helpers and the pose path: exp/log, the twist chart, derivatives at the identity."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest

import scpm  # noqa: F401  (float64)
from scpm.io.scenario import parse_scenario
from scpm.paths import PATHS, PoseLinePath
from scpm.pipeline import ScenarioError
from scpm.se3 import exp_so3, hat, log_so3, pose_difference, pose_parts, retract_pose, twist_from_rate, vee


def np_expm(matrix, terms=40):
    """exp of a matrix by its Taylor series (independent of Rodrigues' formula)."""
    out, term = np.eye(3), np.eye(3)
    for k in range(1, terms):
        term = term @ matrix / k
        out = out + term
    return out


@pytest.mark.parametrize("scale", [0.0, 1e-9, 1e-4, 0.09, 0.11, 1.0, 3.0, 3.14159, 6.0, 7.5])
def test_exp_matches_the_matrix_series_on_both_sides_of_the_switch(rng, scale):
    for _ in range(5):
        w = rng.normal(size=3)
        w = scale * w / np.linalg.norm(w)
        r = np.asarray(exp_so3(jnp.asarray(w)))
        npt.assert_allclose(r, np_expm(np.asarray(hat(jnp.asarray(w)))), atol=2e-15 * max(1.0, scale**2))
        npt.assert_allclose(r @ r.T, np.eye(3), atol=1e-14)
        assert np.linalg.det(r) == pytest.approx(1.0, abs=1e-14)


def test_exp_derivatives_are_finite_and_right_at_zero():
    # First derivative at 0 is hat; the second, along w, is hat(w)^2 (the series' term).
    w = jnp.array([0.3, -0.2, 0.5])
    d1 = jax.jvp(exp_so3, (jnp.zeros(3),), (w,))[1]
    npt.assert_allclose(d1, hat(w), atol=1e-15)
    d2 = jax.jvp(lambda u: jax.jvp(exp_so3, (u,), (w,))[1], (jnp.zeros(3),), (w,))[1]
    npt.assert_allclose(d2, hat(w) @ hat(w), atol=1e-15)
    hessian = jax.hessian(lambda u: exp_so3(u)[0, 1])(jnp.zeros(3))
    assert np.all(np.isfinite(np.asarray(hessian)))


def test_hat_vee_and_log(rng):
    for _ in range(20):
        w = rng.normal(size=3)
        w = w / np.linalg.norm(w) * rng.uniform(0.0, np.pi - 1e-3)
        npt.assert_allclose(vee(hat(jnp.asarray(w))), w, atol=0)
        npt.assert_allclose(hat(jnp.asarray(w)) @ jnp.array([1.0, 2.0, 3.0]), np.cross(w, [1.0, 2.0, 3.0]), atol=1e-15)
        npt.assert_allclose(log_so3(exp_so3(jnp.asarray(w))), w, atol=1e-12)
    half = np.asarray(exp_so3(jnp.array([0.0, np.pi, 0.0])))
    npt.assert_allclose(np.abs(log_so3(half)), [0.0, np.pi, 0.0], atol=1e-9)


def _random_pose(rng):
    w = rng.normal(size=3)
    return jnp.concatenate([jnp.asarray(rng.normal(size=3)), exp_so3(jnp.asarray(w)).reshape(9)])


def test_retract_velocity_is_the_twist(rng):
    for _ in range(10):
        x = _random_pose(rng)
        xi_rate = jnp.asarray(rng.normal(size=6))
        _, dx = jax.jvp(lambda u, x=x: retract_pose(x, u), (jnp.zeros(6),), (xi_rate,))
        npt.assert_allclose(twist_from_rate(x, dx), xi_rate, atol=1e-14)
        # The rotation part of the rate is hat(omega) R: omega in the base frame.
        npt.assert_allclose(pose_parts(dx)[1], hat(xi_rate[3:]) @ pose_parts(x)[1], atol=1e-14)
        npt.assert_allclose(pose_difference(retract_pose(x, 0.1 * xi_rate), x), 0.1 * np.asarray(xi_rate), atol=1e-12)


def test_chart_is_a_second_order_retraction(rng):
    # Along any motion X(t), the chart coordinates c(t) = chart of X(t) at X(t0) have
    # c'' (t0) = d/dt of the twist at t0: the identity the dynamics relies on.
    w0, w1, w2 = (rng.normal(size=3) for _ in range(3))

    def motion(t):
        rotation = exp_so3(jnp.asarray(w0) + t * jnp.asarray(w1) + t**2 * jnp.asarray(w2))
        return jnp.concatenate([jnp.array([t, t**2, -(t**3)]), rotation.reshape(9)])

    t0, h = 0.3, 1e-3
    twist = lambda t: twist_from_rate(motion(t), jax.jacfwd(motion)(t))  # noqa: E731
    twist_rate = np.asarray(jax.jacfwd(twist)(t0))
    chart = [pose_difference(motion(t0 + k * h), motion(t0)) for k in (-1, 0, 1)]
    second = (chart[0] - 2 * chart[1] + chart[2]) / h**2
    npt.assert_allclose(second, twist_rate, atol=1e-5 * np.abs(twist_rate).max())


def test_pose_line_path():
    assert PATHS["pose_line"] is PoseLinePath
    path = PoseLinePath.create([0.1, 0.0, -0.4], [0.0, 0.2, 0.0], [0.0, 0.0, 0.5], [0.0, 0.0, 1.0])
    assert path.dim == 6
    for s in (-2.0, 0.0, 0.7, 4.0):  # beyond half a turn: no chart limit
        x = path.point(jnp.asarray(s))
        p, r = pose_parts(x)
        npt.assert_allclose(p, [0.1, 0.0, -0.4 + 0.5 * s], atol=1e-15)
        npt.assert_allclose(
            r,
            np_expm(np.asarray(hat(jnp.array([0.0, 0.0, s])))) @ np_expm(np.asarray(hat(jnp.array([0.0, 0.2, 0.0])))),
            atol=1e-14,
        )
        npt.assert_allclose(twist_from_rate(x, path.tangent(jnp.asarray(s))), [0.0, 0.0, 0.5, 0.0, 0.0, 1.0], atol=1e-14)
    with pytest.raises(ValueError, match="^direction:"):
        PoseLinePath.create([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="^rotation:"):
        PoseLinePath.create([0, 0, 0], [0, np.nan, 0], [0, 0, 1], [0, 0, 0])


def test_pose_line_in_a_scenario_names_bad_fields():
    data = {
        "mechanism": {
            "kind": "hexa",
            "pair_radius": 0.2,
            "motor_spacing": 0.08,
            "platform_radius": 0.08,
            "platform_spacing": 0.03,
            "l": [0.2] * 6,
            "m": [0.45] * 6,
        },
        "path": {
            "kind": "pose_line",
            "point": [0.0, 0.0, -0.45],
            "rotation": [0.0, 0.0, 0.0],
            "direction": [0.0, 0.0, 0.0],
            "rotation_rate": [0.0, 0.0, 1.0],
        },
        "start": {"s": 0.0, "working_mode": [1] * 6},
        "motion": {"duration": 1.0},
    }
    assert parse_scenario(data).path.dim == 6
    data["path"]["rotation_rate"] = [0.0, 1.0]
    with pytest.raises(ScenarioError, match="^path.rotation_rate:"):
        parse_scenario(data)
