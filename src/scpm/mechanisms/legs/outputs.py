"""Output kinds of a leg-built robot: the platform's pose and the passive joints that every leg shares.

An output kind is static (no arrays; a class variable of the robot) and answers, for
one leg or for all legs at once (leading axes broadcast):

* the pose: where the platform attachments are (``platform_points``), its frame, and
  the pose reached through a leg's chain (``pose``); the chart of D_x f
  (``retract``, ``chart_velocity``; see :class:`scpm.mechanisms.base.Mechanism`);
* the **direction joint**: the passive joint that points a leg's straight link (a
  piston, a rod) along a direction d from a fixed frame E: one revolute in the plane,
  a universal joint (two angles) in space;
* the **platform joint**: the passive joint between a leg's last link and the platform:
  one revolute for a planar pose, a spherical joint (three revolutes) for a spatial pose,
  with a constant offset S so that its angles are zero at the robot's reference pose.

The kinds: ``PLANAR_POSE`` (x, y, phi) and ``SPATIAL_POSE`` [p, R] for a platform that
turns, ``PLANAR_POINT`` (x, y) and ``SPATIAL_POINT`` (x, y, z) for one that only
translates (P_i = p + c_i; no platform joint, its angles and residual empty), as the
linear Delta's, whose parallelograms keep the platform parallel to the base.

Rotations are planar angles () [rad] or matrices (3, 3), as in ``Mechanism.link_frames``.
A link's x axis runs along the leg (``axis``). Leg types (``scpm.mechanisms.legs.length``)
are written once against this interface, for the plane and for space.
"""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
from jax import Array

from scpm.mechanisms.base import cos_sin
from scpm.se3 import pose_parts, pose_vector, retract_pose, twist_from_rate, vee


def rot_x(angle: Array) -> Array:
    """R_x(angle), shape (3, 3)."""
    c, s = cos_sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([one, zero, zero]), jnp.stack([zero, c, -s]), jnp.stack([zero, s, c])])


def rot_y(angle: Array) -> Array:
    """R_y(angle), shape (3, 3): R_y e_x = (cos, 0, -sin)."""
    c, s = cos_sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, zero, s]), jnp.stack([zero, one, zero]), jnp.stack([-s, zero, c])])


def rot_z(angle: Array) -> Array:
    """R_z(angle), shape (3, 3)."""
    c, s = cos_sin(angle)
    zero, one = jnp.zeros_like(c), jnp.ones_like(c)
    return jnp.stack([jnp.stack([c, -s, zero]), jnp.stack([s, c, zero]), jnp.stack([zero, zero, one])])


def direction_angles(d: Array) -> tuple[Array, Array]:
    """(u_1, u_2) with R_y(u_1) R_z(u_2) e_x = d / |d|, d shape (..., 3): the universal joint's angles
    that point a link's x axis along d, seen from the joint's fixed frame."""
    u_1 = jnp.arctan2(-d[..., 2], d[..., 0])
    u_2 = jnp.arctan2(d[..., 1], jnp.sqrt(d[..., 0] ** 2 + d[..., 2] ** 2))
    return u_1, u_2


def rotate_planar(angle: Array, vector: Array) -> Array:
    """R(angle) vector, vector shape (..., 2)."""
    c, s = cos_sin(angle)
    return jnp.stack([c * vector[..., 0] - s * vector[..., 1], s * vector[..., 0] + c * vector[..., 1]], axis=-1)


def wrap(angle: Array) -> Array:
    """angle in (-pi, pi]."""
    c, s = cos_sin(angle)
    return jnp.arctan2(s, c)


def xyz_angles(q: Array) -> tuple[Array, Array, Array]:
    """(a, b, c) with R_x(a) R_y(b) R_z(c) = q, shape (..., 3, 3); singular at |b| = 90 degrees."""
    b = jnp.arctan2(q[..., 0, 2], jnp.sqrt(q[..., 0, 0] ** 2 + q[..., 0, 1] ** 2))
    c = jnp.arctan2(-q[..., 0, 1], q[..., 0, 0])
    a = jnp.arctan2(-q[..., 1, 2], q[..., 2, 2])
    return a, b, c


