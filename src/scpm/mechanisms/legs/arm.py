"""The arm-and-rod leg (RR in the plane, R-(SS) / R-U-S in space): an actuated revolute arm and a rigid rod.

Leg i turns an arm of length l_i about a fixed hinge axis u_i through the base point A_i;
its actuated coordinate is the arm angle theta_i [rad] (effort: the torque about u_i
[N m]). The arm moves in the plane normal to u_i, spanned by its zero direction w_i
(theta_i = 0) and its tangent t_i = u_i x w_i, the direction in which a positive theta_i
moves it:

    B_i(theta_i) = A_i + l_i (cos theta_i w_i + sin theta_i t_i)   [m].

In the plane u_i = e_z (t_i is w_i turned by +90 degrees, theta_i counter-clockwise); in
space, with the leg frame E_i = [w_i, u_i, w_i x u_i], t_i = -(w_i x u_i), so that
B_i = A_i + l_i E_i R_y(theta_i) e_x. A rod of fixed length m_i joins B_i to the platform
attachment P_i(x); the closure

    f_i = |P_i(x) - B_i(theta_i)|^2 - m_i^2   [m^2]

depends on theta_i alone, so D_theta f is diagonal. Inverse kinematics in closed form, in
the arm's plane with P_i - A_i = p_w w_i + p_t t_i + (along u_i): f_i = 0 reads
p_w cos theta + p_t sin theta = K_i, K_i = (|P_i - A_i|^2 + l_i^2 - m_i^2) / (2 l_i), so

    theta_i = atan2(p_t, p_w) + sigma w arccos(K_i / rho_i),   rho_i = |(p_w, p_t)|,

for working mode w = +-1 (``reach_margin`` = 1 - (K_i / rho_i)^2, >= 0 where the rod
reaches). sigma fixes which branch is +1 (``mode_sense``): in the plane sigma = +1, the
elbow counter-clockwise of the line A_i P_i (the five-bar's and the 3-RRR's convention); in
space sigma = -1, the arm turned back about u_i from A_i P_i, the elbow-out branch of an arm
hanging below its axis (the Delta's and the HEXA's). ``working_mode`` gives w from
(x, theta_i): the sign of -sigma ((B_i - A_i) x (P_i - A_i)) . u_i, +1 where zero.

The five-bar, the 3-RRR, the Delta and the HEXA are robots of these legs (:class:`ArmRobot`);
they differ in the platform and in the passive joints at the rod's ends.

The arm's frame at theta_i = 0 is F_i (``frame``): in the plane the angle of its zero
direction w_i [rad]; in space the matrix [w_i, u_i, w_i x u_i]. The arm link's rotation is
F_i + theta_i (plane) or F_i R_y(theta_i) (space), its x axis along the arm.

Joints, physical order from the base: the actuated revolute at A_i; the direction joint at
B_i (:mod:`scpm.mechanisms.legs.outputs`: a revolute in the plane, a universal joint in
space), whose frame is the arm link itself, so its angles are the rod's direction seen
from the arm (the five-bar's elbow angle; the Delta's parallelogram hinge and swing); the
platform joint at P_i (a revolute, a spherical joint, or none for a translating point).
phi_i = [theta_i, direction angles, platform angles]: k = 2 (five-bar), 3 (3-RRR, Delta),
6 (HEXA).

Links (``link_frames``), base to tip: the arm at A_i, the direction joint's links at B_i
(the last of them the rod, x axis along B_i P_i), the platform joint's links at
P_i = B_i + m_i (rod axis), the last one the platform itself on the closure (rotated by
the constant offset S_i from the joint's last revolute).

Sub-chain closure (11), shape (k,): [f_i, the components of P_i - B_i across the rod
(direction_residual), the mismatch of the chain's last link and the platform
(orientation_residual; empty for a point)]. f_i has no passive joint; J_pp is block
triangular with blocks regular on the closure (|P_i - B_i| = m_i > 0) away from the
universal joint's lock (rod along the hinge axis) and the spherical joint's
(|s_2| = 90 degrees).
"""

