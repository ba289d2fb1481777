"""The reduced solution of the equation of motion, eqs. (17)-(20).

Per sub-chain, the passive rows of (15) give the passive multipliers

    w_pi = J_ppi^-T d_pi,   d_pi = M_pi phi_i'' + c_pi + g_pi            (17), (18)

and with them the active rows combine into

    tau + D_theta f w_a = d_a,
    d_ai = M_ai phi_i'' + c_ai + g_ai - j_api^T J_ppi^-T d_pi           (19)

while the output link's balance (16) becomes

    (D_x f)^T w_a = d_x - h,   h = sum_i J_xpi^T J_ppi^-T d_pi          (20)

with d_x = M_x x'' + c_x + g_x for an output body of its own, 0 when it is
distributed. D_theta f never appears inverted: the IK cannot spoil the dynamics. At a DK
singularity (20) is singular; it stays solvable, and the torque finite, exactly when
its right-hand side r = d_x - h is orthogonal to the kernel vector t of D_x f
(D_x f t = 0): the consistency condition t^T r = 0.

(20) is solved with Tikhonov damping at about ``RCOND`` times the largest singular
value of D_x f, so the torque is always a finite number; samples with cond(D_x f)
above ``ILL_CONDITIONED`` are flagged. All solves are unrolled arithmetic
(``scpm._linalg``): LAPACK calls, one per small matrix, would cost more than the maths.
"""

from __future__ import annotations

import jax.numpy as jnp
from jax import Array

from scpm._linalg import det_small, solve_small, symmetric_eigen
from scpm.dynamics.kinematics import closure_partition
from scpm.dynamics.lagrangian import (
    chain_generalized_forces,
    chains_energy,
    generalized_forces,
    output_energy,
    output_energy_in_chart,
)
from scpm.mechanisms.base import Mechanism, over_sub_chains
from scpm.mechanisms.inertia import DynamicParameters

RCOND = 1e-13
"""Damping of the solve of (20), relative to the largest singular value of D_x f."""

ILL_CONDITIONED = 1e8
"""cond(D_x f) above which a sample is flagged ``ill_conditioned``."""


def reduced_dynamics(
    mech: Mechanism,
    params: DynamicParameters,
    x: Array,
    dx: Array,
    ddx: Array,
    phi: Array,
    dphi: Array,
    ddphi: Array,
) -> dict[str, Array]:
    """Actuator torques and multipliers from (17)-(20) at one state.

    Parameters
    ----------
    x, dx, ddx : Array, shape (n,)
        Output pose (the representation of ``path.point``; a flat position and
        rotation for a spatial pose) and its chart velocity and acceleration (the
        twist and its rate for a spatial pose, see ``Mechanism.chart_velocity``).
    phi, dphi, ddphi : Array, shape (n, k)
        Joint coordinates [theta_ai, theta_pi] per sub-chain and their derivatives.

    Returns
    -------
    dict
        ``tau`` (n,) [N m for revolute actuators], ``w_a`` (n,), ``w_p`` (n, k-1),
        ``d_a`` (n,), ``d_p`` (n, k-1), ``h`` (n,), ``rhs`` (n,) = d_x - h,
        ``cond_dk`` () = cond(D_x f), ``sigma_min_dk`` () its smallest singular value,
        ``kernel`` (n,) = unit t with D_x f t ~ 0, ``d_theta_f`` (n,) the diagonal of D_theta f,
        ``consistency`` () = t^T (d_x - h), ``ill_conditioned`` () bool.
    """
    blocks = over_sub_chains(mech, lambda i, phi_i: closure_partition(mech, i, x, phi_i), phi)
    return _reduced_from_blocks(mech, params, blocks, x, dx, ddx, phi, dphi, ddphi)


