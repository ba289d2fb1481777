"""The planar five-bar mechanism (paper section 5.1, Figure 1): two arm-and-rod legs on a point output.

Convention: base joint of leg 1 at A1 = (+a1, 0), of leg 2 at A2 = (-a2, 0); theta_i is
the angle of arm i from the +x axis, counter-clockwise [rad]; elbow
B_i = A_i + l_i (cos theta_i, sin theta_i); rod i of length m_i joins B_i to the output
point T = x.

The closure of leg i is written with squared lengths, f_i = |x - B_i|^2 - m_i^2 [m^2],
a polynomial in (x, cos theta_i, sin theta_i): smooth everywhere, and it depends on
theta_i alone, so D_theta f is diagonal. The robot is built from legs
(:mod:`scpm.mechanisms.legs.arm`, on ``PLANAR_POINT``): the closure, the inverse
kinematics, the passive joints, the sub-chains and the direct kinematics (Newton from a
nearby guess) are the leg builder's.
"""

from __future__ import annotations

from typing import ClassVar

import jax.numpy as jnp
import numpy as np
from jax import Array

from scpm._pytree import pytree_dataclass
from scpm.mechanisms.base import check_positive_lengths
from scpm.mechanisms.inertia import DynamicParameters, check_masses
from scpm.mechanisms.legs.arm import ArmRobot, arm_legs
from scpm.mechanisms.legs.outputs import PLANAR_POINT
from scpm.mechanisms.legs.robot import one_number


@pytree_dataclass
class FiveBar(ArmRobot):
    """Five-bar linkage with two actuated base joints and a point output, x = (x, y) [m].

    Build it with :meth:`create` from the lengths a, l, m [m] (each two values). The legs'
    values read back as ``a`` (2,), ``l`` (2,) and ``m`` (2,) [m], the base joints as
    :meth:`base_points`.

    Working mode (inverse kinematics branch) of leg i: +1 when the elbow lies
    counter-clockwise of the line from A_i to the output point, -1 otherwise.
    Passive joints: theta_p[i] is the elbow joint angle of leg i, the angle of rod i
    relative to arm i, in (-pi, pi].
    """

    output: ClassVar = PLANAR_POINT
    n: ClassVar[int] = 2
    k: ClassVar[int] = 2
    n_p: ClassVar[int] = 2
    kind: ClassVar[str] = "five_bar"
    parameter_names: ClassVar[tuple[str, ...]] = ("a", "l", "m")

    @classmethod
    def create(cls, a=(1.0, 1.0), l=(1.0, 1.0), m=(1.0, 1.0)) -> FiveBar:
        """A validated five-bar from three pairs of lengths [m]: the base joints' distances a from the
        origin, the arms l and the rods m; :class:`scpm.errors.ArgumentError` naming the argument."""
        for name, value in (("a", a), ("l", l), ("m", m)):
            check_positive_lengths(name, value, 2)
        a = np.asarray(a, dtype=float)
        base = np.array([[a[0], 0.0], [-a[1], 0.0]])
        outward = np.tile([1.0, 0.0], (2, 1))  # theta_i from the +x axis
        return cls(legs=arm_legs(base, outward, np.zeros((2, 2)), l, m, np.zeros(2)))

    @property
    def a(self) -> Array:
        """Distances of the base joints from the origin, shape (2,) [m]: A1 = (a[0], 0), A2 = (-a[1], 0)."""
        return jnp.stack([self.legs.base[0, 0], -self.legs.base[1, 0]])

    def base_points(self) -> Array:
        """Base joints A_i, shape (2, 2) [m]."""
        return self.legs.base

    def dynamic_parameters(
        self,
        *,
        output_mass: float = 1.0,
        elbow_masses=(0.01, 0.01),
        gravity=(0.0, 0.0),
        arm_masses=(0.0, 0.0),
        arm_inertias=(0.0, 0.0),
        rod_masses=(0.0, 0.0),
        rod_inertias=(0.0, 0.0),
        distribute_output: bool = True,
    ) -> DynamicParameters:
        """Dynamic parameters; the defaults are the paper's (section 5.1).

        Parameters
        ----------
        output_mass : float
            Point mass at the output point [kg].
        elbow_masses : pair of float
            Point masses at the elbows (passive joints) [kg].
        gravity : pair of float
            [m/s^2]; the paper's linkage lies in a horizontal plane, (0, 0).
        arm_masses, arm_inertias, rod_masses, rod_inertias : pairs of float
            Rigid links, uniform: centre of mass at mid-length, inertia about it
            [kg, kg m^2].
        distribute_output : bool
            Split the output mass between the legs, eq. (16) (the paper's choice).
        """
        values = {
            name: check_masses(name, value, 2)
            for name, value in (
                ("elbow_masses", elbow_masses),
                ("arm_masses", arm_masses),
                ("arm_inertias", arm_inertias),
                ("rod_masses", rod_masses),
                ("rod_inertias", rod_inertias),
            )
        }
        bodies = self.leg.bodies(
            self.output,
            self.legs,
            arm_com=0.5 * np.asarray(self.legs.arm),
            rod_com=0.5 * np.asarray(self.legs.rod),
            **values,
        )
        return self._dynamic_parameters(
            bodies=bodies,
            platform_mass=one_number("output_mass", output_mass),
            platform_inertia=0.0,
            platform_com=None,
            gravity=gravity,
            distribute_output=distribute_output,
        )


__all__ = ["FiveBar"]