from __future__ import annotations

from functools import partial
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

from scpm._arrays import device_array
from scpm._pytree import pytree_dataclass
from scpm.errors import ArgumentError
from scpm.mechanisms.base import check_positive_lengths, cos_sin, cos_sin_once, slender_inertia
from scpm.mechanisms.inertia import ChainBodies, check_masses
from scpm.mechanisms.legs.length import per_leg
from scpm.mechanisms.legs.outputs import rot_y
from scpm.mechanisms.legs.robot import LegRobot


def mode_sense(dim: int) -> float:
    """sigma of the module docstring: +1 in the plane (dim 2), -1 in space (dim 3)."""
    return 1.0 if dim == 2 else -1.0


@pytree_dataclass
class ArmLegs:
    """Per-leg arrays of arm-and-rod legs, row i = leg i (the axis ``jax.vmap`` maps over).

    Attributes
    ----------
    base : Array, shape (n, d)
        A_i, the arm's hinge, in the base frame [m].
    outward : Array, shape (n, d)
        w_i, the unit direction of the arm at theta_i = 0.
    tangent : Array, shape (n, d)
        t_i = u_i x w_i, the unit direction in which a positive theta_i moves the arm's tip
        (in the plane w_i turned by +90 degrees).
    frame : Array, shape (n,) planar [rad] or (n, 3, 3)
        F_i, the arm link's rotation at theta_i = 0: the angle of w_i, or [w_i, u_i, w_i x u_i].
    plate : Array, shape (n, d)
        c_i in the platform frame [m].
    arm : Array, shape (n,)
        l_i, the arm length [m].
    rod : Array, shape (n,)
        m_i, the rod length [m].
    offset : Array, shape (n,) planar [rad] or (n, 3, 3)
        S_i of the platform joint (unused for a point output).
    """

    base: Array
    outward: Array
    tangent: Array
    frame: Array
    plate: Array
    arm: Array
    rod: Array
    offset: Array