def _reduced_from_blocks(mech, params, partition, x, dx, ddx, phi, dphi, ddphi, *, per_state=False) -> dict[str, Array]:
    """``reduced_dynamics`` with the sub-chains' ``closure_partition`` given (a dict of arrays stacked over the n sub-chains).

    ``per_state``: for the body of a loop over single states, where the Jacobi sweeps of
    D_x f^T D_x f stop once converged (``symmetric_eigen``'s ``until_converged``) instead
    of running their fixed count; under vmap a batch would wait for its slowest state.
    The eigenvalues, w_a and tau agree to round-off; the kernel t may come out of the
    other number of sweeps with the opposite sign or, where the smallest singular value
    of D_x f is repeated, as another unit vector of its singular subspace (t is defined
    only up to these).
    """
    n = mech.n

    def chain(i, blocks, phi_i, dphi_i, ddphi_i):
        d_i = chain_generalized_forces(mech, params, i, phi_i, dphi_i, ddphi_i)  # (15), Newton-Euler by autodiff
        w_pi = solve_small(blocks["J_pp"].T, d_i[1:])  # (17)
        return d_i[0] - blocks["j_ap"] @ w_pi, d_i[1:], w_pi, blocks["J_xp"].T @ w_pi  # (19), and a term of h

    d_a, d_p, w_p, h_terms = over_sub_chains(mech, chain, partition, phi, dphi, ddphi)
    h = jnp.sum(h_terms, axis=0)
    j_aa, d_x_f = partition["j_aa"], partition["j_xa"]
    # The output's generalized forces in the chart at x, where D_x f is taken (Mechanism.retract).
    chart = jnp.zeros(n, dtype=x.dtype)
    d_x = generalized_forces(lambda u, du: output_energy_in_chart(mech, params, x, u, du), chart, dx, ddx)
    rhs = d_x - h

    # Kernel and conditioning of D_x f from the eigenvectors V of D_x f^T D_x f; the
    # smallest singular value from the determinant, which float64 resolves to
    # eps * sigma_max (the eigenvalue would stop at sqrt(eps) * sigma_max).
    eigenvalues, eigenvectors = symmetric_eigen(d_x_f.T @ d_x_f, until_converged=per_state)
    smallest = jnp.argmin(eigenvalues)
    is_smallest = jnp.arange(n) == smallest
    others = jnp.where(is_smallest, 1.0, jnp.sqrt(jnp.maximum(eigenvalues, 0.0)))
    sigma_max = jnp.sqrt(jnp.max(eigenvalues))
    sigma_min = jnp.abs(det_small(d_x_f)) / jnp.maximum(jnp.prod(others), jnp.finfo(x.dtype).tiny)
    kernel = eigenvectors[:, smallest]

    # (20) with Tikhonov damping, w_a = argmin |D_x f^T w - rhs|^2 + damping^2 |w|^2, in
    # singular-value form: w_a = sum_i (D_x f v_i)(v_i^T rhs) / (sigma_i^2 + damping^2).
    # The damping (RCOND sigma_max) sits far below what the normal equations
    # D_x f D_x f^T + damping^2 I could resolve (eps sigma_max^2), so they would divide
    # by an exact zero at the singular instant; here each sigma_i^2 is exact enough
    # and the denominator never vanishes, so w_a is finite everywhere.
    sigma = jnp.where(is_smallest, sigma_min, others)
    damping2 = (RCOND**2) * jnp.sum(eigenvalues) + jnp.finfo(x.dtype).tiny
    w_a = (d_x_f @ eigenvectors) @ ((eigenvectors.T @ rhs) / (sigma**2 + damping2))
    tau = d_a - j_aa * w_a  # (19)
    cond = sigma_max / jnp.maximum(sigma_min, jnp.finfo(x.dtype).tiny)
    return {
        "tau": tau,
        "w_a": w_a,
        "w_p": w_p,
        "d_a": d_a,
        "d_p": d_p,
        "h": h,
        "rhs": rhs,
        "cond_dk": cond,
        "sigma_min_dk": sigma_min,
        "d_theta_f": j_aa,
        "d_x_f": d_x_f,
        "kernel": kernel,
        "consistency": kernel @ rhs,
        "ill_conditioned": cond > ILL_CONDITIONED,
    }


def mechanical_energy(mech: Mechanism, params: DynamicParameters, x, dx, phi, dphi) -> Array:
    """T + V of the whole mechanism [J]."""
    (kinetic, potential), (t_x, v_x) = chains_energy(mech, params, phi, dphi), output_energy(mech, params, x, dx)
    return kinetic + potential + t_x + v_x


__all__ = ["ILL_CONDITIONED", "RCOND", "mechanical_energy", "reduced_dynamics"]
