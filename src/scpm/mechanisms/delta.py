"""The Delta robot (Clavel 1988): three R-(SS)2 legs, a translating platform.

Three arms, each turned by a motor on the base, carry parallelogram forearms (two
parallel rods with ball joints at both ends) to a platform, which the three
parallelograms keep parallel to the base: the output is the platform's position
x = (x, y, z) [m], n = 3.

Frames: the base frame has its origin at the centre of the three actuator axes, z up
(the robot hangs below its base, so the workspace has z < 0). Leg i (row i of every
per-leg array) lies in the vertical plane at the polar angle phi_i (0, 120 and 240
degrees by default); R_z(phi) turns about z. Its actuator axis is horizontal,
along R_z(phi_i) e_y, through the base joint A_i = R_z(phi_i) (r_b, 0, 0). theta_i is
the arm's angle below the horizontal, a positive rotation about that axis [rad]:
the elbow is B_i = A_i + l_i R_z(phi_i) (cos theta_i, 0, -sin theta_i). The platform
point of leg i (the centre of the parallelogram's lower bar) is P_i = x + e_i with
e_i = R_z(phi_i) (r_p, 0, 0); the forearm joins B_i to P_i with length m_i.

Closure, with squared lengths: f_i = |x + e_i - B_i(theta_i)|^2 - m_i^2 [m^2], which
depends on theta_i alone, so D_theta f is diagonal.

Inverse kinematics in closed form, per leg: in the leg's plane (X radial, Z up) with
P_i - A_i = (p_X, p_Y, p_Z), f_i = 0 reads p_X cos theta - p_Z sin theta = K_i,
K_i = (|P_i - A_i|^2 + l_i^2 - m_i^2) / (2 l_i), so theta_i = -gamma_i - w_i alpha_i with
gamma_i = atan2(p_Z, p_X), alpha_i = arccos(K_i / rho_i), rho_i = |(p_X, p_Z)|. Working
mode w_i = sign(((B_i - A_i) x (P_i - A_i)) . axis_i): +1 is the usual elbow-out
branch (the arm reaches P_i by turning further down), -1 the elbow-in one.
reach_margin = 1 - (K_i / rho_i)^2. The HEXA has the same legs: closure, inverse kinematics
and working modes are ``scpm.mechanisms.arm_rod.ArmRodLegs``.

Passive joints, per leg [psi_1, psi_2] (n_p = 6, rad): the forearm's direction
u_i = (P_i - B_i) / m_i in the arm frame R_arm = R_z(phi_i) R_y(theta_i),
u = R_arm R_y(psi_1) R_z(psi_2) e_x: psi_1 turns about the elbow axis (parallel to the
actuator axis, the parallelogram's hinge), psi_2 out of the leg's plane. The
parallelogram's rods stay parallel to u and never spin about it, so the forearm is one
body with frame R_dist = R_arm R_y(psi_1) R_z(psi_2). J_pp is singular only at
|psi_2| = 90 degrees (rods along the elbow axis), outside any Delta's joint range.

Default dimensions: r_b = 0.2 m, r_p = 0.05 m, l = 0.35 m, m = 0.8 m, of the size class
of the ABB IRB 360-1/1130 FlexPicker (1 kg payload, 1130 mm working diameter, as its
designation says). ABB does not publish the link lengths: these are round
representative values, not measured ones. Pass the dimensions of a real robot in the
scenario's [mechanism] table.
"""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

from scpm._arrays import device_array
from scpm._pytree import pytree_dataclass
from scpm.mechanisms.arm_rod import ArmRodLegs
from scpm.mechanisms.base import Mechanism, check_positive_lengths, cos_sin, positive_scalar
from scpm.mechanisms.inertia import DynamicParameters
from scpm.se3 import newton_direct_kinematics

LEG_ANGLES = np.radians([0.0, 120.0, 240.0])
"""Default polar angles phi_i of the three legs [rad]."""


