"""The planar 3-RRR parallel manipulator (paper section 5.2, Figure 7; Gosselin and Angeles 1990).

A mobile plate is joined to a fixed plate by three R-R-R legs; the first joint of each
leg, on the fixed plate, is actuated.

Frames: the fixed frame X_o has its origin at the centre of gravity of the fixed
plate; the mobile frame X_m at the centre of gravity of the mobile plate. The output is
the pose of X_m in X_o, x = (x, y, phi) [m, m, rad], phi counter-clockwise from the
X_o x axis. R(phi) is the planar rotation by phi.

Leg i (i = 0, 1, 2: row i of every per-leg array; legs 1, 2, 3 in the paper's
numbering) has its base joint at A_i (fixed frame) and its platform joint at
P_i = (x, y) + R(phi) p_i, with p_i given in the mobile frame. theta_i is the angle of
arm i from the +x axis, counter-clockwise [rad]; elbow B_i = A_i + l_i (cos, sin)(theta_i);
rod i of length m_i joins B_i to P_i.

Default geometry (the paper's): both plates are equilateral triangles, of side 2.0 m
(fixed) and 1.0 m (mobile), with their vertices at the polar angles -150, -30 and 90
degrees from their centres of gravity (circumradius side / sqrt(3)): A_0 bottom left,
A_1 bottom right, A_2 top, p_i likewise, so that at phi = 0 the mobile triangle is
parallel to the fixed one and a rotation by 120 degrees maps leg i onto leg i + 1.
l_i = m_i = 0.7 m. (The paper calls the plates isosceles; sides "equal to 2.0 m and
1.0 m" make them equilateral.)

The closure of leg i is written with squared lengths, f_i = |P_i(x) - B_i(theta_i)|^2 - m_i^2
[m^2]: smooth everywhere, and it depends on theta_i alone, so D_theta f is diagonal.

Working mode of leg i: +1 when the elbow B_i lies counter-clockwise of the line from
A_i to P_i, -1 otherwise (the five-bar's convention).

Passive joints, per leg [elbow, platform joint], flattened leg by leg (n_p = 6, rad, in
(-pi, pi]): theta_p[2 i] is the angle of rod i relative to arm i; theta_p[2 i + 1] the
angle of the line from P_i towards the plate's centre of gravity, -R(phi) p_i, at the
angle phi + beta_i with beta_i = atan2(-p_i) fixed by the geometry, relative to rod i:
theta_i + theta_p[2 i] + theta_p[2 i + 1] = phi + beta_i (mod 2 pi). Each leg is a serial
chain A_i -> B_i -> P_i of links l_i, m_i and the plate, whose frame is the mobile frame
X_m (at the angle phi).

The robot is built from legs (:mod:`scpm.mechanisms.legs.arm`, on ``PLANAR_POSE``): the
closure, the inverse kinematics, the passive joints and the sub-chains are the leg
builder's, the platform revolute's constant offset S_i = -beta_i.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from scpm._pytree import pytree_dataclass
from scpm.errors import ArgumentError
from scpm.mechanisms.base import check_positive_lengths, positive_scalar
from scpm.mechanisms.inertia import DynamicParameters, check_masses
from scpm.mechanisms.legs.arm import ArmRobot, arm_legs
from scpm.mechanisms.legs.outputs import PLANAR_POSE
from scpm.mechanisms.legs.robot import check_points, one_number


def equilateral_triangle(side: float) -> np.ndarray:
    """Vertices of an equilateral triangle of the given side about its centroid, shape (3, 2) [m]."""
    # Written out rather than from cos and sin of the polar angles, so that the top vertex
    # lies exactly on the y axis and the three legs are exactly symmetric.
    side = float(side)
    low, high = -side / (2.0 * np.sqrt(3.0)), side / np.sqrt(3.0)
    return np.array([[-0.5 * side, low], [0.5 * side, low], [0.0, high]])


@pytree_dataclass
class ThreeRRR(ArmRobot):
    """Planar 3-RRR manipulator with actuated base joints and a plate output (x, y, phi).

    ``create`` builds the equilateral plates of the paper from their sides; other
    geometries come from :meth:`from_points`. The legs' values read back as ``base``
    (A_i, (3, 2), fixed frame), ``plate`` (p_i, (3, 2), mobile frame, relative to the plate's
    centre of gravity), ``l`` and ``m`` (3,) [m]. See the module docstring for frames,
    working modes and passive joints.
    """

    output: ClassVar = PLANAR_POSE
    n: ClassVar[int] = 3
    k: ClassVar[int] = 3
    n_p: ClassVar[int] = 6
    kind: ClassVar[str] = "three_rrr"
    parameter_names: ClassVar[tuple[str, ...]] = ("base_side", "plate_side", "l", "m")

    @classmethod
    def create(cls, base_side=2.0, plate_side=1.0, l=(0.7, 0.7, 0.7), m=(0.7, 0.7, 0.7)) -> ThreeRRR:
        """Equilateral fixed and mobile plates (vertices as in the module docstring).

        Parameters
        ----------
        base_side, plate_side : float (or a one-element list)
            Sides of the fixed and mobile triangles [m].
        l, m : three floats
            Arm and rod lengths [m].
        """
        base_side, plate_side = positive_scalar("base_side", base_side), positive_scalar("plate_side", plate_side)
        return cls.from_points(equilateral_triangle(base_side), equilateral_triangle(plate_side), l, m)

    @classmethod
    def from_points(cls, base, plate, l, m) -> ThreeRRR:
        """Any geometry: A_i (3, 2) fixed frame, p_i (3, 2) mobile frame, l and m (3,) [m];
        :class:`scpm.errors.ArgumentError` naming the argument."""
        base, plate = check_points("base", base, 3, 2), check_points("plate", plate, 3, 2)
        check_positive_lengths("l", l, 3)
        check_positive_lengths("m", m, 3)
        beta = np.arctan2(-plate[:, 1], -plate[:, 0])
        outward = np.tile([1.0, 0.0], (3, 1))  # theta_i from the +x axis
        return cls(legs=arm_legs(base, outward, plate, l, m, -beta))

    def dynamic_parameters(
        self,
        *,
        plate_mass: float = 10.0,
        plate_inertia: float = 10.0,
        arm_masses=(10.0, 10.0, 10.0),
        rod_masses=(10.0, 10.0, 10.0),
        link_mass_position: float = 0.5,
        arm_inertias=(0.0, 0.0, 0.0),
        rod_inertias=(0.0, 0.0, 0.0),
        gravity=(0.0, 0.0),
        distribute_output: bool = False,
    ) -> DynamicParameters:
        """Dynamic parameters; the defaults are the paper's (section 5.2).

        Parameters
        ----------
        plate_mass, plate_inertia : float
            Mobile plate, its centre of gravity at the origin of X_m [kg, kg m^2 about it].
        arm_masses, rod_masses : three floats
            Lumped mass of each arm l_i and rod m_i [kg] (paper: 10 kg each).
        link_mass_position : float
            Where the lumped masses sit, as a fraction of the link length from the
            link's proximal joint: 0 at A_i (arm) and B_i (rod), 1 at B_i (arm) and P_i
            (rod); default 0.5, mid-length.
        arm_inertias, rod_inertias : three floats
            Rotational inertia of each arm and rod about its mass point [kg m^2]; the
            paper's lumped-mass links have none.
        gravity : pair of float
            [m/s^2] in the fixed frame; the paper's manipulator is horizontal, (0, 0).
        distribute_output : bool
            Split the plate between the legs, eq. (16); by default the plate has an
            equation of motion of its own.
        """
        values = {
            name: check_masses(name, value, 3)
            for name, value in (
                ("arm_masses", arm_masses),
                ("rod_masses", rod_masses),
                ("arm_inertias", arm_inertias),
                ("rod_inertias", rod_inertias),
            )
        }
        plate_m, plate_i = one_number("plate_mass", plate_mass), one_number("plate_inertia", plate_inertia)
        position = np.asarray(link_mass_position, dtype=float)
        if position.shape != () or not np.isfinite(position) or not 0.0 <= position <= 1.0:
            raise ArgumentError(
                f"link_mass_position: expected one number in [0, 1] (fraction of the link length), "
                f"got {np.asarray(link_mass_position).tolist()}"
            )
        bodies = self.leg.bodies(
            self.output,
            self.legs,
            arm_com=position * np.asarray(self.legs.arm),
            rod_com=position * np.asarray(self.legs.rod),
            **values,
        )
        return self._dynamic_parameters(
            bodies=bodies,
            platform_mass=plate_m,
            platform_inertia=plate_i,
            platform_com=None,
            gravity=gravity,
            distribute_output=distribute_output,
        )


__all__ = ["ThreeRRR", "equilateral_triangle"]
