"""The HEXA six-DOF parallel robot (Pierrot et al. 1990, 1991; Uchiyama et al. 1992).

Six R-U-S legs: a motor on the base turns an arm about a horizontal axis; a rod joins
the arm's tip (universal joint) to the platform (spherical joint). The actuators sit
in three pairs with collinear axes, as in the DELTA from which HEXA derives (each of
the DELTA's parallelograms split into two independent rods). The output is the
platform's pose, carried as the flat 12-vector x = [p, R.ravel()] (scpm.se3); D_x f and
every output velocity are taken in the twist chart at x (``retract``), so no Euler
angle enters the SC quantities: n(q), det D_x f, the events.

Frames: base frame at the centre of the base, z up (the robot hangs, the workspace
has z < 0). Leg i (row i of every per-leg array) has its base joint A_i and a leg frame
E_i = [w_i, u_i, w_i x u_i]: u_i the unit actuator axis (horizontal), w_i the arm's
zero direction (horizontal, outward). theta_i is a positive rotation of the arm about
u_i, with 0 along w_i: the arm frame is R_arm,i = E_i R_y(theta_i), and the arm's tip is
B_i = A_i + l_i R_arm,i e_x (theta_i > 0 lowers the arm). The platform joint of leg i is
c_i in the platform frame, at P_i = p + R c_i; the rod joins B_i to P_i, length m_i.

Closure: f_i = |p + R c_i - B_i(theta_i)|^2 - m_i^2 [m^2], depending on theta_i alone.
Inverse kinematics in closed form, per leg, as for the Delta: with P_i - A_i =
(p_X, p_Y, p_Z) in E_i, theta_i = -atan2(p_Z, p_X) - w_i arccos(K_i / rho_i),
K_i = (|P_i - A_i|^2 + l_i^2 - m_i^2) / (2 l_i), rho_i = |(p_X, p_Z)|; working mode
w_i = sign(((B_i - A_i) x (P_i - A_i)) . u_i), +1 the elbow-out branch.
reach_margin = 1 - (K_i / rho_i)^2. Direct kinematics: Newton in the twist chart from a
nearby guess (``direct_kinematics``). The robot is built from legs
(:mod:`scpm.mechanisms.legs.arm`, on ``SPATIAL_POSE``): all of this is the leg builder's.

Passive joints, per leg [u_1, u_2, s_1, s_2, s_3] (n_p = 30, rad): the universal joint
gives the rod's frame R_rod = R_arm R_y(u_1) R_z(u_2) (rod along its x axis; u_1 about
the arm-tip axis parallel to the actuator axis, u_2 across it). The spherical joint is
written as three revolutes, R = R_rod R_x(s_1) R_y(s_2) R_z(s_3) S_i, with S_i the
constant ``sphere_offset`` fixed so that s = 0 at the reference pose (p = (0, 0, z_ref),
z_ref = ``REFERENCE_HEIGHT``, R = I, elbows out): the joint angles stay small over the workspace, far from the
three-revolute gimbal lock at |s_2| = 90 degrees (where J_pp is singular; a real
spherical joint's cone is much narrower). These angles enter only the passive-joint
kinematics and the dynamics, never the SC flow.

Default geometry: the HEXA architecture of Pierrot et al. (actuator pairs with
collinear axes on the sides of a triangle, each pair's arms reaching out in parallel
vertical planes, platform joints in three pairs turned by 60 degrees against the base
pairs, so that each base pair serves two platform pairs). The numbers (base pair radius
0.2 m, motor half-spacing 0.08 m, arm 0.2 m, rod 0.45 m, platform joint radius 0.08 m,
pair half-spacing 0.03 m) are representative of the laboratory HEXA's size class;
the published papers' exact drawings were not available here, so they are not
measured values. Pass other geometry through ``from_legs``.

References: F. Pierrot, M. Uchiyama, P. Dauchez, A. Fournier, "A new design of a 6-DOF
parallel robot", J. Robotics and Mechatronics 2(4), 308-315 (1990); F. Pierrot, P.
Dauchez, A. Fournier, "HEXA: a fast six-DOF fully-parallel robot", Proc. ICAR 1991,
1158-1163; M. Uchiyama, K. Iimura, F. Pierrot, P. Dauchez, K. Unno, O. Toyama, "A new
design of a very fast 6-DOF parallel robot", Proc. 23rd ISIR (1992), 771-776.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from jax import Array

from scpm._pytree import pytree_dataclass
from scpm.errors import ArgumentError
from scpm.mechanisms.base import check_positive_lengths, positive_scalar
from scpm.mechanisms.delta import slender_links
from scpm.mechanisms.inertia import DynamicParameters
from scpm.mechanisms.legs.arm import ARM_ROD, ArmRobot
from scpm.mechanisms.legs.outputs import SPATIAL_POSE
from scpm.mechanisms.legs.robot import one_number

REFERENCE_HEIGHT = -0.45
"""z of the reference pose (p = (0, 0, z), R = I) that zeroes the spherical joints [m]."""


def hexa_layout(
    pair_radius: float, motor_spacing: float, platform_radius: float, platform_spacing: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """HEXA's joint layout: base joints A (6, 3), actuator axes u (6, 3), arm directions w (6, 3), platform joints c (6, 3).

    Base pair j (j = 0, 1, 2) sits on the side of a triangle at polar angle
    beta_j = -90 + 120 j degrees, at distance ``pair_radius`` from the centre; its two
    motors are at +-``motor_spacing`` along the side, with the side as common axis;
    both arms point outward (w = the side's outward normal). Platform pair j sits at
    beta_j + 60 degrees; leg 2 j (the + motor of base pair j) goes to the platform pair
    ahead, leg 2 j + 1 to the one behind, each to its nearer joint.
    """
    base, axes, outward, plate = [], [], [], []
    for j in range(3):
        beta = np.radians(-90.0 + 120.0 * j)
        normal = np.array([np.cos(beta), np.sin(beta), 0.0])
        side = np.array([-np.sin(beta), np.cos(beta), 0.0])
        for sign in (1.0, -1.0):
            base.append(pair_radius * normal + sign * motor_spacing * side)
            axes.append(side)
            outward.append(normal)
            gamma = beta + sign * np.radians(60.0)  # the platform pair this leg serves
            p_normal = np.array([np.cos(gamma), np.sin(gamma), 0.0])
            p_side = np.array([-np.sin(gamma), np.cos(gamma), 0.0])
            plate.append(platform_radius * p_normal - sign * platform_spacing * p_side)
    return np.array(base), np.array(axes), np.array(outward), np.array(plate)


def _check_vectors(name: str, values, unit: bool = False) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (6, 3):
        raise ArgumentError(f"{name}: expected 6 vectors (x, y, z), shape (6, 3), got shape {tuple(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{name}: coordinates must be finite numbers, got {arr.tolist()}")
    if unit and not np.allclose(np.linalg.norm(arr, axis=1), 1.0, atol=1e-9):
        raise ArgumentError(f"{name}: expected unit vectors, got norms {np.linalg.norm(arr, axis=1).tolist()}")
    return arr


@pytree_dataclass
class Hexa(ArmRobot):
    """HEXA: six revolute actuators, R-U-S legs, a 6-DOF platform; x = [p, R.ravel()] (12,).

    Build it with :meth:`create` (the layout of :func:`hexa_layout`) or :meth:`from_legs`.
    The legs' values read back as ``base`` (A_i, (6, 3) [m]), ``axis`` (the unit actuator
    axes u_i, horizontal), ``outward`` (the unit arm zero directions w_i, perpendicular to
    u_i), ``plate`` (c_i in the platform frame [m]), ``l`` and ``m`` (6,) [m] and
    ``sphere_offset`` (S_i of the spherical joints, (6, 3, 3); see the module docstring).
    """

    output: ClassVar = SPATIAL_POSE
    n: ClassVar[int] = 6
    k: ClassVar[int] = 6
    n_p: ClassVar[int] = 30
    kind: ClassVar[str] = "hexa"
    parameter_names: ClassVar[tuple[str, ...]] = (
        "pair_radius",
        "motor_spacing",
        "platform_radius",
        "platform_spacing",
        "l",
        "m",
    )

    @classmethod
    def create(
        cls,
        pair_radius=0.2,
        motor_spacing=0.08,
        platform_radius=0.08,
        platform_spacing=0.03,
        l=(0.2,) * 6,
        m=(0.45,) * 6,
    ) -> Hexa:
        """The symmetric HEXA of :func:`hexa_layout` [m]; see the module docstring."""
        values = {
            name: positive_scalar(name, value)
            for name, value in (
                ("pair_radius", pair_radius),
                ("motor_spacing", motor_spacing),
                ("platform_radius", platform_radius),
                ("platform_spacing", platform_spacing),
            )
        }
        return cls.from_legs(*hexa_layout(**values), l, m)

    @classmethod
    def from_legs(cls, base, axis, outward, plate, l, m) -> Hexa:
        """Any R-U-S geometry: A_i, u_i, w_i (base frame), c_i (platform frame), each (6, 3); l, m (6,) [m].

        The spherical joints' offsets zero them at the reference pose with every elbow out;
        :class:`scpm.errors.ArgumentError` naming the argument, ``m`` where a leg cannot reach
        the reference pose.
        """
        base, plate = _check_vectors("base", base), _check_vectors("plate", plate)
        axis, outward = _check_vectors("axis", axis, unit=True), _check_vectors("outward", outward, unit=True)
        if not np.allclose(np.sum(axis * outward, axis=1), 0.0, atol=1e-9):
            raise ArgumentError("outward: each arm direction must be perpendicular to its actuator axis")
        check_positive_lengths("l", l, 6)
        check_positive_lengths("m", m, 6)
        x_ref = np.concatenate([[0.0, 0.0, REFERENCE_HEIGHT], np.eye(3).ravel()])
        return cls(legs=ARM_ROD.build(SPATIAL_POSE, base, outward, plate, l, m, x_ref, axes=axis))

    @property
    def axis(self) -> Array:
        """The unit actuator axes u_i, shape (6, 3)."""
        return self.legs.frame[:, :, 1]

    @property
    def outward(self) -> Array:
        """The unit arm zero directions w_i, shape (6, 3)."""
        return self.legs.outward

    @property
    def sphere_offset(self) -> Array:
        """S_i of the spherical joints, shape (6, 3, 3)."""
        return self.legs.offset

    def dynamic_parameters(
        self,
        *,
        platform_mass: float = 1.0,
        platform_inertia=(0.004, 0.004, 0.007),
        arm_masses=(0.3,) * 6,
        arm_inertias=(0.001,) * 6,
        rod_masses=(0.1,) * 6,
        rod_inertias=(0.0017,) * 6,
        gravity=(0.0, 0.0, -9.81),
        distribute_output: bool = False,
    ) -> DynamicParameters:
        """Dynamic parameters (representative values of a light HEXA; not a datasheet's).

        Parameters
        ----------
        platform_mass : float
            Platform and load, centre of mass at the platform origin p [kg].
        platform_inertia : three floats
            Principal moments about the centre of mass, along the platform frame's
            axes [kg m^2].
        arm_masses, arm_inertias : six floats
            Uniform arms: centre of mass at mid-length [kg], moment of inertia about
            it across the arm (the actuator axis direction) [kg m^2].
        rod_masses, rod_inertias : six floats
            Uniform rods, likewise [kg, kg m^2] (slender: none about their own axis).
        gravity : three floats
            [m/s^2] in the base frame; default g along -z.
        distribute_output : bool
            Split the platform between the legs, eq. (16); by default it has an
            equation of its own.
        """
        return self._dynamic_parameters(
            bodies=slender_links(self, arm_masses, arm_inertias, rod_masses, rod_inertias),
            platform_mass=one_number("platform_mass", platform_mass),
            platform_inertia=platform_inertia,
            platform_com=None,
            gravity=gravity,
            distribute_output=distribute_output,
        )


__all__ = ["REFERENCE_HEIGHT", "Hexa", "hexa_layout"]
