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
reach_margin = 1 - (K_i / rho_i)^2. The robot is built from legs
(:mod:`scpm.mechanisms.legs.arm`, on ``SPATIAL_POINT``), as the HEXA is: the closure, the
inverse kinematics, the passive joints, the sub-chains and the direct kinematics (Newton
from a nearby guess) are the leg builder's.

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

from scpm._pytree import pytree_dataclass
from scpm.errors import ArgumentError
from scpm.mechanisms.base import check_positive_lengths, positive_scalar
from scpm.mechanisms.inertia import DynamicParameters, check_masses
from scpm.mechanisms.legs.arm import ArmRobot, arm_legs
from scpm.mechanisms.legs.outputs import SPATIAL_POINT
from scpm.mechanisms.legs.robot import one_number

LEG_ANGLES = np.radians([0.0, 120.0, 240.0])
"""Default polar angles phi_i of the three legs [rad]."""


@pytree_dataclass
class Delta(ArmRobot):
    """Delta robot with three revolute actuators and a translating platform, x = (x, y, z) [m].

    Build it with :meth:`create` (the symmetric Delta) or :meth:`from_legs`. The legs' values
    read back as ``angle`` (phi_i, (3,) [rad]), ``base_radius`` and ``platform_radius``
    (r_b and r_p per leg, (3,) [m]), ``l`` (arms |A_i B_i|) and ``m`` (forearms, the
    parallelogram rods |B_i P_i|) (3,) [m]. See the module docstring for frames, working
    modes and passive joints.
    """

    output: ClassVar = SPATIAL_POINT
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
        """Any leg layout: per-leg angle [rad] and radii, arm and forearm lengths [m], each (3,);
        :class:`scpm.errors.ArgumentError` naming the argument."""
        ang = np.asarray(angle, dtype=float)
        if ang.shape != (3,) or not np.all(np.isfinite(ang)):
            raise ArgumentError(f"angle: expected 3 finite angles [rad], got {np.asarray(angle).tolist()}")
        for name, value in (("base_radius", base_radius), ("platform_radius", platform_radius), ("l", l), ("m", m)):
            check_positive_lengths(name, value, 3)
        radial = np.column_stack([np.cos(ang), np.sin(ang), np.zeros(3)])  # R_z(phi_i) e_x
        axes = np.column_stack([-np.sin(ang), np.cos(ang), np.zeros(3)])  # the actuator axes R_z(phi_i) e_y
        base = np.asarray(base_radius, dtype=float)[:, None] * radial
        plate = np.asarray(platform_radius, dtype=float)[:, None] * radial
        # A translating platform has no platform joint: the offsets S_i are unused (I).
        return cls(legs=arm_legs(base, radial, plate, l, m, np.tile(np.eye(3), (3, 1, 1)), axes=axes))

    @property
    def angle(self) -> Array:
        """Polar angle phi_i of each leg's plane, shape (3,) [rad]."""
        return jnp.arctan2(self.legs.outward[:, 1], self.legs.outward[:, 0])

    @property
    def base_radius(self) -> Array:
        """r_b per leg, shape (3,) [m]: A_i = R_z(phi_i) (r_b, 0, 0)."""
        return jnp.linalg.norm(self.legs.base, axis=1)

    @property
    def platform_radius(self) -> Array:
        """r_p per leg, shape (3,) [m]: P_i = x + R_z(phi_i) (r_p, 0, 0)."""
        return jnp.linalg.norm(self.legs.plate, axis=1)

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
        return self._dynamic_parameters(
            bodies=slender_links(self, arm_masses, arm_inertias, rod_masses, rod_inertias),
            platform_mass=one_number("platform_mass", platform_mass),
            platform_inertia=(0.0, 0.0, 0.0),  # it translates: no role
            platform_com=None,
            gravity=gravity,
            distribute_output=distribute_output,
        )

    def link_polylines(self, x: ArrayLike, theta_a: ArrayLike) -> list[np.ndarray]:
        """Base and platform triangles, and per leg the arm A_i B_i and the parallelogram's two rods; (points, 3) [m]."""
        # NumPy: drawing runs outside compiled code, where eager jnp calls are slow.
        base, plate, outward, tangent = (
            np.asarray(v) for v in (self.legs.base, self.legs.plate, self.legs.outward, self.legs.tangent)
        )
        l, x, theta_a = np.asarray(self.legs.arm), np.asarray(x, dtype=float), np.asarray(theta_a, dtype=float)
        platform = x[None, :] + plate
        elbows = base + l[:, None] * (np.cos(theta_a)[:, None] * outward + np.sin(theta_a)[:, None] * tangent)
        closed = [0, 1, 2, 0]
        lines = [base[closed], platform[closed]]
        axes = np.cross(outward, tangent)  # u_i = w_i x t_i
        half = 0.4 * np.linalg.norm(plate, axis=1)[:, None] * axes  # half-width of each parallelogram, for the drawing only
        for i in range(3):
            lines.append(np.stack([base[i], elbows[i]]))
            lines.append(
                np.stack(
                    [elbows[i] - half[i], elbows[i] + half[i], platform[i] + half[i], platform[i] - half[i], elbows[i] - half[i]]
                )
            )
        return lines


def slender_links(robot: ArmRobot, arm_masses, arm_inertias, rod_masses, rod_inertias):
    """Uniform slender arms and rods of a spatial robot of arm legs, centres of mass at mid-length: masses
    [kg], moments of inertia about them across the link [kg m^2], n values each."""
    values = {
        name: check_masses(name, value, robot.n)
        for name, value in (
            ("arm_masses", arm_masses),
            ("arm_inertias", arm_inertias),
            ("rod_masses", rod_masses),
            ("rod_inertias", rod_inertias),
        )
    }
    return robot.leg.bodies(
        robot.output,
        robot.legs,
        arm_com=0.5 * np.asarray(robot.legs.arm),
        rod_com=0.5 * np.asarray(robot.legs.rod),
        **values,
    )


__all__ = ["LEG_ANGLES", "Delta", "slender_links"]