def rot_z(angle: Array) -> Array:
    """R_z(angle), shape (3, 3)."""
    c, s = cos_sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, -s, zero]), jnp.stack([s, c, zero]), jnp.stack([zero, zero, one])])


def rot_y(angle: Array) -> Array:
    """R_y(angle), shape (3, 3): R_y e_x = (cos, 0, -sin)."""
    c, s = cos_sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, zero, s]), jnp.stack([zero, one, zero]), jnp.stack([-s, zero, c])])


def rot_x(angle: Array) -> Array:
    """R_x(angle), shape (3, 3)."""
    c, s = cos_sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([one, zero, zero]), jnp.stack([zero, c, -s]), jnp.stack([zero, s, c])])


def direction_angles(d_arm: Array) -> tuple[Array, Array]:
    """(psi_1, psi_2) with R_y(psi_1) R_z(psi_2) e_x = d_arm / |d_arm|; d_arm shape (..., 3)."""
    psi_1 = jnp.arctan2(-d_arm[..., 2], d_arm[..., 0])
    psi_2 = jnp.arctan2(d_arm[..., 1], jnp.sqrt(d_arm[..., 0] ** 2 + d_arm[..., 2] ** 2))
    return psi_1, psi_2


@pytree_dataclass
class Delta(ArmRodLegs, Mechanism):
    """Delta robot with three revolute actuators and a translating platform, x = (x, y, z) [m].

    Parameters
    ----------
    angle : Array, shape (3,)
        Polar angle phi_i of each leg's plane [rad].
    base_radius : Array, shape (3,)
        r_b per leg: A_i = R_z(phi_i) (r_b, 0, 0) [m].
    platform_radius : Array, shape (3,)
        r_p per leg: e_i = R_z(phi_i) (r_p, 0, 0) [m].
    l : Array, shape (3,)
        Arm lengths |A_i B_i| [m].
    m : Array, shape (3,)
        Forearm (parallelogram rod) lengths |B_i P_i| [m].

    See the module docstring for frames, working modes and passive joints.
    """

    angle: Array
    base_radius: Array
    platform_radius: Array
    l: Array
    m: Array

    n: ClassVar[int] = 3
    k: ClassVar[int] = 3
    n_p: ClassVar[int] = 6
    kind: ClassVar[str] = "delta"
    parameter_names: ClassVar[tuple[str, ...]] = ("base_radius", "platform_radius", "l", "m")

    @classmethod
    def create(cls, base_radius=0.2, platform_radius=0.05, l=(0.35, 0.35, 0.35), m=(0.8, 0.8, 0.8)) -> Delta:
        """The symmetric Delta: legs at 0, 120, 240 degrees.

        Parameters
        ----------
        base_radius, platform_radius : float (or a one-element list)
            r_b and r_p [m].
        l, m : three floats
            Arm and forearm lengths [m].
        """
        r_b, r_p = positive_scalar("base_radius", base_radius), positive_scalar("platform_radius", platform_radius)
        return cls.from_legs(LEG_ANGLES, [r_b] * 3, [r_p] * 3, l, m)

    @classmethod
    def from_legs(cls, angle, base_radius, platform_radius, l, m) -> Delta:
        """Any leg layout: per-leg angle [rad] and radii, arm and forearm lengths [m], each (3,)."""
        ang = np.asarray(angle, dtype=float)
        if ang.shape != (3,) or not np.all(np.isfinite(ang)):
            raise ValueError(f"angle: expected 3 finite angles [rad], got {np.asarray(angle).tolist()}")
        for name, value in (("base_radius", base_radius), ("platform_radius", platform_radius), ("l", l), ("m", m)):
            check_positive_lengths(name, value, 3)
        return cls(
            angle=device_array(ang),
            base_radius=device_array(base_radius, dtype=float),
            platform_radius=device_array(platform_radius, dtype=float),
            l=device_array(l, dtype=float),
            m=device_array(m, dtype=float),
        )

    def validate(self) -> None:
        for name in ("base_radius", "platform_radius", "l", "m"):
            check_positive_lengths(name, getattr(self, name), 3)

    # -- geometry ---------------------------------------------------------------
    def _radial(self) -> Array:
        """R_z(phi_i) e_x, shape (3, 3)."""
        c, s = cos_sin(self.angle)
        return jnp.stack([c, s, jnp.zeros_like(c)], axis=-1)

    def _axes(self) -> Array:
        """Actuator axes R_z(phi_i) e_y, shape (3, 3)."""
        c, s = cos_sin(self.angle)
        return jnp.stack([-s, c, jnp.zeros_like(c)], axis=-1)

    def base_points(self) -> Array:
        """A_i, shape (3, 3) [m]."""
        return self.base_radius[:, None] * self._radial()

    def platform_points(self, x: Array) -> Array:
        """P_i = x + e_i, shape (3, 3) [m]."""
        return x[None, :] + self.platform_radius[:, None] * self._radial()

    def leg_axes(self) -> tuple[Array, Array, Array, Array]:
        """A_i, the radial w_i = R_z(phi_i) e_x, the actuator axis R_z(phi_i) e_y and e_z; each (3, 3)."""
        return self.base_points(), self._radial(), self._axes(), jnp.broadcast_to(jnp.array([0.0, 0.0, 1.0]), (3, 3))

    # -- Mechanism protocol: constraint, reach_margin, inverse_kinematics, working_mode from ArmRodLegs
    def direct_kinematics(self, theta_a: Array, x_guess: Array, iterations: int = 30) -> tuple[Array, Array]:
        """Platform position from the active joints, by Newton from a nearby guess.

        Returns x (3,) [m] and the closure residual max_i |f_i| [m^2] there; see
        :func:`scpm.se3.newton_direct_kinematics`.
        """
        return newton_direct_kinematics(self, theta_a, x_guess, iterations)

    def arm_rotations(self, theta_a: Array) -> Array:
        """R_arm,i = R_z(phi_i) R_y(theta_i), shape (3, 3, 3)."""
        return jnp.stack([rot_z(self.angle[i]) @ rot_y(theta_a[i]) for i in range(3)])

    def passive_joints(self, x: Array, theta_a: Array) -> Array:
        rod = self.platform_points(x) - self.elbows(theta_a)
        in_arm = jnp.einsum("iba,ib->ia", self.arm_rotations(theta_a), rod)  # R_arm^T rod
        psi_1, psi_2 = direction_angles(in_arm)
        return jnp.stack([psi_1, psi_2], axis=1).ravel()

    # -- sub-chains, for the dynamics (section 4) --------------------------------
    def _forearm_rotation(self, i: int, phi_i: Array) -> Array:
        return rot_z(self.angle[i]) @ rot_y(phi_i[0] + phi_i[1]) @ rot_z(phi_i[2])

    def sub_chain_closure(self, i: int, x: Array, phi_i: Array) -> Array:
        """[f_i, (R_dist e_y) . (P_i - B_i), (R_dist e_z) . (P_i - B_i)] of leg i, shape (3,).

        phi_i = [theta_ai, psi_1, psi_2]. Rows 1 and 2 vanish when P_i lies on the
        forearm's axis R_dist e_x; on the closure J_pp = [[0, -m_i], [m_i cos psi_2, 0]].
        """
        origins, rotations = self.link_frames(i, phi_i)
        rod = self.platform_points(x)[i] - origins[1]
        return jnp.stack([jnp.sum(rod**2) - self.m[i] ** 2, rotations[2][:, 1] @ rod, rotations[2][:, 2] @ rod])

    def sub_chain_output(self, i: int, phi_i: Array) -> Array:
        """Platform position through leg i: B_i + m_i R_dist e_x - e_i; shape (3,)."""
        origins, rotations = self.link_frames(i, phi_i)
        return origins[2] + self.m[i] * rotations[2][:, 0] - self.platform_radius[i] * self._radial()[i]

    def link_frames(self, i: int, phi_i: Array) -> tuple[Array, Array]:
        """Arm at A_i (R_arm), the elbow's hinge link and the forearm at B_i (R_dist); x axes along the links.

        Returns origins (3, 3) [m] and rotations (3, 3, 3).
        """
        arm = rot_z(self.angle[i]) @ rot_y(phi_i[0])
        hinge = rot_z(self.angle[i]) @ rot_y(phi_i[0] + phi_i[1])
        forearm = hinge @ rot_z(phi_i[2])
        base = self.base_points()[i]
        elbow = base + self.l[i] * arm[:, 0]
        return jnp.stack([base, elbow, elbow]), jnp.stack([arm, hinge, forearm])

    def output_frame(self, x: Array) -> tuple[Array, Array]:
        """The platform translates: origin x, rotation I."""
        return x, jnp.eye(3, dtype=x.dtype)

    def dynamic_parameters(
        self,
        *,
        platform_mass: float = 0.5,
        arm_masses=(0.4, 0.4, 0.4),
        arm_inertias=(0.004, 0.004, 0.004),
        rod_masses=(0.2, 0.2, 0.2),
        rod_inertias=(0.01, 0.01, 0.01),
        gravity=(0.0, 0.0, -9.81),
        distribute_output: bool = False,
    ) -> DynamicParameters:
        """Dynamic parameters (representative values of a light Delta; not a datasheet's).

        Parameters
        ----------
        platform_mass : float
            Platform with its load, centre of mass at x [kg]. It does not rotate, so
            its inertia tensor plays no role.
        arm_masses, arm_inertias : three floats
            Uniform arms: centre of mass at mid-length [kg], moment of inertia about
            it for rotation about the actuator axis [kg m^2] (slender: none about the
            arm's own axis).
        rod_masses, rod_inertias : three floats
            Each parallelogram's two rods together, centre of mass at the middle of
            B_i P_i [kg], moment of inertia about it for axes across the rods [kg m^2].
        gravity : three floats
            [m/s^2] in the base frame; default g along -z (the robot hangs).
        distribute_output : bool
            Split the platform between the legs, eq. (16); by default it has an
            equation of its own.
        """
        return self._arm_rod_parameters(
            arm_masses, arm_inertias, rod_masses, rod_inertias, platform_mass, None, gravity, distribute_output
        )

    def link_polylines(self, x: ArrayLike, theta_a: ArrayLike) -> list[np.ndarray]:
        """Base and platform triangles, and per leg the arm A_i B_i and the parallelogram's two rods; (points, 3) [m]."""
        # NumPy: drawing runs outside compiled code, where eager jnp calls are slow.
        angle, r_b, r_p = (np.asarray(v) for v in (self.angle, self.base_radius, self.platform_radius))
        l, x, theta_a = np.asarray(self.l), np.asarray(x, dtype=float), np.asarray(theta_a, dtype=float)
        radial = np.stack([np.cos(angle), np.sin(angle), np.zeros(3)], axis=-1)
        axes = np.stack([-np.sin(angle), np.cos(angle), np.zeros(3)], axis=-1)
        base = r_b[:, None] * radial
        platform = x[None, :] + r_p[:, None] * radial
        elbows = base + l[:, None] * (np.cos(theta_a)[:, None] * radial - np.sin(theta_a)[:, None] * np.array([0.0, 0.0, 1.0]))
        closed = [0, 1, 2, 0]
        lines = [base[closed], platform[closed]]
        half = 0.4 * r_p[:, None] * axes  # half-width of each parallelogram, for the drawing only
        for i in range(3):
            lines.append(np.stack([base[i], elbows[i]]))
            lines.append(
                np.stack(
                    [elbows[i] - half[i], elbows[i] + half[i], platform[i] + half[i], platform[i] - half[i], elbows[i] - half[i]]
                )
            )
        return lines


__all__ = ["Delta", "LEG_ANGLES", "direction_angles", "rot_x", "rot_y", "rot_z"]
