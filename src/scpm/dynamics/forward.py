"""Forward dynamics of the closed loop in all joint coordinates: an independent check.

Coordinates z = (xi, phi_1, ..., phi_n): the output in the mechanism's chart at a
reference pose x_ref (pose = ``Mechanism.retract(x_ref, xi)``; for planar outputs
simply x_ref + xi) and every sub-chain's joints phi_i = [theta_ai, theta_pi]. The
Lagrangian is that of all bodies with the output body on its own (``chain_energy`` and
``output_energy_in_chart``), the constraints are all sub-chain closures
phi_i(x, phi_i) = 0 (eq. (11), ``sub_chain_closure``), and the actuator torques act
on the theta_ai. With C = D_z Phi, the accelerations and multipliers solve the KKT system

    [ M   C^T ] [ z''    ]   [ S^T tau - bias ]
    [ C   0   ] [ lambda ] = [ -C' z'         ]

(bias = c + g, C' z' the second derivative of Phi along z' at z'' = 0). At a DK
singularity with a regular IK, C keeps full rank: D_phi phi_i is block triangular (14)
with j_aa != 0 and J_pp nonsingular, so its phi columns alone span R^(nk); the motion
space Ker C is still n-dimensional and M is positive definite on it, so the system is
well posed through the crossing. It shares no partition, no (20) and no output-mass
distribution with the reduced solution (17)-(20).
"""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
from jax import Array

from scpm._cache import cached_jit
from scpm.dynamics.lagrangian import chains_energy, generalized_forces, output_energy_in_chart
from scpm.mechanisms.base import Mechanism, over_sub_chains
from scpm.mechanisms.inertia import DynamicParameters


def _split(mech: Mechanism, z: Array) -> tuple[Array, Array]:
    return z[: mech.n], z[mech.n :].reshape(mech.n, mech.k)


def _energy(mech: Mechanism, params: DynamicParameters, x_ref: Array, z: Array, dz: Array) -> tuple[Array, Array]:
    (xi, phis), (dxi, dphis) = _split(mech, z), _split(mech, dz)
    chains, output = chains_energy(mech, params, phis, dphis), output_energy_in_chart(mech, params, x_ref, xi, dxi)
    return chains[0] + output[0], chains[1] + output[1]


def closures(mech: Mechanism, x_ref: Array, z: Array) -> Array:
    """All sub-chain closures phi_i(retract(x_ref, xi), phi_i), stacked; shape (n k,)."""
    xi, phis = _split(mech, z)
    x = mech.retract(x_ref, xi)
    return over_sub_chains(mech, lambda i, phi_i: mech.sub_chain_closure(i, x, phi_i), phis).ravel()


def forward_dynamics(
    mech: Mechanism, params: DynamicParameters, x_ref: Array, z: Array, dz: Array, tau: Array
) -> dict[str, Array]:
    """Accelerations of the closed loop under actuator torques tau, at one state.

    Parameters
    ----------
    x_ref : Array, shape (n,)
        Reference pose of the output chart.
    z, dz : Array, shape (n + n k,)
        [xi, phi_1, ..., phi_n] and its rate (xi in path units, angles in rad).
    tau : Array, shape (n,)
        Actuator torques [N m].

    Returns
    -------
    dict
        ``ddz`` (n + n k,), ``multipliers`` (n k,), ``constraint_rank_ratio`` () =
        sigma_min / sigma_max of C (bounded away from 0 where the system is well posed),
        ``residual`` (n k,) = Phi(z).
    """
    own = dataclasses.replace(params, distribute_output=False)
    energy = partial(_energy, mech, own, x_ref)
    kinetic = lambda u, du: energy(u, du)[0]  # noqa: E731
    mass = jax.jacfwd(jax.grad(kinetic, argnums=1), argnums=1)(z, dz)
    bias = generalized_forces(energy, z, dz, jnp.zeros_like(dz))
    phi = partial(closures, mech, x_ref)
    jac = jax.jacfwd(phi)(z)
    drift = jax.jvp(lambda u: jax.jvp(phi, (u,), (dz,))[1], (z,), (dz,))[1]
    size, rows = z.shape[0], jac.shape[0]
    forces = jnp.zeros(size, dtype=z.dtype).at[mech.n + mech.k * jnp.arange(mech.n)].set(tau)
    kkt = jnp.block([[mass, jac.T], [jac, jnp.zeros((rows, rows), dtype=z.dtype)]])
    solution = jnp.linalg.solve(kkt, jnp.concatenate([forces - bias, -drift]))
    singular = jnp.linalg.svd(jac, compute_uv=False)
    return {
        "ddz": solution[:size],
        "multipliers": solution[size:],
        "constraint_rank_ratio": singular[-1] / singular[0],
        "residual": phi(z),
    }