class PlanarJoints:
    """The direction joint in the plane, shared by the planar output kinds: one revolute.

    A link's rotation is its angle [rad]; the joint's link is at frame + a, a the angle of
    d from the x axis of the fixed frame at angle ``frame``.
    """

    dim: ClassVar[int] = 2
    direction_dof: ClassVar[int] = 1

    def axis(self, rotation: Array) -> Array:
        """The x axis of a link at ``rotation``, shape (2,)."""
        return jnp.stack(cos_sin(rotation))

    def direction_angles(self, frame: Array, d: Array) -> Array:
        """Angle (1,) of d from the x axis of the fixed frame at angle ``frame``."""
        # d in the frame, R(-frame) d, from (cos, sin)(frame) itself: the (cos, sin) pair of
        # the frame that the leg's other terms already evaluate, not one of -frame besides.
        c, s = cos_sin(frame)
        return jnp.arctan2(c * d[1] - s * d[0], c * d[0] + s * d[1])[None]

    def direction_rotations(self, frame: Array, angles: Array) -> list[Array]:
        """The joint's links, base to tip: [frame + a]."""
        return [frame + angles[0]]

    def direction_residual(self, rotation: Array, d: Array) -> Array:
        """Component of d across the link's x axis, shape (1,): zero when d lies along it."""
        c, s = cos_sin(rotation)
        return (c * d[1] - s * d[0])[None]

    def direction_frames(self, directions: np.ndarray) -> np.ndarray:
        """Fixed frames with their x axes along ``directions`` (n, 2): angles (n,) [rad]; NumPy, at create."""
        return np.arctan2(directions[:, 1], directions[:, 0])


class SpatialJoints:
    """The direction joint in space, shared by the spatial output kinds: a universal joint.

    Link rotations E R_y(u_1) and E R_y(u_1) R_z(u_2) (the second carries the leg along
    its x axis), singular where d lies along E's y axis.
    """

    dim: ClassVar[int] = 3
    direction_dof: ClassVar[int] = 2

    def axis(self, rotation: Array) -> Array:
        return rotation[:, 0]

    def direction_angles(self, frame: Array, d: Array) -> Array:
        u_1, u_2 = direction_angles(frame.T @ d)
        return jnp.stack([u_1, u_2])

    def direction_rotations(self, frame: Array, angles: Array) -> list[Array]:
        cross = frame @ rot_y(angles[0])
        return [cross, cross @ rot_z(angles[1])]

    def direction_residual(self, rotation: Array, d: Array) -> Array:
        return jnp.stack([rotation[:, 1] @ d, rotation[:, 2] @ d])

    def direction_frames(self, directions: np.ndarray) -> np.ndarray:
        """Fixed frames E_i = [e, y, e x y] (n, 3, 3), e the unit direction and y horizontal (the universal
        joint's lock, d along y, is then a quarter turn away from e); NumPy, at create."""
        columns = []
        for d in directions:
            e = d / np.linalg.norm(d)
            up = np.array([0.0, 0.0, 1.0]) if np.linalg.norm(np.cross([0.0, 0.0, 1.0], e)) > 1e-3 else np.array([1.0, 0.0, 0.0])
            y = np.cross(up, e)
            y /= np.linalg.norm(y)
            columns.append(np.column_stack([e, y, np.cross(e, y)]))
        return np.array(columns)


