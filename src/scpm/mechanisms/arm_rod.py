"""Legs of an actuated arm and a rod of fixed length to the platform (Delta, HEXA).

Leg i turns an arm of length l_i about a fixed actuator axis u_i through its base
joint A_i; the arm moves in the plane spanned by the outward direction w_i and the
up direction v_i (the plane normal to u_i), B_i = A_i + l_i (cos theta_i w_i -
sin theta_i v_i). A rod of length m_i joins B_i to the platform point P_i(x). Both
robots share this leg; they differ in the platform (a translating point for the
Delta, a pose for the HEXA) and in the passive joints at the rod's ends.

Closure with squared lengths, f_i = |P_i - B_i(theta_i)|^2 - m_i^2 [m^2]: it depends
on theta_i alone, so D_theta f is diagonal. Inverse kinematics in closed form, in the
leg's plane with P_i - A_i = (p_X, p_Y, p_Z) along (w_i, u_i, v_i):
p_X cos theta - p_Z sin theta = K_i, K_i = (|P_i - A_i|^2 + l_i^2 - m_i^2) / (2 l_i), so
theta_i = -atan2(p_Z, p_X) - w arccos(K_i / rho_i), rho_i = |(p_X, p_Z)|, with the
working mode w = sign(((B_i - A_i) x (P_i - A_i)) . u_i) (+1: elbow out) and
reach_margin = 1 - (K_i / rho_i)^2.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import Array

from scpm._arrays import device_array
from scpm.mechanisms.base import cos_sin, slender_inertia
from scpm.mechanisms.inertia import ChainBodies, DynamicParameters, OutputBody, check_masses


class ArmRodLegs:
    """The leg geometry, closure, inverse kinematics and working modes of arm-and-rod legs.

    A class using it provides ``l`` and ``m`` (n,) [m], ``platform_points(x)`` (n, 3) [m]
    and ``leg_axes()``: base joints A_i, outward w_i, actuator axes u_i and up
    directions v_i = w_i x u_i, each (n, 3).
    """

    # provided by the robot (its dataclass fields and its platform)
    l: Array
    m: Array

    def platform_points(self, x: Array) -> Array:
        raise NotImplementedError

    def leg_axes(self) -> tuple[Array, Array, Array, Array]:
        raise NotImplementedError

    def elbows(self, theta_a: Array) -> Array:
        """Arm tips B_i, shape (n, 3) [m]."""
        base, outward, _, up = self.leg_axes()
        c, s = cos_sin(theta_a)
        return base + self.l[:, None] * (c[:, None] * outward - s[:, None] * up)

    def _leg_geometry(self, x: Array):
        """(p_X, p_Z, rho, K / rho) per leg, shape (n,) each (see the module docstring)."""
        base, outward, _, up = self.leg_axes()
        d = self.platform_points(x) - base
        p_radial = jnp.sum(d * outward, axis=-1)
        p_up = jnp.sum(d * up, axis=-1)
        rho = jnp.maximum(jnp.sqrt(p_radial**2 + p_up**2), jnp.finfo(x.dtype).tiny ** 0.25)
        k = (jnp.sum(d**2, axis=-1) + self.l**2 - self.m**2) / (2.0 * self.l)
        return p_radial, p_up, rho, k / rho

    def constraint(self, x: Array, theta_a: Array) -> Array:
        rod = self.platform_points(x) - self.elbows(theta_a)
        return jnp.sum(rod**2, axis=-1) - self.m**2

    def reach_margin(self, x: Array) -> Array:
        *_, ratio = self._leg_geometry(x)
        return 1.0 - ratio**2

    def inverse_kinematics(self, x: Array, working_mode: Array) -> Array:
        p_radial, p_up, _, ratio = self._leg_geometry(x)
        return -jnp.arctan2(p_up, p_radial) - jnp.sign(working_mode) * jnp.arccos(jnp.clip(ratio, -1.0, 1.0))

    def working_mode(self, x: Array, theta_a: Array) -> Array:
        base, _, axis, _ = self.leg_axes()
        arm = self.elbows(theta_a) - base
        to_platform = self.platform_points(x) - base
        return jnp.where(jnp.sum(jnp.cross(arm, to_platform) * axis, axis=-1) >= 0.0, 1, -1)

    def _arm_rod_parameters(
        self, arm_masses, arm_inertias, rod_masses, rod_inertias, platform_mass, platform_inertia, gravity, distribute_output
    ) -> DynamicParameters:
        """Uniform slender arms and rods (centres of mass at mid-length), a rigid platform.

        ``platform_inertia``: principal moments about the platform's centre of mass
        [kg m^2], shape (3,), or None for a platform that does not rotate. Masses [kg],
        inertias about the body's centre for rotation across it [kg m^2], gravity
        [m/s^2] in the base frame; errors name the ``dynamics.*`` field.
        """
        n = len(np.asarray(self.l))
        arm, arm_i = check_masses("arm_masses", arm_masses, n), check_masses("arm_inertias", arm_inertias, n)
        rod, rod_i = check_masses("rod_masses", rod_masses, n), check_masses("rod_inertias", rod_inertias, n)
        plate = check_masses("platform_mass", platform_mass)
        if plate.shape != ():
            raise ValueError(f"platform_mass: expected one number, got shape {plate.shape}")
        plate_i = np.zeros((3, 3)) if platform_inertia is None else np.diag(check_masses("platform_inertia", platform_inertia, 3))
        g = np.asarray(gravity, dtype=float)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity: expected 3 finite numbers [m/s^2], got {np.asarray(gravity).tolist()}")
        l, m, zero = np.asarray(self.l), np.asarray(self.m), np.zeros(n)
        along = lambda length: np.stack([0.5 * length, zero, zero], axis=1)  # noqa: E731
        chains = ChainBodies(
            mass=device_array(np.stack([arm, rod], axis=1)),
            offset=device_array(np.stack([along(l), along(m)], axis=1)),
            inertia=device_array(np.stack([slender_inertia(arm_i), slender_inertia(rod_i)], axis=1)),
            link=(0, 2),
        )
        output = OutputBody(mass=device_array(plate), offset=device_array(np.zeros(3)), inertia=device_array(plate_i))
        return DynamicParameters(chains=chains, output=output, gravity=device_array(g), distribute_output=distribute_output)
