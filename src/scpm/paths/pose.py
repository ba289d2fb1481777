"""Output paths on SE(3): a position curve together with an orientation curve.

``path.point(s)`` returns the flat pose [p(s), R(s).ravel()] (see :mod:`scpm.se3`), a
representation without parameterization singularities, so D_s f = d/ds f(g(s), theta)
(automatic differentiation along the path) holds for any orientation; the mechanism's
twist chart turns D_x f into an n x 6 matrix. ``dim`` is the number of output
coordinates, 6, not the length of the representation.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from jax import Array

from scpm._arrays import device_array
from scpm._pytree import pytree_dataclass
from scpm.paths.base import Path
from scpm.se3 import exp_so3, pose_vector


def _vector3(field: str, value) -> np.ndarray:
    arr = np.asarray(value, dtype=float)  # NumPy: no compiled dispatch for a check
    if arr.shape != (3,):
        raise ValueError(f"{field}: expected 3 values, got shape {tuple(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{field}: values must be finite numbers, got {arr.tolist()}")
    return arr


@pytree_dataclass
class PoseLinePath(Path):
    """A straight line with a constant rotation rate about a fixed axis.

    p(s) = point + s * direction,  R(s) = exp(s * hat(rotation_rate)) R0,
    R0 = exp(hat(rotation)).

    The axis of rotation_rate is fixed in the base frame; the platform turns about it
    (through its own origin) by |rotation_rate| rad per unit of s while its origin
    moves along the line by |direction| m per unit of s. Neither vector is
    normalised: give, e.g., direction = (0, 0, 0) and a unit rotation_rate for a pure
    rotation with s in rad, or a unit direction for s in m.

    Attributes
    ----------
    point0 : Array, shape (3,)
        p(0) [m].
    rotation0 : Array, shape (3, 3)
        R(0).
    direction : Array, shape (3,)
        dp/ds [m per unit s].
    rotation_rate : Array, shape (3,)
        Angular rate per unit s, in the base frame [rad per unit s].
    """

    point0: Array
    rotation0: Array
    direction: Array
    rotation_rate: Array

    kind: ClassVar[str] = "pose_line"
    parameter_names: ClassVar[tuple[str, ...]] = ("point", "rotation", "direction", "rotation_rate")

    @classmethod
    def create(cls, point, rotation, direction, rotation_rate) -> PoseLinePath:
        """From plain numbers: ``rotation`` is R0 as a rotation vector (axis times angle) [rad]."""
        point, rotation = _vector3("point", point), _vector3("rotation", rotation)
        direction, rate = _vector3("direction", direction), _vector3("rotation_rate", rotation_rate)
        if not (np.any(direction != 0.0) or np.any(rate != 0.0)):
            raise ValueError("direction: direction and rotation_rate are both zero: the path does not move")
        return cls(
            point0=device_array(point),
            rotation0=exp_so3(device_array(rotation)),
            direction=device_array(direction),
            rotation_rate=device_array(rate),
        )

    @property
    def dim(self) -> int:
        return 6

    def point(self, s: Array) -> Array:
        """The flat pose [p(s), R(s).ravel()], shape (12,)."""
        return pose_vector(self.point0 + s * self.direction, exp_so3(s * self.rotation_rate) @ self.rotation0)


__all__ = ["PoseLinePath"]