@cached_jit
def forward_dynamics_batch(
    mech: Mechanism, params: DynamicParameters, x_ref: Array, z: Array, dz: Array, tau: Array
) -> dict[str, Array]:
    """:func:`forward_dynamics` at every row of x_ref (N, n), z, dz (N, n + n k) and tau (N, n).

    One state after the other (``lax.map``), not vmapped: the KKT solve and the singular
    values are LAPACK calls, and batched ones split the batch over XLA:CPU's thread pool,
    which deadlocked the HEXA's first ``scpm plan`` on a 2-core machine (every thread
    waiting, the process idle). One matrix per call runs on the calling thread.
    """
    return jax.lax.map(lambda row: forward_dynamics(mech, params, *row), (x_ref, z, dz, tau))


@cached_jit
def replay(
    mech: Mechanism, params: DynamicParameters, x_ref: Array, z0: Array, dz0: Array, tau: Array, step: Array
) -> tuple[Array, Array]:
    """Open-loop RK4 integration of the forward dynamics under a torque schedule, compiled.

    No constraint stabilisation (no Baumgarte terms, no projection): the KKT system
    keeps the constraint accelerations at zero, so the closure residual only drifts by
    the integration error.

    Parameters
    ----------
    x_ref : Array, shape (n,)
    z0, dz0 : Array, shape (n + n k,)
        Initial state.
    tau : Array, shape (2 N + 1, n)
        Torques at t0 + j step / 2, j = 0..2N (RK4 needs the half steps).
    step : Array, shape ()
        [s].

    Returns
    -------
    z, dz : Array, shape (N + 1, n + n k)
        The states at t0 + j step.
    """

    # RK4 as a loop over its four stages, each one call of the forward dynamics: a single
    # copy of that (large, for the HEXA) program in the compiled loop instead of four.
    shift = jnp.array([0.0, 0.5, 0.5, 1.0], dtype=z0.dtype) * step  # stage i at z + shift_i k_{i-1}
    weight = jnp.array([1.0, 2.0, 2.0, 1.0], dtype=z0.dtype) * step / 6.0

    def stage(i, carry):
        z, dz, kz, kv, sum_z, sum_v, torques = carry
        zi, dzi = z + shift[i] * kz, dz + shift[i] * kv
        kz, kv = dzi, forward_dynamics(mech, params, x_ref, zi, dzi, torques[i])["ddz"]
        return z, dz, kz, kv, sum_z + weight[i] * kz, sum_v + weight[i] * kv, torques

    def body(carry, torques):
        z, dz = carry
        zero = jnp.zeros_like(z)
        *_, sum_z, sum_v, _ = jax.lax.fori_loop(0, 4, stage, (z, dz, zero, zero, zero, zero, torques))
        z, dz = z + sum_z, dz + sum_v
        return (z, dz), (z, dz)

    # torques at the four stages of each step: t0, t0 + h/2 (twice), t0 + h
    schedule = jnp.stack([tau[:-1:2], tau[1::2], tau[1::2], tau[2::2]], axis=1)
    _, (zs, dzs) = jax.lax.scan(body, (z0, dz0), schedule)
    return jnp.concatenate([z0[None], zs]), jnp.concatenate([dz0[None], dzs])
