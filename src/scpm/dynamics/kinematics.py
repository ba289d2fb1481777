"""Passive-joint kinematics along an SC trajectory (paper section 4.1).

Per sub-chain phi_i = [theta_ai, theta_pi] and the closure phi_i(x, phi_i) = 0 (eq. (11)),
partitioned as in (13)-(14): its first row is f_i, which does not involve the passive
joints. Positions come from the geometry; the passive rates solve (12),

    J_ppi theta_pi' = -(J_xpi x' + j_api theta_ai'),

and the accelerations are the derivative of that solution along the SC flow, taken by
automatic differentiation, so they are exact for the integrated motion.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from scpm._linalg import solve_small
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.sc.integrator import velocity
from scpm.sc.timelaw import TimeLaw


def joint_coordinates(mech: Mechanism, x: Array, theta_a: Array) -> Array:
    """phi, shape (n, k): row i = [theta_ai, theta_pi] from the geometry [rad]."""
    theta_p = mech.passive_joints(x, theta_a).reshape(mech.n, mech.k - 1)
    return jnp.concatenate([theta_a[:, None], theta_p], axis=1)


def closure_partition(mech: Mechanism, i: int, x: Array, phi_i: Array) -> dict[str, Array]:
    """The blocks of (13)-(14) for sub-chain i.

    Returns ``j_xa`` (n,), ``J_xp`` (k-1, n), ``j_aa`` (), ``j_ap`` (k-1,), ``J_pp`` (k-1, k-1).
    """
    d_x = jax.jacfwd(mech.sub_chain_closure, argnums=1)(i, x, phi_i)
    d_phi = jax.jacfwd(mech.sub_chain_closure, argnums=2)(i, x, phi_i)
    return {"j_xa": d_x[0], "J_xp": d_x[1:], "j_aa": d_phi[0, 0], "j_ap": d_phi[1:, 0], "J_pp": d_phi[1:, 1:]}


def passive_rates(mech: Mechanism, x: Array, dx: Array, phi: Array, dtheta_a: Array) -> Array:
    """theta_p' from (12), shape (n, k-1) [rad/s]."""
    rows = []
    for i in range(mech.n):
        blocks = closure_partition(mech, i, x, phi[i])
        rows.append(solve_small(blocks["J_pp"], -(blocks["J_xp"] @ dx + blocks["j_ap"] * dtheta_a[i])))
    return jnp.stack(rows)


def _positions_and_rates(mech: Mechanism, path: Path, law: TimeLaw, q: Array):
    dq = velocity(mech, path, law, q)
    x = path.point(q[0])
    dx = path.tangent(q[0]) * dq[0]
    phi = joint_coordinates(mech, x, q[1:])
    dphi = jnp.concatenate([dq[1:, None], passive_rates(mech, x, dx, phi, dq[1:])], axis=1)
    return (x, phi), (dx, dphi)


def chain_state(mech: Mechanism, path: Path, law: TimeLaw, q: Array) -> dict[str, Array]:
    """Output and joint positions, velocities and accelerations at one state q.

    Returns ``x``, ``dx``, ``ddx`` (n,) and ``phi``, ``dphi``, ``ddphi`` (n, k).
    """
    positions_and_rates = partial(_positions_and_rates, mech, path, law)
    ((x, phi), (dx, dphi)), (_, (ddx, ddphi)) = jax.jvp(positions_and_rates, (q,), (velocity(mech, path, law, q),))
    return {"x": x, "dx": dx, "ddx": ddx, "phi": phi, "dphi": dphi, "ddphi": ddphi}


def numerical_chain_state(t: np.ndarray, x: np.ndarray, phi: np.ndarray) -> dict[str, np.ndarray]:
    """The paper's procedure: velocities and accelerations by numerical differentiation.

    Second-order central differences of sampled positions (one-sided at the ends), as in
    section 5 ("Accelerations are obtained by numerical differentiation").

    Parameters
    ----------
    t : ndarray, shape (N,)
    x : ndarray, shape (N, n)
    phi : ndarray, shape (N, n, k)
        Joint angles; unwrapped in time before differencing.
    """
    phi = np.unwrap(phi, axis=0)
    dx = np.gradient(x, t, axis=0, edge_order=2)
    dphi = np.gradient(phi, t, axis=0, edge_order=2)
    return {
        "x": x,
        "dx": dx,
        "ddx": np.gradient(dx, t, axis=0, edge_order=2),
        "phi": phi,
        "dphi": dphi,
        "ddphi": np.gradient(dphi, t, axis=0, edge_order=2),
    }