class PlanarPose(PlanarJoints):
    """Planar platform pose x = (x, y, phi) [m, m, rad]; rotations are angles [rad].

    Direction joint: one revolute, the link angle frame + a with a = the angle of d
    from the frame's x axis. Platform joint: one revolute, platform angle =
    link + b + offset.
    """

    n: ClassVar[int] = 3
    platform_dof: ClassVar[int] = 1
    rotates: ClassVar[bool] = True

    # -- the pose ---------------------------------------------------------------------
    def platform_points(self, x: Array, plate: Array) -> Array:
        """P = (x, y) + R(phi) c, plate c shape (..., 2) in the platform frame [m]."""
        return x[:2] + rotate_planar(x[2], plate)

    def rotation(self, x: Array) -> Array:
        return x[2]

    def frame(self, x: Array) -> tuple[Array, Array]:
        return x[:2], x[2]

    def pose(self, point: Array, rotation: Array, plate_point: Array) -> Array:
        """The pose whose attachment plate_point lies at ``point`` with the platform at ``rotation``; shape (3,)."""
        return jnp.concatenate([point - rotate_planar(rotation, plate_point), rotation[None]])

    def retract(self, x: Array, xi: Array) -> Array:
        return x + xi

    def chart_velocity(self, x: Array, dx: Array) -> Array:
        return dx

    def project(self, x: Array) -> Array:
        """The valid pose nearest x: x itself (every (x, y, phi) is one)."""
        return x

    # -- the platform joint -------------------------------------------------------------
    def platform_angles(self, link: Array, platform: Array, offset: Array) -> Array:
        return wrap(platform - link - offset)[None]

    def platform_rotations(self, link: Array, angles: Array, offset: Array) -> list[Array]:
        return [link + angles[0] + offset]

    def orientation_residual(self, last: Array, platform: Array) -> Array:
        """sin(last - platform), shape (1,): zero when the chain's last link is the platform."""
        return cos_sin(last - platform)[1][None]

    # -- reference frames (NumPy, at create) ----------------------------------------------
    def numpy_points(self, x: np.ndarray, plate: np.ndarray) -> np.ndarray:
        """``platform_points`` in NumPy, for drawing and for the reference frames."""
        c, s = np.cos(x[2]), np.sin(x[2])
        return x[:2] + plate @ np.array([[c, s], [-s, c]])

    def reference_frames(self, x_ref: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(E_i, S_i): each fixed frame along its leg's reference direction, (n,) [rad], and the platform
        joints' offsets that zero every passive angle at the reference pose, (n,) [rad]."""
        frame = self.direction_frames(directions)
        return frame, x_ref[2] - frame


class SpatialPose(SpatialJoints):
    """Spatial platform pose x = [p, R.ravel()] (12,) in the twist chart of :mod:`scpm.se3`.

    Direction joint: a universal joint, link rotations E R_y(u_1) and E R_y(u_1) R_z(u_2)
    (the second carries the leg along its x axis), singular where d lies along E's y axis.
    Platform joint: a spherical joint as three revolutes, link R_x(s_1) R_y(s_2) R_z(s_3) S,
    singular at |s_2| = 90 degrees, far from the reference pose where s = 0.
    """

    n: ClassVar[int] = 6
    platform_dof: ClassVar[int] = 3
    rotates: ClassVar[bool] = True

    def platform_points(self, x: Array, plate: Array) -> Array:
        """P = p + R c, plate c shape (..., 3) in the platform frame [m]."""
        p, r = pose_parts(x)
        return p + plate @ r.T

    def rotation(self, x: Array) -> Array:
        return pose_parts(x)[1]

    def frame(self, x: Array) -> tuple[Array, Array]:
        return pose_parts(x)

    def pose(self, point: Array, rotation: Array, plate_point: Array) -> Array:
        return pose_vector(point - rotation @ plate_point, rotation)

    def retract(self, x: Array, xi: Array) -> Array:
        return retract_pose(x, xi)

    def chart_velocity(self, x: Array, dx: Array) -> Array:
        return twist_from_rate(x, dx)

    def project(self, x: Array) -> Array:
        """The valid pose nearest x: R replaced by the nearest rotation (polar factor), so that a
        Newton iteration in the chart starts on SO(3)."""
        p, r = pose_parts(x)
        u, _, v_t = jnp.linalg.svd(r)
        return pose_vector(p, u @ v_t)

    def platform_angles(self, link: Array, platform: Array, offset: Array) -> Array:
        return jnp.stack(xyz_angles(link.T @ platform @ offset.T))

    def platform_rotations(self, link: Array, angles: Array, offset: Array) -> list[Array]:
        first = link @ rot_x(angles[0])
        second = first @ rot_y(angles[1])
        return [first, second, second @ rot_z(angles[2]) @ offset]

    def orientation_residual(self, last: Array, platform: Array) -> Array:
        """vee(last^T R), shape (3,)."""
        return vee(last.T @ platform)

    def numpy_points(self, x: np.ndarray, plate: np.ndarray) -> np.ndarray:
        """``platform_points`` in NumPy, for drawing and for the reference frames."""
        return x[:3] + plate @ x[3:12].reshape(3, 3).T

    def reference_frames(self, x_ref: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(E_i, S_i), each (n, 3, 3): E_i = [e, y, e x y] with e the unit reference direction and y
        horizontal (the U joint's lock, d along y, is a quarter turn away), S_i = E_i^T R_ref."""
        frames = self.direction_frames(directions)
        return frames, np.swapaxes(frames, 1, 2) @ x_ref[3:].reshape(3, 3)


class _Point:
    """A translating platform: x = p, its position [m], n = dim; rotations are constant.

    The platform does not turn (a linear Delta's parallelograms, the rods of a
    biglide meeting at one point), so there is no platform joint: its angles and
    orientation residual are empty (shape (0,)) and a leg's last link is its straight link.
    The chart is Euclidean, D_x f in plain position coordinates.
    """

    platform_dof: ClassVar[int] = 0
    rotates: ClassVar[bool] = False
    dim: ClassVar[int]

    def platform_points(self, x: Array, plate: Array) -> Array:
        """P = p + c, plate c shape (..., dim) [m]: the platform keeps the base frame's orientation."""
        return x[: self.dim] + plate

    def rotation(self, x: Array) -> Array:
        """The platform's constant rotation: angle 0 in the plane, I in space."""
        return jnp.zeros((), dtype=x.dtype) if self.dim == 2 else jnp.eye(3, dtype=x.dtype)

    def frame(self, x: Array) -> tuple[Array, Array]:
        """Origin p, the constant rotation (angle 0 or I)."""
        return x, self.rotation(x)

    def pose(self, point: Array, rotation: Array, plate_point: Array) -> Array:
        """p = point - c; ``rotation`` (a leg's last link) plays no role, shape (dim,)."""
        return point - plate_point

    def retract(self, x: Array, xi: Array) -> Array:
        return x + xi

    def chart_velocity(self, x: Array, dx: Array) -> Array:
        return dx

    def project(self, x: Array) -> Array:
        return x

    def platform_angles(self, link: Array, platform: Array, offset: Array) -> Array:
        return jnp.zeros((0,), dtype=jnp.result_type(link))

    def platform_rotations(self, link: Array, angles: Array, offset: Array) -> list[Array]:
        return []

    def orientation_residual(self, last: Array, platform: Array) -> Array:
        return jnp.zeros((0,), dtype=jnp.result_type(last))

    def numpy_points(self, x: np.ndarray, plate: np.ndarray) -> np.ndarray:
        """``platform_points`` in NumPy, for drawing and for the reference frames."""
        return np.asarray(x, dtype=float)[: self.dim] + plate


class PlanarPoint(_Point, PlanarJoints):
    """A translating point in the plane, x = (x, y) [m], n = 2: direction joints are revolutes."""

    n: ClassVar[int] = 2

    def reference_frames(self, x_ref: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(E_i, S_i), (n,) [rad]: the direction joints' frames along the reference directions, and the
        offsets a platform revolute would have at the constant angle 0 (unused: there is none)."""
        frame = self.direction_frames(directions)
        return frame, -frame


class SpatialPoint(_Point, SpatialJoints):
    """A translating point in space, x = p = (x, y, z) [m], n = 3: direction joints are universal joints."""

    n: ClassVar[int] = 3

    def reference_frames(self, x_ref: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(E_i, S_i), (n, 3, 3): the direction joints' frames along the reference directions, and
        S_i = E_i^T, the offsets a spherical joint would have at R = I (unused: there is none)."""
        frames = self.direction_frames(directions)
        return frames, np.swapaxes(frames, 1, 2)


PLANAR_POSE = PlanarPose()
SPATIAL_POSE = SpatialPose()
PLANAR_POINT = PlanarPoint()
SPATIAL_POINT = SpatialPoint()

__all__ = [
    "PLANAR_POINT",
    "PLANAR_POSE",
    "SPATIAL_POINT",
    "SPATIAL_POSE",
    "PlanarJoints",
    "PlanarPoint",
    "PlanarPose",
    "SpatialJoints",
    "SpatialPoint",
    "SpatialPose",
    "direction_angles",
    "rot_x",
    "rot_y",
    "rot_z",
    "rotate_planar",
    "wrap",
    "xyz_angles",
]
