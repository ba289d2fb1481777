"""Generic checks of a mechanism under the SC parameterization, shared by the spatial tests.

Each function asserts; the thresholds are those of issue 6 (the same as the planar
tests in test_three_rrr.py): automatic Jacobians against central differences (in the
mechanism's chart, i.e. along exp for a spatial pose), D_q h n = 0 to 1e-12 relative,
closure residual <= 1e-10 over 1e5 RK4 steps with the correction, the energy balance
to 1e-8 of the power scale, and the independent constrained formulation to 1e-10.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt

from scpm.dynamics.analysis import energy_balance
from scpm.dynamics.constrained import constrained_dynamics
from scpm.dynamics.kinematics import chain_state, joint_coordinates
from scpm.dynamics.reduced import reduced_dynamics
from scpm.sc.integrator import integrate
from scpm.sc.nullspace import (
    augmented_jacobian,
    closure,
    dense_augmented_jacobian,
    null_vector,
    null_vector_minors,
    output_jacobian,
)

_CLOSURE = jax.jit(closure)
_AUG_JAC = jax.jit(augmented_jacobian)
_DENSE_JAC = jax.jit(dense_augmented_jacobian)
_OUT_JAC = jax.jit(output_jacobian)
_NULL = jax.jit(null_vector)
_MINORS = jax.jit(null_vector_minors)
_CONSTRAINT_AT_CHART = jax.jit(lambda mech, x, xi, theta: mech.constraint(mech.retract(x, xi), theta))

# -- batched evaluations, compiled once per mechanism type (the per-mechanism tests use them)
batched_ik = jax.jit(jax.vmap(lambda mech, x, wm: mech.inverse_kinematics(x, wm), in_axes=(None, 0, 0)))
batched_constraint = jax.jit(jax.vmap(lambda mech, x, th: mech.constraint(x, th), in_axes=(None, 0, 0)))
batched_working_mode = jax.jit(jax.vmap(lambda mech, x, th: mech.working_mode(x, th), in_axes=(None, 0, 0)))
batched_reach = jax.jit(jax.vmap(lambda mech, x: mech.reach_margin(x), in_axes=(None, 0)))
batched_dk = jax.jit(jax.vmap(lambda mech, th, x: mech.direct_kinematics(th, x), in_axes=(None, 0, 0)))


def _chains_one(mech, x, theta):
    """phi from joint_coordinates, each leg's closure residual, forward kinematics and J_pp at (x, theta)."""
    phi = joint_coordinates(mech, x, theta)
    res = jnp.stack([mech.sub_chain_closure(i, x, phi[i]) for i in range(mech.n)])
    out = jnp.stack([mech.sub_chain_output(i, phi[i]) for i in range(mech.n)])
    d_phi = jnp.stack([jax.jacfwd(mech.sub_chain_closure, argnums=2)(i, x, phi[i]) for i in range(mech.n)])
    return phi, res, out, d_phi


batched_chains = jax.jit(jax.vmap(_chains_one, in_axes=(None, 0, 0)))


def central_jacobian(fn, u, h=1e-5):
    """Central differences of fn at u, shape (len(fn(u)), len(u))."""
    u = np.asarray(u, dtype=float)
    cols = []
    for k in range(u.size):
        e = np.zeros_like(u)
        e[k] = h
        cols.append((np.asarray(fn(u + e)) - np.asarray(fn(u - e))) / (2 * h))
    return np.stack(cols, axis=-1)


def check_augmented_jacobian_and_null_vector(mech, path, q) -> None:
    """D_q h against central differences, D_theta f diagonal, D_q h n = 0, n = signed minors."""
    n = mech.n
    q = np.asarray(q, dtype=float)
    jac = np.asarray(_AUG_JAC(mech, path, jnp.asarray(q)))
    assert jac.shape == (n, n + 1)
    fd = central_jacobian(lambda u: _CLOSURE(mech, path, jnp.asarray(u)), q)
    assert np.linalg.norm(jac - fd) <= 1e-7 * np.linalg.norm(jac)
    d_theta = np.asarray(_DENSE_JAC(mech, path, jnp.asarray(q)))[:, 1:]
    off = ~np.eye(n, dtype=bool)
    npt.assert_array_equal(d_theta[off], 0.0)
    npt.assert_allclose(fd[:, 1:][off], 0.0, atol=1e-9)
    null = np.asarray(_NULL(mech, path, jnp.asarray(q)))
    assert np.linalg.norm(null) > 1e-8
    assert np.linalg.norm(jac @ null) <= 1e-12 * np.linalg.norm(jac) * np.linalg.norm(null)
    minors = np.asarray(_MINORS(mech, path, jnp.asarray(q)))
    npt.assert_allclose(null, minors, rtol=0, atol=1e-12 * np.linalg.norm(null))