def arm_frames(outward: np.ndarray, axes: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(F_i, t_i) from the unit zero directions w_i (n, d) and, in space, the unit hinge axes u_i (n, 3);
    NumPy, at create."""
    if axes is None:
        return np.arctan2(outward[:, 1], outward[:, 0]), np.column_stack([-outward[:, 1], outward[:, 0]])
    return np.stack([outward, axes, np.cross(outward, axes)], axis=-1), np.cross(axes, outward)


def _unit_rows(field: str, values, n: int, dim: int) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.shape == (n * dim,):
        arr = arr.reshape(n, dim)
    if arr.shape != (n, dim) or not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{field}: expected {n} finite directions, shape ({n}, {dim}), got {np.asarray(values).tolist()}")
    norms = np.linalg.norm(arr, axis=1)
    if np.any(norms <= 1e-12):
        raise ArgumentError(f"{field}: direction {int(np.argmax(norms <= 1e-12)) + 1} has zero length, got {arr.tolist()}")
    return arr / norms[:, None]


def _numpy_rot_y(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _numpy_rot_z(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class ArmRod:
    """The arm-and-rod leg type; static (a class variable of the robot), per-leg values in :class:`ArmLegs`.

    Every method takes the output kind and one leg's arrays (no leading axis); the robot
    maps them over its legs with ``jax.vmap``. See the module docstring.
    """

    actuator_unit = "rad"

    def passive_units(self, output) -> tuple[str, ...]:
        """Units of one leg's passive coordinates [direction angles, platform angles]: all rad."""
        return ("rad",) * (output.direction_dof + output.platform_dof)

    def joints(self, output) -> int:
        """k: the actuated revolute, the direction joint and the platform joint."""
        return 1 + output.direction_dof + output.platform_dof

    def body_links(self, output) -> tuple[int, int]:
        """Links carrying the arm and the rod."""
        return 0, output.direction_dof

    # -- closure and inverse kinematics (one leg) -----------------------------------------
    def _direction(self, output, leg: ArmLegs, theta: Array, cos_sin=cos_sin) -> Array:
        """The arm's unit direction cos theta w + sin theta t at theta_i, shape (d,).

        ``cos_sin``: :func:`scpm.mechanisms.base.cos_sin`, or ``cos_sin_once`` in closures that
        compiled loops evaluate many times.
        """
        if output.dim == 2:
            # One angle sum, (cos, sin)(F + theta), where the general form takes four products and two
            # sums: the SC flow's RK4 step evaluates the closure many times, and the five-bar's step
            # is a few hundred ns.
            return jnp.stack(cos_sin(leg.frame + theta))
        c, s = cos_sin(theta)
        return c * leg.outward + s * leg.tangent

    def elbow(self, output, leg: ArmLegs, theta: Array) -> Array:
        """B_i(theta_i) = A_i + l_i (arm direction), shape (d,) [m]."""
        return leg.base + leg.arm * self._direction(output, leg, theta)

    def closure(self, output, leg: ArmLegs, point: Array, theta: Array) -> Array:
        """f_i = |P_i - B_i(theta_i)|^2 - m_i^2 [m^2]."""
        # cos_sin_once: the SC flow evaluates this closure several times per RK4 step, where XLA
        # would otherwise compute the (cos, sin) pair once per consumer (scpm.mechanisms.base).
        rod = point - (leg.base + leg.arm * self._direction(output, leg, theta, cos_sin_once))
        return jnp.sum(rod**2) - leg.rod**2

    def _plane(self, leg: ArmLegs, point: Array) -> tuple[Array, Array, Array]:
        """(p_w, p_t, K_i / rho_i): P_i - A_i in the arm's plane [m] and the cosine of the arm's angle
        from the line to P_i's projection (module docstring)."""
        d = point - leg.base
        p_w, p_t = jnp.sum(d * leg.outward), jnp.sum(d * leg.tangent)
        # P on the hinge axis (rho = 0) is reachable only when l = m, at any theta; the floor keeps
        # the ratio finite there (theta = atan2(0, 0) +- pi / 2).
        rho = jnp.maximum(jnp.sqrt(p_w**2 + p_t**2), jnp.finfo(d.dtype).tiny ** 0.25)
        k = (jnp.sum(d**2) + leg.arm**2 - leg.rod**2) / (2.0 * leg.arm)
        return p_w, p_t, k / rho

    def inverse_kinematics(self, output, leg: ArmLegs, point: Array, working_mode: Array) -> Array:
        """theta_i = atan2(p_t, p_w) + sigma w arccos(K_i / rho_i) [rad] of the working mode's branch;
        meaningless out of reach (the ratio clipped; see ``reach_margin``)."""
        p_w, p_t, ratio = self._plane(leg, point)
        sense = mode_sense(output.dim) * jnp.sign(working_mode)
        return jnp.arctan2(p_t, p_w) + sense * jnp.arccos(jnp.clip(ratio, -1.0, 1.0))

    def reach_margin(self, output, leg: ArmLegs, point: Array) -> Array:
        """1 - (K_i / rho_i)^2 (dimensionless): >= 0 where the rod reaches P_i, 0 with arm and rod aligned
        (the leg's IK singularity)."""
        return 1.0 - self._plane(leg, point)[2] ** 2

    def working_mode(self, output, leg: ArmLegs, point: Array, theta: Array) -> Array:
        """w = sign(-sigma ((B_i - A_i) x (P_i - A_i)) . u_i), +1 where zero; shape (), int."""
        d = point - leg.base
        c, s = cos_sin(theta)
        # (B - A) x (P - A) . u = l (cos theta p_t - sin theta p_w): the arm and P in the (w, t) plane.
        cross = c * jnp.sum(d * leg.tangent) - s * jnp.sum(d * leg.outward)
        return jnp.where(-mode_sense(output.dim) * cross >= 0.0, 1, -1)

    def arm_rotation(self, output, leg: ArmLegs, theta: Array) -> Array:
        """The arm link's rotation: F_i + theta_i (angle [rad]) or F_i R_y(theta_i) (3, 3)."""
        return leg.frame + theta if output.dim == 2 else leg.frame @ rot_y(theta)

    def passive_joints(self, output, leg: ArmLegs, point: Array, rotation: Array, theta: Array) -> Array:
        """[direction angles, platform angles], shape (k - 1,) [rad], from the geometry."""
        arm = self.arm_rotation(output, leg, theta)
        direction = output.direction_angles(arm, point - self.elbow(output, leg, theta))
        rod = output.direction_rotations(arm, direction)[-1]
        return jnp.concatenate([direction, output.platform_angles(rod, rotation, leg.offset)])

    # -- the serial chain (one leg) ---------------------------------------------------------
    def _split(self, output, phi: Array) -> tuple[Array, Array, Array]:
        return phi[0], phi[1 : 1 + output.direction_dof], phi[1 + output.direction_dof :]

    def _chain(self, output, leg: ArmLegs, phi: Array):
        """(arm rotation, B_i, the direction joint's links, P_i through the chain, the platform joint's links)."""
        theta, direction, platform = self._split(output, phi)
        arm = self.arm_rotation(output, leg, theta)
        joint = leg.base + leg.arm * output.axis(arm)  # B_i along the arm link's x axis
        # The direction joint's first axis is the arm's hinge (the arm frame's z in the plane, y in space), so
        # its first link turns by theta_i + a_1 from F_i: one rotation, not the arm's times the joint's, which
        # the torques' derivatives would carry through every link above it.
        links = output.direction_rotations(leg.frame, jnp.asarray(direction).at[0].add(theta))
        tip = joint + leg.rod * output.axis(links[-1])
        return arm, joint, links, tip, output.platform_rotations(links[-1], platform, leg.offset)

    def link_frames(self, output, leg: ArmLegs, phi: Array) -> tuple[Array, Array]:
        """Origins (k, d) [m] and rotations, (k,) or (k, 3, 3): the arm at A_i, the direction links at B_i,
        the platform joint's links at P_i (see the module docstring)."""
        arm, joint, links, tip, platform = self._chain(output, leg, phi)
        rotations = [arm] + links + platform
        origins = [leg.base] + [joint] * len(links) + [tip] * len(platform)
        return jnp.stack(origins), jnp.stack(rotations)

    def chain_closure(self, output, leg: ArmLegs, point: Array, rotation: Array, phi: Array) -> Array:
        """(11) for one leg, shape (k,): [f_i, direction residual, orientation residual]."""
        _, joint, links, _, platform = self._chain(output, leg, phi)
        d = point - joint
        last = platform[-1] if platform else links[-1]
        return jnp.concatenate(
            [
                (jnp.sum(d**2) - leg.rod**2)[None],
                output.direction_residual(links[-1], d),
                output.orientation_residual(last, rotation),
            ]
        )

    def chain_tip(self, output, leg: ArmLegs, phi: Array) -> tuple[Array, Array]:
        """(P_i, the chain's last rotation) through the chain's forward kinematics: the platform's, or for a
        point output, which has no platform joint, the rod's (the output's ``pose`` ignores it)."""
        _, _, links, tip, platform = self._chain(output, leg, phi)
        return tip, (platform[-1] if platform else links[-1])

    # -- building (NumPy, at create) --------------------------------------------------------
    def validate(self, output, legs: ArmLegs) -> None:
        """The per-leg values beyond the attachments; ArgumentError naming the field."""
        n = len(np.asarray(legs.base))
        check_positive_lengths("l", np.asarray(legs.arm), n)
        check_positive_lengths("m", np.asarray(legs.rod), n)
        outward, tangent = np.asarray(legs.outward), np.asarray(legs.tangent)
        for field, value in (("outward", outward), ("tangent", tangent)):
            if value.shape != (n, output.dim) or not np.allclose(np.linalg.norm(value, axis=1), 1.0, rtol=0, atol=1e-9):
                raise ArgumentError(f"{field}: expected {n} unit vectors, shape ({n}, {output.dim}), got {value.tolist()}")
        if not np.allclose(np.sum(outward * tangent, axis=1), 0.0, rtol=0, atol=1e-9):
            raise ArgumentError("tangent: each arm's tangent must be perpendicular to its zero direction (outward)")
        frame = np.asarray(legs.frame)
        # the frame's x axis is w_i; in space its z axis w_i x u_i is -t_i (in the plane t_i follows from w_i)
        axes = [(np.column_stack([np.cos(frame), np.sin(frame)]), outward)]
        if output.dim == 3:
            axes = [(frame[:, :, 0], outward), (-frame[:, :, 2], tangent)]
        if not all(np.allclose(a, b, rtol=0, atol=1e-9) for a, b in axes):
            raise ArgumentError("frame: each arm's frame must have its x axis along outward (and, in space, -z along tangent)")

    def build(self, output, base: np.ndarray, outward, plate: np.ndarray, arms, rods, x_ref: np.ndarray, *, axes=None) -> ArmLegs:
        """Leg arrays with the platform joints' offsets fixed so that their angles are zero at x_ref, the arms
        in working mode +1 there.

        Parameters
        ----------
        base, plate : ndarray, shape (n, d)
            A_i [m], c_i in the platform frame [m].
        outward : array_like, shape (n, d)
            w_i, each arm's direction at theta_i = 0 (normalised here).
        arms, rods : one or n floats
            l_i and m_i [m].
        x_ref : ndarray, shape (n_x,)
            The reference pose.
        axes : array_like, shape (n, 3), space only
            u_i, the hinge axes (normalised here), perpendicular to w_i; in the plane u_i = e_z.

        ArgumentError naming the field for an impossible description, or ``m`` where a leg cannot
        reach its platform point at x_ref (a turning platform's; a point output's x_ref is unused).
        """
        n = len(base)
        w = _unit_rows("outward", outward, n, output.dim)
        u = None if output.dim == 2 else _unit_rows("axes", axes, n, 3)
        if u is not None and not np.allclose(np.sum(u * w, axis=1), 0.0, rtol=0, atol=1e-9):
            raise ArgumentError("outward: each arm's zero direction must be perpendicular to its hinge axis")
        arm, rod = np.asarray(per_leg(arms, n), dtype=float), np.asarray(per_leg(rods, n), dtype=float)
        check_positive_lengths("l", arm, n)
        check_positive_lengths("m", rod, n)
        frame, tangent = arm_frames(w, u)
        offset = self._reference_offsets(output, base, w, tangent, frame, plate, arm, rod, x_ref)
        return arm_legs(base, w, plate, arm, rod, offset, axes=u)

    def _reference_offsets(self, output, base, outward, tangent, frame, plate, arm, rod, x_ref) -> np.ndarray:
        """S_i that zero the platform joints' angles at x_ref with every arm in working mode +1; NumPy.

        A point output has no platform joint: its S_i are unused, 0 or I (the five-bar's and the
        Delta's), and x_ref need not be within reach."""
        if not output.rotates:
            return np.zeros(len(base)) if output.dim == 2 else np.tile(np.eye(3), (len(base), 1, 1))
        points = output.numpy_points(x_ref, plate)
        d = points - base
        p_w, p_t = np.sum(d * outward, axis=1), np.sum(d * tangent, axis=1)
        ratio = (np.sum(d**2, axis=1) + arm**2 - rod**2) / (2.0 * arm * np.maximum(np.hypot(p_w, p_t), 1e-300))
        if np.any(np.abs(ratio) > 1.0):
            i = int(np.argmax(np.abs(ratio) > 1.0))
            raise ArgumentError(
                f"m: leg {i + 1}'s arm and rod ({arm[i]:.6g} m, {rod[i]:.6g} m) cannot reach the reference pose "
                f"x = {(np.round(x_ref, 6) + 0.0).tolist()}"
            )
        theta = np.arctan2(p_t, p_w) + mode_sense(output.dim) * np.arccos(ratio)
        elbows = base + arm[:, None] * (np.cos(theta)[:, None] * outward + np.sin(theta)[:, None] * tangent)
        rods = points - elbows
        if output.dim == 2:
            # the platform revolute reads rotation - rod angle - S_i (outputs.PlanarPose.platform_angles)
            rotation = x_ref[2] if output.rotates else 0.0
            return rotation - np.arctan2(rods[:, 1], rods[:, 0])
        r_ref = x_ref[3:12].reshape(3, 3) if output.rotates else np.eye(3)
        offsets = []
        for i in range(len(base)):
            r_arm = frame[i] @ _numpy_rot_y(theta[i])
            local = r_arm.T @ rods[i]
            u_1 = np.arctan2(-local[2], local[0])
            u_2 = np.arctan2(local[1], np.hypot(local[0], local[2]))
            r_rod = r_arm @ _numpy_rot_y(u_1) @ _numpy_rot_z(u_2)
            offsets.append(r_rod.T @ r_ref)  # R_rod^T R S^T = I at x_ref
        return np.array(offsets)

    def polylines(self, output, legs: ArmLegs, points: np.ndarray, theta_a: np.ndarray) -> list[np.ndarray]:
        """Per leg [A_i, B_i, B_i + m_i e] with e the unit vector towards P_i (= P_i on the closure): the arm,
        then the rod; each (3, d) [m]; NumPy."""
        base, outward, tangent = np.asarray(legs.base), np.asarray(legs.outward), np.asarray(legs.tangent)
        arm, rod = np.asarray(legs.arm), np.asarray(legs.rod)
        elbows = base + arm[:, None] * (np.cos(theta_a)[:, None] * outward + np.sin(theta_a)[:, None] * tangent)
        d = points - elbows
        unit = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
        return [np.stack([base[i], elbows[i], elbows[i] + rod[i] * unit[i]]) for i in range(len(base))]

    def bodies(
        self,
        output,
        legs: ArmLegs,
        *,
        arm_masses,
        arm_com,
        arm_inertias,
        rod_masses,
        rod_com,
        rod_inertias,
        elbow_masses=None,
    ) -> ChainBodies:
        """Arm and rod of every leg (and, where ``elbow_masses`` is given, a point mass at each elbow B_i, first):
        masses [kg]; centre-of-mass distances [m], the arm's from A_i along the arm, the rod's from B_i along
        the rod; moments of inertia about the centre of mass across the link [kg m^2] (slender in space: none
        about the link's own axis). Each one number for every leg or n numbers."""
        arm = np.asarray(legs.arm)
        n = len(arm)
        values = {
            name: per_leg(value, n)
            for name, value in (
                ("arm_masses", arm_masses),
                ("arm_com", arm_com),
                ("arm_inertias", arm_inertias),
                ("rod_masses", rod_masses),
                ("rod_com", rod_com),
                ("rod_inertias", rod_inertias),
            )
        }
        for name in ("arm_com", "rod_com"):
            com = np.asarray(values[name], dtype=float)
            if com.shape != (n,) or not np.all(np.isfinite(com)):
                raise ArgumentError(f"{name}: expected one or {n} finite distances [m], got {np.asarray(values[name]).tolist()}")
        masses = {
            name: check_masses(name, values[name], n) for name in ("arm_masses", "arm_inertias", "rod_masses", "rod_inertias")
        }
        along = lambda distance: np.pad(np.asarray(distance, dtype=float)[:, None], ((0, 0), (0, output.dim - 1)))  # noqa: E731
        mass = [masses["arm_masses"], masses["rod_masses"]]
        offset = [along(values["arm_com"]), along(values["rod_com"])]
        inertia = [masses["arm_inertias"], masses["rod_inertias"]]
        link: tuple[int, ...] = self.body_links(output)
        if elbow_masses is not None:
            mass.insert(0, check_masses("elbow_masses", per_leg(elbow_masses, n), n))
            offset.insert(0, along(arm))  # at B_i, on the arm
            inertia.insert(0, np.zeros(n))
            link = (0, *link)
        inertias = np.stack(inertia, axis=1)
        return ChainBodies(
            mass=device_array(np.stack(mass, axis=1)),
            offset=device_array(np.stack(offset, axis=1)),
            inertia=device_array(inertias if output.dim == 2 else slender_inertia(inertias)),
            link=link,
        )

    def reach_box(self, output, legs: ArmLegs) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi), each (n, d) [m]: the axis-aligned box around each leg's reach, A_i -+ (l_i + m_i),
        which holds every position of its platform attachment P_i; NumPy."""
        base, reach = np.asarray(legs.base), np.asarray(legs.arm) + np.asarray(legs.rod)
        return base - reach[:, None], base + reach[:, None]


ARM_ROD = ArmRod()


def arm_legs(base, outward, plate, arm, rod, offset, *, axes=None) -> ArmLegs:
    """:class:`ArmLegs` from NumPy values with the platform joints' offsets S_i given (``ArmRod.build``
    derives them from a reference pose instead).

    Parameters
    ----------
    base, plate : array_like, shape (n, d)
        A_i [m]; c_i in the platform frame [m].
    outward : array_like, shape (n, d)
        w_i, unit.
    arm, rod : array_like, shape (n,)
        l_i and m_i [m].
    offset : array_like, shape (n,) planar [rad] or (n, 3, 3)
        S_i.
    axes : array_like, shape (n, 3), space only
        u_i, unit, perpendicular to w_i.
    """
    w = np.asarray(outward, dtype=float)
    frame, tangent = arm_frames(w, None if axes is None else np.asarray(axes, dtype=float))
    return ArmLegs(
        base=device_array(base, dtype=float),
        outward=device_array(w),
        tangent=device_array(tangent),
        frame=device_array(frame),
        plate=device_array(plate, dtype=float),
        arm=device_array(arm, dtype=float),
        rod=device_array(rod, dtype=float),
        offset=device_array(offset, dtype=float),
    )


@pytree_dataclass
class ArmRobot(LegRobot):
    """A robot of arm-and-rod legs (the five-bar, the 3-RRR, the Delta, the HEXA): :class:`LegRobot` with the
    legs' values under the names of the papers' figures, and the elbows."""

    leg: ClassVar = ARM_ROD

    @property
    def l(self) -> Array:  # noqa: E743  (the paper's symbol)
        """Arm lengths l_i, shape (n,) [m]."""
        return self.legs.arm

    @property
    def m(self) -> Array:
        """Rod lengths m_i, shape (n,) [m]."""
        return self.legs.rod

    @property
    def base(self) -> Array:
        """The arms' hinges A_i in the base frame, shape (n, d) [m]."""
        return self.legs.base

    @property
    def plate(self) -> Array:
        """The rods' platform attachments c_i in the platform frame, shape (n, d) [m]."""
        return self.legs.plate

    def elbows(self, theta_a: ArrayLike) -> Array:
        """The arms' tips B_i(theta_ai), shape (n, d) [m]; theta_a shape (n,) [rad]."""
        return jax.vmap(partial(ARM_ROD.elbow, self.output))(self.legs, jnp.asarray(theta_a))


__all__ = ["ARM_ROD", "ArmLegs", "ArmRobot", "ArmRod", "arm_frames", "arm_legs", "mode_sense"]
