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
reach_margin = 1 - (K_i / rho_i)^2 (``scpm.mechanisms.arm_rod.ArmRodLegs``). Direct kinematics: Newton in the twist chart from a
nearby guess (``direct_kinematics``).

Passive joints, per leg [u_1, u_2, s_1, s_2, s_3] (n_p = 30, rad): the universal joint
gives the rod's frame R_rod = R_arm R_y(u_1) R_z(u_2) (rod along its x axis; u_1 about
the arm-tip axis parallel to the actuator axis, u_2 across it). The spherical joint is
written as three revolutes, R = R_rod R_x(s_1) R_y(s_2) R_z(s_3) S_i, with S_i the
constant ``sphere_offset`` fixed so that s = 0 at the reference pose (p = (0, 0, z_ref),
R = I, elbows out): the joint angles stay small over the workspace, far from the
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

import dataclasses
from typing import ClassVar

import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

from scpm._arrays import device_array
from scpm._cache import cached_jit
from scpm._pytree import pytree_dataclass
from scpm.mechanisms.arm_rod import ArmRodLegs
from scpm.mechanisms.base import Mechanism, check_positive_lengths, positive_scalar
from scpm.mechanisms.delta import direction_angles, rot_x, rot_y, rot_z
from scpm.mechanisms.inertia import DynamicParameters
from scpm.se3 import newton_direct_kinematics, pose_parts, pose_vector, retract_pose, twist_from_rate, vee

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
        raise ValueError(f"{name}: expected 6 vectors (x, y, z), shape (6, 3), got shape {tuple(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: coordinates must be finite numbers, got {arr.tolist()}")
    if unit and not np.allclose(np.linalg.norm(arr, axis=1), 1.0, atol=1e-9):
        raise ValueError(f"{name}: expected unit vectors, got norms {np.linalg.norm(arr, axis=1).tolist()}")
    return arr


def _xyz_angles(q: Array) -> tuple[Array, Array, Array]:
    """(a, b, c) with R_x(a) R_y(b) R_z(c) = q, shape (..., 3, 3)."""
    b = jnp.arctan2(q[..., 0, 2], jnp.sqrt(q[..., 0, 0] ** 2 + q[..., 0, 1] ** 2))
    c = jnp.arctan2(-q[..., 0, 1], q[..., 0, 0])
    a = jnp.arctan2(-q[..., 1, 2], q[..., 2, 2])
    return a, b, c


