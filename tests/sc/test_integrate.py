"""Compiled RK4 integration of q' = b n(q), closure projection, and the sampled quantities.

Scenario of the paper's first five-bar example: a = l = m = 1, the line y = 1, start at
s0 = -0.7 in working mode [+1, -1], natural motion b = 1, RK4 at 0.01 s.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest

from scpm import CustomPath, EventKind, NaturalMotion, SpeedLaw, Status, simulate
from scpm.sc.integrator import integrate, project_to_closure, sample_trajectory, velocity
from scpm.sc.nullspace import closure, null_vector

S0 = -0.7
WORKING_MODE = jnp.array([1.0, -1.0])

_CLOSURE = jax.jit(jax.vmap(closure, in_axes=(None, None, 0)))
_TANGENT = jax.jit(jax.vmap(lambda path, s: path.tangent(s), in_axes=(None, 0)))


@jax.jit
def start_state(mech, path, s0=S0, working_mode=WORKING_MODE):
    """q0 = [s0, IK(g(s0))] on the closure."""
    s0 = jnp.asarray(s0, dtype=float)
    return jnp.concatenate([s0[None], mech.inverse_kinematics(path.point(s0), working_mode)])


def max_residual(mech, path, qs):
    return float(np.max(np.abs(np.asarray(_CLOSURE(mech, path, qs)))))


@pytest.fixture
def q0(five_bar, line_path):
    q = start_state(five_bar, line_path)
    assert max_residual(five_bar, line_path, q[None]) < 1e-14
    return q


def run(mech, path, law, q0, step, n_steps, correction_iterations):
    return integrate(mech, path, law, q0, jnp.asarray(step), n_steps=n_steps, correction_iterations=correction_iterations)


# -- closure drift ------------------------------------------------------------------
def test_closure_residual_with_and_without_correction(five_bar, line_path, q0):
    law = NaturalMotion.create(1.0)
    n_steps = 100_000
    qs, n_valid, status = run(five_bar, line_path, law, q0, 0.01, n_steps, correction_iterations=1)
    assert qs.shape == (n_steps + 1, 3)
    assert int(status) == Status.COMPLETED and int(n_valid) == n_steps + 1
    npt.assert_array_equal(np.asarray(qs[0]), np.asarray(q0))
    corrected = max_residual(five_bar, line_path, qs)
    # The motion is cyclic (section 5.1): s keeps sweeping the reachable part of the line.
    s = np.asarray(qs[:, 0])
    assert s.min() < -0.69 and s.max() > 0.69

    qs_open, n_valid_open, status_open = run(five_bar, line_path, law, q0, 0.01, n_steps, correction_iterations=0)
    assert int(status_open) == Status.COMPLETED and int(n_valid_open) == n_steps + 1
    drift = max_residual(five_bar, line_path, qs_open)
    # Measured (JAX 0.10.2 CPU, float64): corrected ~1.1e-15, open loop ~9.0e-6 over 1000 s.
    print(f"max |h(q)| over 1e5 steps: corrected {corrected:.3e}, open loop {drift:.3e}")
    assert corrected <= 1e-10
    assert drift > 1e-12
    assert drift > 100 * corrected


def test_project_to_closure_converges_quadratically(five_bar, line_path, q0):
    perturbed = np.asarray(q0) + np.array([1e-3, -2e-3, 1.5e-3])
    r0 = max_residual(five_bar, line_path, jnp.asarray(perturbed)[None])
    project = jax.jit(project_to_closure, static_argnums=3)
    r1 = max_residual(five_bar, line_path, project(five_bar, line_path, jnp.asarray(perturbed), 1)[None])
    r2 = max_residual(five_bar, line_path, project(five_bar, line_path, jnp.asarray(perturbed), 2)[None])
    assert r0 > 1e-3
    assert r1 < 10.0 * r0**2  # Gauss-Newton: quadratic
    assert r2 < 10.0 * r1**2 and r2 < 1e-10


# -- RK4 order ---------------------------------------------------------------------
def test_rk4_fourth_order_convergence(five_bar, line_path, q0):
    law = NaturalMotion.create(1.0)
    t_end = 1.0

    def end_state(step):
        qs, n_valid, status = run(five_bar, line_path, law, q0, step, int(round(t_end / step)), 0)
        assert int(status) == Status.COMPLETED
        return np.asarray(qs[-1])

    reference = end_state(0.00125)
    errors = [np.linalg.norm(end_state(step) - reference) for step in (0.02, 0.01, 0.005)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    # Measured: errors ~2.6e-6, 1.6e-7, 1.0e-8; ratios ~16.0, 16.1.
    print(f"RK4 errors at t = 1 s: {errors}, ratios {ratios}")
    for ratio in ratios:
        assert 10.0 < ratio < 22.0
    assert errors[1] < 1e-5


# -- sampled quantities --------------------------------------------------------------
def _central(values, step):
    """Fourth-order central difference (five-point stencil) of samples spaced ``step``."""
    return (values[:-4] - 8.0 * values[1:-3] + 8.0 * values[3:-1] - values[4:]) / (12.0 * step)


def _away_from_singularities(result, threshold=1e-2):
    """Interior samples whose normalised IK and DK determinants exceed ``threshold``."""
    ok = (np.abs(result["ik_measure"]) > threshold) & (np.abs(result["dk_measure"]) > threshold)
    return ok[2:-2]


def _check_time_derivatives(result, mech, path, step, rtol):
    mask = _away_from_singularities(result)
    assert mask.sum() > 0.5 * mask.size
    pairs = (("theta_a", "dtheta_a"), ("dtheta_a", "ddtheta_a"), ("s", "ds"), ("ds", "dds"), ("x", "dx"), ("dx", "ddx"))
    for name, rate in pairs:
        fd = _central(result[name], step)
        exact = result[rate][2:-2]
        scale = np.max(np.abs(exact))
        assert scale > 0
        err = np.abs(fd - exact)
        err = err.max(axis=1) if err.ndim == 2 else err
        npt.assert_array_less(err[mask], rtol * scale, err_msg=f"d/dt {name} != {rate}")
    # dx = g'(s) s' exactly.
    g_prime = np.asarray(_TANGENT(path, jnp.asarray(result["s"])))
    npt.assert_allclose(result["dx"], g_prime * result["ds"][:, None], rtol=1e-13, atol=1e-15)
    # The residual array is the closure residual of the samples.
    assert np.max(result["residual"]) < 1e-12


def test_sample_derivatives_natural_motion(five_bar, line_path, q0):
    step = 1e-3
    result = simulate(five_bar, line_path, NaturalMotion.create(1.0), q0, duration=3.0, step=step)
    assert result.status == Status.COMPLETED and result.success
    assert result.t.shape == (3001,) and result.q.shape == (3001, 3)
    npt.assert_allclose(result.t[1] - result.t[0], step)
    # Natural motion: q' = n(q).
    npt.assert_allclose(result["b"], 1.0)
    dq = np.column_stack([result["ds"], result["dtheta_a"]])
    npt.assert_allclose(dq, result["null_vector"], rtol=1e-13, atol=1e-14)
    # The trajectory reaches the workspace boundary (IK singularity, v0 = 0) and s'
    # changes sign there: trivial self-motion where a leg is stretched out, at
    # |g(s) - A_i| = l_i + m_i = 2, i.e. s = -+(sqrt(3) - 1) on y = 1.
    assert np.any(np.diff(np.sign(result["ds"])) != 0)
    trivial = [e for e in result.events if e.kind == EventKind.TRIVIAL_SELF_MOTION]
    assert len(trivial) >= 4
    npt.assert_allclose(np.abs([e.s for e in trivial]), np.sqrt(3.0) - 1.0, rtol=0, atol=1e-9)
    _check_time_derivatives(result, five_bar, line_path, step, rtol=1e-7)


def test_sample_derivatives_speed_law_on_circle(five_bar_asym):
    """The same identities with a state-dependent b and a curved path (g'' != 0)."""
    params = {"c": jnp.array([0.1, 1.0]), "r": jnp.asarray(0.4)}
    path = CustomPath(params=params, fn=lambda s, p: p["c"] + p["r"] * jnp.stack([jnp.cos(s / p["r"]), jnp.sin(s / p["r"])]))
    q0 = start_state(five_bar_asym, path, s0=0.0)
    assert max_residual(five_bar_asym, path, q0[None]) < 1e-14
    law = SpeedLaw.create(0.2, 0.8)
    step = 1e-3
    qs, n_valid, status = integrate(five_bar_asym, path, law, q0, jnp.asarray(step), n_steps=2000)
    assert int(status) == Status.COMPLETED and int(n_valid) == 2001
    result = {k: np.asarray(v) for k, v in sample_trajectory(five_bar_asym, path, law, qs).items()}
    result["ik_measure"] = result["null_normalized"][:, 0]
    # The law is obeyed on the trajectory.
    npt.assert_array_less(np.abs(result["dtheta_a"]), 0.8 * (1 + 1e-12))
    npt.assert_array_less(np.linalg.norm(result["dx"], axis=1), 0.2 * (1 + 1e-12))
    assert np.all(result["b"] > 0)
    assert np.linalg.norm(result["ddx"], axis=1).max() > 1e-2  # curvature is felt
    _check_time_derivatives(result, five_bar_asym, path, step, rtol=1e-7)


def test_velocity_is_b_times_null_vector(five_bar, line_path, q0):
    law = NaturalMotion.create(-2.0)
    v, n = jax.jit(lambda q: (velocity(five_bar, line_path, law, q), null_vector(five_bar, line_path, q)))(q0)
    assert np.linalg.norm(np.asarray(n)) > 0.1
    npt.assert_allclose(np.asarray(v), -2.0 * np.asarray(n), rtol=1e-15)


def test_negative_b_reverses_motion(five_bar, line_path, q0):
    fwd, _, _ = run(five_bar, line_path, NaturalMotion.create(1.0), q0, 0.01, 100, 1)
    back, _, _ = run(five_bar, line_path, NaturalMotion.create(-1.0), fwd[-1], 0.01, 100, 1)
    npt.assert_allclose(np.asarray(back[-1]), np.asarray(q0), atol=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"step": 0.0}, "step"),
        ({"step": np.nan}, "step"),
        ({"duration": -1.0}, "duration"),
        ({"duration": np.inf}, "duration"),
    ],
)
def test_simulate_rejects_bad_times(five_bar, line_path, q0, kwargs, field):
    with pytest.raises(ValueError, match=rf"^{field.replace('.', chr(92) + '.')}:"):
        simulate(five_bar, line_path, NaturalMotion.create(1.0), q0, **kwargs)
