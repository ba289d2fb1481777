"""Inertial parameters of a mechanism: the bodies carried by each sub-chain and by the output link.

Every sub-chain i is a serial chain of k links, link j moved by joints 0..j of
phi_i = [theta_ai, theta_pi]; each body rides on one link, with its mass, its centre of
mass in the link frame and its rotational inertia about the centre of mass. Lumped
point masses are bodies with zero inertia. All sub-chains share one body layout; the
values may differ per sub-chain.

The output link carries a body too. With ``distribute_output`` (the paper's choice,
eq. (16)) its mass and inertia are split equally between the sub-chains, each share
moving with the output pose as that sub-chain's forward kinematics gives it; on the
closure this is the same Lagrangian, so the same torque, with other multipliers.
Otherwise the output link has an equation of motion of its own, and (16) gains its
inertial terms: sum_i (D_x phi_i)^T w_i = M_x x'' + c_x + g_x.
"""

from __future__ import annotations

import numpy as np
from jax import Array

from scpm._pytree import pytree_dataclass, static_field
from scpm.errors import ArgumentError


@pytree_dataclass
class ChainBodies:
    """Bodies on the sub-chains, one row per sub-chain.

    Attributes
    ----------
    mass : Array, shape (n, n_b)
        [kg].
    offset : Array, shape (n, n_b, d)
        Centre of mass in the frame of its link [m]; d = 2 (planar) or 3.
    inertia : Array, shape (n, n_b) planar, or (n, n_b, 3, 3) spatial
        Rotational inertia about the centre of mass [kg m^2].
    link : tuple of int, length n_b
        Index (0..k-1) of the link each body rides on.
    """

    mass: Array
    offset: Array
    inertia: Array
    link: tuple[int, ...] = static_field()


@pytree_dataclass
class OutputBody:
    """The output link's body.

    Attributes
    ----------
    mass : Array, shape ()
        [kg].
    offset : Array, shape (d,)
        Centre of mass in the output frame [m].
    inertia : Array, shape () planar, or (3, 3) spatial
        About the centre of mass [kg m^2].
    """

    mass: Array
    offset: Array
    inertia: Array


@pytree_dataclass
class DynamicParameters:
    """Everything the equation of motion needs beyond the geometry.

    Attributes
    ----------
    chains : ChainBodies
    output : OutputBody
    gravity : Array, shape (d,)
        Gravitational acceleration [m/s^2] in the base frame.
    distribute_output : bool
        Split the output body between the sub-chains (eq. (16) as in the paper).
    """

    chains: ChainBodies
    output: OutputBody
    gravity: Array
    distribute_output: bool = static_field(default=True)

    @property
    def planar(self) -> bool:
        return self.gravity.shape[0] == 2


def check_masses(field: str, values, count: int | None = None) -> np.ndarray:
    """Finite, non-negative masses or inertias; raises ArgumentError naming the field."""
    arr = np.asarray(values, dtype=float)
    if count is not None and arr.shape != (count,):
        raise ArgumentError(f"{field}: expected {count} values, got shape {tuple(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{field}: must be finite numbers, got {arr.tolist()}")
    if not np.all(arr >= 0):
        raise ArgumentError(f"{field}: must be non-negative, got {arr.tolist()}")
    return arr