@pytree_dataclass
class Hexa(ArmRodLegs, Mechanism):
    """HEXA: six revolute actuators, R-U-S legs, a 6-DOF platform; x = [p, R.ravel()] (12,).

    Parameters
    ----------
    base : Array, shape (6, 3)
        Base joints A_i [m].
    axis : Array, shape (6, 3)
        Unit actuator axes u_i (horizontal).
    outward : Array, shape (6, 3)
        Unit arm zero directions w_i, perpendicular to u_i.
    plate : Array, shape (6, 3)
        Platform joints c_i in the platform frame [m].
    l, m : Array, shape (6,)
        Arm and rod lengths [m].
    sphere_offset : Array, shape (6, 3, 3)
        S_i of the spherical joints (see the module docstring).
    """

    base: Array
    axis: Array
    outward: Array
    plate: Array
    l: Array
    m: Array
    sphere_offset: Array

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
        """Any R-U-S geometry: A_i, u_i, w_i (base frame), c_i (platform frame), each (6, 3); l, m (6,) [m]."""
        base, plate = _check_vectors("base", base), _check_vectors("plate", plate)
        axis, outward = _check_vectors("axis", axis, unit=True), _check_vectors("outward", outward, unit=True)
        if not np.allclose(np.sum(axis * outward, axis=1), 0.0, atol=1e-9):
            raise ValueError("outward: each arm direction must be perpendicular to its actuator axis")
        check_positive_lengths("l", l, 6)
        check_positive_lengths("m", m, 6)
        mech = cls(
            base=device_array(base),
            axis=device_array(axis),
            outward=device_array(outward),
            plate=device_array(plate),
            l=device_array(l, dtype=float),
            m=device_array(m, dtype=float),
            sphere_offset=device_array(np.broadcast_to(np.eye(3), (6, 3, 3))),
        )
        return mech._with_sphere_offset()

    def _with_sphere_offset(self) -> Hexa:
        """S_i = R_rod,i^T at the reference pose, so that the spherical joints read 0 there."""
        margin, offsets = _reference_rods(self)
        if not np.all(np.asarray(margin) > 0):
            raise ValueError(f"l: the reference pose p = (0, 0, {REFERENCE_HEIGHT}) m, R = I is out of reach of some leg")
        return dataclasses.replace(self, sphere_offset=offsets)

    def validate(self) -> None:
        for name in ("base", "plate"):
            _check_vectors(name, getattr(self, name))
        for name in ("axis", "outward"):
            _check_vectors(name, getattr(self, name), unit=True)
        for name in ("l", "m"):
            check_positive_lengths(name, getattr(self, name), 6)

    # -- geometry ---------------------------------------------------------------
    def leg_frames(self) -> Array:
        """E_i = [w_i, u_i, w_i x u_i] (columns), shape (6, 3, 3)."""
        return jnp.stack([self.outward, self.axis, jnp.cross(self.outward, self.axis)], axis=-1)

    def platform_points(self, x: Array) -> Array:
        """P_i = p + R c_i, shape (6, 3) [m]."""
        p, r = pose_parts(x)
        return p[None, :] + self.plate @ r.T

    def leg_axes(self) -> tuple[Array, Array, Array, Array]:
        """A_i, w_i, u_i and w_i x u_i, each (6, 3)."""
        return self.base, self.outward, self.axis, jnp.cross(self.outward, self.axis)

    def arm_rotations(self, theta_a: Array) -> Array:
        """R_arm,i = E_i R_y(theta_i), shape (6, 3, 3)."""
        frames = self.leg_frames()
        return jnp.stack([frames[i] @ rot_y(theta_a[i]) for i in range(6)])

    def _rod_rotations(self, x: Array, theta_a: Array) -> Array:
        rod = self.platform_points(x) - self.elbows(theta_a)
        arms = self.arm_rotations(theta_a)
        u_1, u_2 = direction_angles(jnp.einsum("iba,ib->ia", arms, rod))
        return jnp.stack([arms[i] @ rot_y(u_1[i]) @ rot_z(u_2[i]) for i in range(6)])

    # -- the twist chart of the pose --------------------------------------------
    def retract(self, x: Array, xi: Array) -> Array:
        """[p + xi[:3], exp(hat(xi[3:])) R]: D_x f in twist coordinates (see scpm.se3)."""
        return retract_pose(x, xi)

    def chart_velocity(self, x: Array, dx: Array) -> Array:
        """The twist (p', omega), omega in the base frame, from the rate of [p, R.ravel()]."""
        return twist_from_rate(x, dx)

    # -- Mechanism protocol: constraint, reach_margin, inverse_kinematics, working_mode from ArmRodLegs
    def direct_kinematics(self, theta_a: Array, x_guess: Array, iterations: int = 30) -> tuple[Array, Array]:
        """Platform pose (12,) from the active joints, Newton in the twist chart from a nearby guess.

        Returns the pose and the closure residual max_i |f_i| [m^2] there.
        """
        p, r = pose_parts(x_guess)
        u, _, v_t = jnp.linalg.svd(r)  # the nearest rotation: the chart keeps R on SO(3) from there
        return newton_direct_kinematics(self, theta_a, pose_vector(p, u @ v_t), iterations)

    def passive_joints(self, x: Array, theta_a: Array) -> Array:
        rod = self.platform_points(x) - self.elbows(theta_a)
        arms = self.arm_rotations(theta_a)
        u_1, u_2 = direction_angles(jnp.einsum("iba,ib->ia", arms, rod))
        rods = jnp.stack([arms[i] @ rot_y(u_1[i]) @ rot_z(u_2[i]) for i in range(6)])
        _, r = pose_parts(x)
        relative = jnp.einsum("iba,bc,idc->iad", rods, r, self.sphere_offset)  # R_rod^T R S^T
        s_1, s_2, s_3 = _xyz_angles(relative)
        return jnp.stack([u_1, u_2, s_1, s_2, s_3], axis=1).ravel()

    # -- sub-chains, for the dynamics (section 4) --------------------------------
    def sub_chain_closure(self, i: int, x: Array, phi_i: Array) -> Array:
        """Closure of leg i, shape (6,): [f_i, rod direction (2), platform orientation (3)].

        phi_i = [theta_ai, u_1, u_2, s_1, s_2, s_3]. Rows 1-2, (R_rod e_y, R_rod e_z) .
        (P_i - B_i), vanish when P_i lies on the rod's axis; rows 3-5, vee(R_last^T R),
        vanish when the chain's last frame R_last = R_rod R_x R_y R_z S_i is the
        platform's. J_pp is block triangular, [[A, 0], [C, D]]: A as the Delta's,
        D the three-revolute rate matrix, singular only at |s_2| = 90 degrees.
        """
        origins, rotations = self.link_frames(i, phi_i)
        _, r = pose_parts(x)
        rod = self.platform_points(x)[i] - origins[1]
        mismatch = vee(rotations[5].T @ r)
        return jnp.concatenate(
            [jnp.stack([jnp.sum(rod**2) - self.m[i] ** 2, rotations[2][:, 1] @ rod, rotations[2][:, 2] @ rod]), mismatch]
        )

    def sub_chain_output(self, i: int, phi_i: Array) -> Array:
        """Platform pose through leg i: R = R_last, p = B_i + m_i R_rod e_x - R c_i; shape (12,)."""
        origins, rotations = self.link_frames(i, phi_i)
        return pose_vector(origins[3] - rotations[5] @ self.plate[i], rotations[5])

    def link_frames(self, i: int, phi_i: Array) -> tuple[Array, Array]:
        """Arm (at A_i), universal cross and rod (at B_i), two spherical-joint links and the platform link (at P_i).

        Returns origins (6, 3) [m] and rotations (6, 3, 3); x axes along the arm and rod.
        """
        frame = self.leg_frames()[i]
        arm = frame @ rot_y(phi_i[0])
        cross = frame @ rot_y(phi_i[0] + phi_i[1])
        rod = cross @ rot_z(phi_i[2])
        sphere_1 = rod @ rot_x(phi_i[3])
        sphere_2 = sphere_1 @ rot_y(phi_i[4])
        last = sphere_2 @ rot_z(phi_i[5]) @ self.sphere_offset[i]
        base = self.base[i]
        elbow = base + self.l[i] * arm[:, 0]
        tip = elbow + self.m[i] * rod[:, 0]
        return jnp.stack([base, elbow, elbow, tip, tip, tip]), jnp.stack([arm, cross, rod, sphere_1, sphere_2, last])

    def output_frame(self, x: Array) -> tuple[Array, Array]:
        """The platform frame: origin p, rotation R."""
        return pose_parts(x)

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
        return self._arm_rod_parameters(
            arm_masses, arm_inertias, rod_masses, rod_inertias, platform_mass, platform_inertia, gravity, distribute_output
        )

    def link_polylines(self, x: ArrayLike, theta_a: ArrayLike) -> list[np.ndarray]:
        """Base and platform hexagons and the six legs A_i B_i P_i; each (points, 3) [m]."""
        # NumPy: drawing runs outside compiled code, where eager jnp calls are slow.
        base, plate, outward, axis = (np.asarray(v) for v in (self.base, self.plate, self.outward, self.axis))
        l, x, theta_a = np.asarray(self.l), np.asarray(x, dtype=float), np.asarray(theta_a, dtype=float)
        p, r = x[:3], x[3:12].reshape(3, 3)
        platform = p[None, :] + plate @ r.T
        up = np.cross(outward, axis)
        elbows = base + l[:, None] * (np.cos(theta_a)[:, None] * outward - np.sin(theta_a)[:, None] * up)
        # Joints in angular order around the centre, so that the outlines do not cross themselves.
        around = lambda points: np.concatenate([np.argsort(np.arctan2(points[:, 1], points[:, 0]))] * 2)[:7]  # noqa: E731
        lines = [base[around(base)], platform[around(plate)]]
        return lines + [np.stack([base[i], elbows[i], platform[i]]) for i in range(6)]


__all__ = ["Hexa", "REFERENCE_HEIGHT", "hexa_layout"]


@cached_jit
def _reference_rods(mech: Hexa) -> tuple[Array, Array]:
    """Reach margins (6,) and the transposed rod rotations (6, 3, 3) at the reference pose, in one compiled
    call: eagerly, each jnp operation would compile on its own (72 of them, ~3.7 s)."""
    x = pose_vector(jnp.array([0.0, 0.0, REFERENCE_HEIGHT]), jnp.eye(3))
    theta = mech.inverse_kinematics(x, jnp.ones(6))
    return mech.reach_margin(x), jnp.swapaxes(mech._rod_rotations(x, theta), 1, 2)