def check_output_jacobian(mech, x, theta) -> np.ndarray:
    """D_x f against central differences in the chart xi -> f(retract(x, xi)); returns D_x f."""
    jac = np.asarray(_OUT_JAC(mech, jnp.asarray(x), jnp.asarray(theta)))
    assert jac.shape == (mech.n, mech.n)
    fd = central_jacobian(
        lambda xi: _CONSTRAINT_AT_CHART(mech, jnp.asarray(x), jnp.asarray(xi), jnp.asarray(theta)), np.zeros(mech.n)
    )
    assert np.linalg.norm(jac - fd) <= 1e-7 * np.linalg.norm(jac)
    return jac


def long_run_residual(mech, path, law, q0, *, n_steps=100_000, step=0.01) -> tuple[float, int]:
    """(max_i |f_i| over every sample, number of samples) of n_steps corrected RK4 steps."""
    qs, n_valid, _ = integrate(
        mech, path, law, jnp.asarray(q0), jnp.asarray(step), n_steps=n_steps, correction_iterations=1, stop_at_stationary=False
    )
    residual = jax.jit(jax.vmap(lambda u: jnp.max(jnp.abs(closure(mech, path, u)))))(qs[: int(n_valid)])
    return float(jnp.max(residual)), int(n_valid)


@jax.jit
def _energy_rate_and_power(mech, params, path, law, q):
    return jax.vmap(partial(energy_balance, mech, params, path, law))(q)


@jax.jit
def _reduced_and_constrained(mech, params, path, law, q):
    st = jax.vmap(lambda u: chain_state(mech, path, law, u))(q)
    args = [st[k] for k in ("x", "dx", "ddx", "phi", "dphi", "ddphi")]
    reduced = jax.vmap(lambda *a: reduced_dynamics(mech, params, *a))(*args)
    full = jax.vmap(lambda *a: constrained_dynamics(mech, params, *a))(*args)
    return reduced["tau"], reduced["cond_dk"], full["tau"]


def check_energy_balance(mech, params, path, law, q) -> float:
    """d/dt (T + V) = sum tau_i theta_ai' to 1e-8 of the largest rate; returns that scale [W]."""
    rate, power = (np.asarray(v) for v in _energy_rate_and_power(mech, params, path, law, jnp.asarray(q)))
    scale = np.max(np.abs(rate))
    assert scale > 1e-3
    npt.assert_allclose(power, rate, rtol=0, atol=1e-8 * scale)
    return float(np.max(np.abs(power - rate)) / scale)


def check_constrained_formulation(mech, params, path, law, q, *, regular_cond=1e2) -> float:
    """Reduced (17)-(20) torques equal the constrained formulation's to 1e-10 (relative) at regular states."""
    tau, cond, tau_full = (np.asarray(v) for v in _reduced_and_constrained(mech, params, path, law, jnp.asarray(q)))
    regular = cond < regular_cond
    assert regular.sum() >= 0.8 * len(cond)
    tau, tau_full = tau[regular], tau_full[regular]
    scale = np.max(np.abs(tau_full), axis=1, keepdims=True)
    assert np.all(scale > 0)
    error = np.abs(tau - tau_full) / scale
    npt.assert_array_less(error, 1e-10)
    return float(error.max())


def spread(indices, count):
    """``count`` indices spread evenly over ``indices`` (repeats where there are fewer)."""
    indices = np.asarray(indices)
    return indices[np.linspace(0, len(indices) - 1, count).round().astype(int)]
