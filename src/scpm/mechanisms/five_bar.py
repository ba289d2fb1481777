"""The planar five-bar mechanism (paper section 5.1, Figure 1).

Convention: base joint of leg 1 at A1 = (+a1, 0), of leg 2 at A2 = (-a2, 0); theta_i is
the angle of arm i from the +x axis, counter-clockwise [rad]; elbow
B_i = A_i + l_i (cos theta_i, sin theta_i); rod i of length m_i joins B_i to the output
point T = x.

The closure of leg i is written with squared lengths, f_i = |x - B_i|^2 - m_i^2 [m^2],
a polynomial in (x, cos theta_i, sin theta_i): smooth everywhere, and it depends on
theta_i alone, so D_theta f is diagonal.
"""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
from jax import Array

from scpm._pytree import pytree_dataclass
from scpm.mechanisms.base import Mechanism, check_positive_lengths


def _cross(u: Array, v: Array) -> Array:
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


@pytree_dataclass
class FiveBar(Mechanism):
    """Five-bar linkage with two actuated base joints and a point output.

    Parameters
    ----------
    a : Array, shape (2,)
        Distance of each base joint from the origin [m]: A1 = (a[0], 0), A2 = (-a[1], 0).
    l : Array, shape (2,)
        Arm lengths [m].
    m : Array, shape (2,)
        Rod lengths [m].

    Working mode (inverse kinematics branch) of leg i: +1 when the elbow lies
    counter-clockwise of the line from A_i to the output point, -1 otherwise.
    Passive joints: theta_p[i] is the elbow joint angle of leg i, the angle of rod i
    relative to arm i, in (-pi, pi].
    """

    a: Array
    l: Array
    m: Array

    n: ClassVar[int] = 2
    n_p: ClassVar[int] = 2
    kind: ClassVar[str] = "five_bar"
    parameter_names: ClassVar[tuple[str, ...]] = ("a", "l", "m")

    @classmethod
    def create(cls, a=(1.0, 1.0), l=(1.0, 1.0), m=(1.0, 1.0)) -> "FiveBar":
        """Build a validated five-bar from three pairs of lengths [m]."""
        mech = cls(
            a=jnp.asarray(a, dtype=float),
            l=jnp.asarray(l, dtype=float),
            m=jnp.asarray(m, dtype=float),
        )
        mech.validate()
        return mech

    def validate(self) -> None:
        for name in ("a", "l", "m"):
            check_positive_lengths(name, getattr(self, name), 2)

    # -- geometry ---------------------------------------------------------------
    def base_points(self) -> Array:
        """Base joints A_i, shape (2, 2) [m]."""
        zero = jnp.zeros_like(self.a)
        return jnp.stack([jnp.stack([self.a[0], zero[0]]), jnp.stack([-self.a[1], zero[1]])])

    def elbows(self, theta_a: Array) -> Array:
        """Elbows B_i, shape (2, 2) [m]."""
        direction = jnp.stack([jnp.cos(theta_a), jnp.sin(theta_a)], axis=-1)
        return self.base_points() + self.l[:, None] * direction

    # -- Mechanism protocol -----------------------------------------------------
    def constraint(self, x: Array, theta_a: Array) -> Array:
        rod = x[None, :] - self.elbows(theta_a)
        return jnp.sum(rod**2, axis=-1) - self.m**2

    def _leg_geometry(self, x: Array) -> tuple[Array, Array, Array]:
        d = x[None, :] - self.base_points()
        r2 = jnp.sum(d**2, axis=-1)
        r = jnp.sqrt(r2)
        cos_alpha = (self.l**2 + r2 - self.m**2) / (2.0 * self.l * r)
        return d, r, cos_alpha

    def reach_margin(self, x: Array) -> Array:
        _, _, cos_alpha = self._leg_geometry(x)
        return 1.0 - cos_alpha**2

    def inverse_kinematics(self, x: Array, working_mode: Array) -> Array:
        d, _, cos_alpha = self._leg_geometry(x)
        alpha = jnp.arccos(jnp.clip(cos_alpha, -1.0, 1.0))
        return jnp.arctan2(d[:, 1], d[:, 0]) + jnp.sign(working_mode) * alpha

    def working_mode(self, x: Array, theta_a: Array) -> Array:
        arm = self.elbows(theta_a) - self.base_points()
        to_output = x[None, :] - self.base_points()
        return jnp.where(_cross(to_output, arm) >= 0.0, 1, -1)

    def passive_joints(self, x: Array, theta_a: Array) -> Array:
        rod = x[None, :] - self.elbows(theta_a)
        rod_angle = jnp.arctan2(rod[:, 1], rod[:, 0])
        relative = rod_angle - theta_a
        return jnp.arctan2(jnp.sin(relative), jnp.cos(relative))

    def direct_kinematics(self, theta_a: Array, assembly_mode: int) -> Array:
        """Output point from the active joints, closed form.

        Parameters
        ----------
        theta_a : Array, shape (2,)
        assembly_mode : int
            +1 for the output counter-clockwise of the line from B1 to B2, -1 for the
            other intersection of the two rod circles.

        Returns
        -------
        Array, shape (2,)
            The output point [m]; NaN when the rod circles do not meet.
        """
        b = self.elbows(theta_a)
        e = b[1] - b[0]
        dist2 = jnp.sum(e**2)
        dist = jnp.sqrt(dist2)
        along = (self.m[0] ** 2 - self.m[1] ** 2 + dist2) / (2.0 * dist)
        across = jnp.sqrt(self.m[0] ** 2 - along**2)
        unit = e / dist
        normal = jnp.stack([-unit[1], unit[0]])
        return b[0] + along * unit + assembly_mode * across * normal

    def link_polylines(self, x: Array, theta_a: Array) -> list[Array]:
        base = np.asarray(self.base_points())
        elbows = np.asarray(self.elbows(jnp.asarray(theta_a)))
        x = np.asarray(x)
        return [base[[0, 1]]] + [np.stack([base[i], elbows[i], x]) for i in range(2)]
