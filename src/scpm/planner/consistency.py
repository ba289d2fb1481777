"""The torque decomposition along the SC path and the consistency ODE of the time law.

Along the SC path q(sigma), dq/dsigma = n(q) (eq. (9) with b = 1), any time law is a
rate b = dsigma/dt > 0. With q' = b n and q'' = b' n + b^2 (D_q n) n, every velocity of
the mechanism is linear in b and every acceleration affine in (b', b^2); so are the
right-hand side r = d_x - h of (20) and the torques of (19):

    r(sigma)   = b' R1(sigma) + b^2 R2(sigma) + R0(sigma),
    tau(sigma) = b' P1(sigma) + b^2 P2(sigma) + P0(sigma),

R0 and P0 being the static (gravity) parts. ``torque_parts`` evaluates the reduced
dynamics (17)-(20) at (b, b') = (0, 0), (0, 1) and (1, 0) and subtracts. With
u = b^2, u_sigma = du/dsigma = 2 b db/dsigma = 2 b' (as b' = b db/dsigma), so in u the
decomposition is the classical TOPP form. The kernel part of w_a is
t^T r / sigma_min(D_x f), t the (near-)kernel vector of D_x f, and the torque stays
bounded through a DK singularity iff

    t^T r = (u_sigma / 2) A + u B + C = 0,   A = t^T R1, B = t^T R2, C = t^T R0

holds there (to the order of the zero of sigma_min). Over a window this is the linear
ODE u_sigma = -2 (u B + C) / A, which ``scpm.planner.consistency_ode`` solves on the traced path
as u = u* phi_h + phi_p (homogeneous and particular solutions), so that every crossing
value u* is available without integrating again.

t is only defined up to its sign; A, B, C change sign together and the ODE uses their
ratios, which do not.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jax import Array

from scpm._cache import cached_jit
from scpm.dynamics.kinematics import chain_state
from scpm.dynamics.reduced import reduced_dynamics
from scpm.mechanisms.base import Mechanism
from scpm.mechanisms.inertia import DynamicParameters
from scpm.paths import Path
from scpm.sc.nullspace import null_vector
from scpm.sc.timelaw import NaturalMotion

_STATE_KEYS = ("x", "dx", "ddx", "phi", "dphi", "ddphi")


def path_state(mech: Mechanism, path: Path, q: Array) -> dict[str, Array]:
    """Positions, rates and accelerations at q for the unit rate b = 1 (natural motion), see ``chain_state``."""
    return chain_state(mech, path, NaturalMotion(b0=jnp.ones((), dtype=q.dtype)), q)


def torque_parts(
    mech: Mechanism, params: DynamicParameters, path: Path, q: Array, scale: Array | None = None
) -> dict[str, Array]:
    """The decomposition r = b' R1 + b^2 R2 + R0, tau = b' P1 + b^2 P2 + P0 at one state q.

    One reduced-dynamics evaluation, vectorised over the three rates (b, b') = (0, 0),
    (0, scale[1]) and (scale[0], 0); the differences are divided by scale[1] and
    scale[0]^2.

    Parameters
    ----------
    q : Array, shape (n+1,)
        [s, theta_a] on the closure.
    scale : Array, shape (2,), optional
        Typical (|b|, |b'|) of the laws the parts will serve; default (1, 1). The parts
        are exact for any scale (the dynamics are affine in (b', b^2)), but at a DK
        singularity P0 is amplified by 1 / sigma_min and P2 = (tau(b) - P0) / b^2
        loses the digits of P0 when b is far below the rates used: a scale near the
        actual rates keeps them.

    Returns
    -------
    dict
        ``R0``, ``R1``, ``R2`` (n,) and ``P0``, ``P1``, ``P2`` (n,) [N m for revolute
        actuators, per unit of b' and b^2 in 1/s^2]: finite numbers (the solve of (20) is
        damped), but P1 and P2 grow like 1 / sigma_min at a DK singularity and only
        their consistent combination stays bounded. ``kernel`` t (n,) (unit, sign
        arbitrary); ``A``, ``B``, ``C`` () = t^T R1, t^T R2, t^T R0; ``sigma_min`` ()
        of D_x f; ``d_theta_f_kernel`` () = |D_theta f t|, the factor by which a
        kernel multiplier enters the torques (19); ``null`` (n+1,) = n(q).
    """
    st = path_state(mech, path, q)
    x, dx, ddx, phi, dphi, ddphi = (st[k] for k in _STATE_KEYS)
    scale = jnp.ones(2, dtype=q.dtype) if scale is None else jnp.asarray(scale, dtype=q.dtype)
    rates = jnp.array([[0.0, 0.0], [0.0, 1.0], [1.0, 0.0]], dtype=q.dtype) * scale  # rows (b, b')

    def at(rate):
        b, db = rate[0], rate[1]
        return reduced_dynamics(mech, params, x, b * dx, db * dx + b**2 * ddx, phi, b * dphi, db * dphi + b**2 * ddphi)

    out = jax.vmap(at)(rates)
    rhs, tau = out["rhs"], out["tau"]
    t = out["kernel"][2]
    r0, r1, r2 = rhs[0], (rhs[1] - rhs[0]) / scale[1], (rhs[2] - rhs[0]) / scale[0] ** 2
    return {
        "R0": r0,
        "R1": r1,
        "R2": r2,
        "P0": tau[0],
        "P1": (tau[1] - tau[0]) / scale[1],
        "P2": (tau[2] - tau[0]) / scale[0] ** 2,
        "kernel": t,
        "A": t @ r1,
        "B": t @ r2,
        "C": t @ r0,
        "sigma_min": out["sigma_min_dk"][2],
        "d_theta_f_kernel": jnp.linalg.norm(out["d_theta_f"][2] * t),
        "null": null_vector(mech, path, q),
    }


@cached_jit
def torque_parts_batch(
    mech: Mechanism, params: DynamicParameters, path: Path, q: Array, scale: Array | None = None
) -> dict[str, Array]:
    """:func:`torque_parts` at every row of q, shape (N, n+1); arrays of leading size N (one ``scale`` for all)."""
    return jax.vmap(lambda row: torque_parts(mech, params, path, row, scale))(q)
