"""The planar 3-RPR parallel manipulator: three legs of actuated length between a fixed and a mobile triangle.

Leg i joins the base point A_i (fixed frame) to the platform point c_i (platform frame)
at P_i = (x, y) + R(phi) c_i: a passive revolute at A_i, an actuated prismatic joint
(the leg length rho_i [m], effort a force along the leg [N]), a passive revolute at P_i.
The output is the platform pose x = (x, y, phi) [m, m, rad]. Built from legs
(:mod:`scpm.mechanisms.legs`): f_i = |P_i - A_i|^2 - rho_i^2 [m^2], one inverse-kinematics
branch rho_i = |P_i - A_i|, passive joints per leg [base revolute, platform revolute]
(n_p = 6, rad), both zero at the reference pose (x, y) = the base centroid, phi = 0.

DK singularities: row i of D_x f is 2 [d_i, (R c_i) x d_i], d_i = P_i - A_i, the line of
leg i in Pluecker coordinates; D_x f is singular exactly when the three leg lines meet in
one point or are parallel (Merlet, "Parallel Robots", 2006, ch. 6; Bonev, Zlatanov and
Gosselin, J. Mech. Design 125, 2003).

Default geometry: both triangles equilateral, the base of circumradius 1 m (vertices at
-150, -30 and 90 degrees, as the 3-RRR's), the platform of circumradius 0.3 m turned by
90 degrees against it (c_i = 0.3 R(90 deg) u_i). The triangles are similar, so at the
platform orientations where they are homothetic, phi = -90 and +90 degrees, the lines
A_i P_i meet in the centre of the homothety whatever (x, y): the whole of those two
orientations is singular (Sefrioui and Gosselin, Mech. Mach. Theory 30, 1995), and a pure
rotation from the reference pose meets it after a quarter turn.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from scpm._pytree import pytree_dataclass
from scpm.mechanisms.inertia import DynamicParameters
from scpm.mechanisms.legs.length import LEG_LENGTH
from scpm.mechanisms.legs.outputs import PLANAR_POSE
from scpm.mechanisms.legs.robot import LegRobot, check_attachments, check_points


def regular_triangle(radius: float, turn: float = 0.0) -> np.ndarray:
    """Vertices at polar angles -150, -30 and 90 degrees (+ turn [rad]) at ``radius`` [m], shape (3, 2)."""
    angles = np.radians([-150.0, -30.0, 90.0]) + turn
    return radius * np.column_stack([np.cos(angles), np.sin(angles)])


DEFAULT_BASE = regular_triangle(1.0)
DEFAULT_PLATFORM = regular_triangle(0.3, np.pi / 2)


def reference_pose(base) -> np.ndarray:
    """(centroid of the base points, phi = 0), where every passive joint is zero; shape (3,)."""
    return np.array([*np.mean(np.asarray(base, dtype=float), axis=0), 0.0])


@pytree_dataclass
class ThreeRPR(LegRobot):
    """Planar 3-RPR with actuated leg lengths; x = (x, y, phi), theta_a = leg lengths [m].

    ``legs`` holds A_i, c_i and the passive joints' reference frames
    (:class:`scpm.mechanisms.legs.length.LengthLegs`); build it with :meth:`create`.
    """

    output: ClassVar = PLANAR_POSE
    leg: ClassVar = LEG_LENGTH
    n: ClassVar[int] = 3
    k: ClassVar[int] = 3
    n_p: ClassVar[int] = 6
    kind: ClassVar[str] = "three_rpr"
    parameter_names: ClassVar[tuple[str, ...]] = ("base_points", "platform_points")

    @classmethod
    def create(cls, base_points=DEFAULT_BASE, platform_points=DEFAULT_PLATFORM, *, stroke=None) -> ThreeRPR:
        """A 3-RPR from its attachment points.

        Parameters
        ----------
        base_points : array_like, shape (3, 2) (or flattened, 6)
            A_i in the fixed frame [m].
        platform_points : array_like, shape (3, 2) (or flattened, 6)
            c_i in the platform frame [m]; leg i joins A_i to c_i.
        stroke : None, [rho_min, rho_max] or one pair per leg, optional
            Leg-length limits [m], which ``reach_margin`` reports; none by default.
        """
        base = check_points("base_points", base_points, 3, 2)
        plate = check_points("platform_points", platform_points, 3, 2)
        x_ref = reference_pose(base)
        check_attachments(PLANAR_POSE, base, plate, x_ref)
        return cls(legs=LEG_LENGTH.build(PLANAR_POSE, base, plate, x_ref, stroke))

    def dynamic_parameters(
        self,
        *,
        platform_mass: float = 2.0,
        platform_inertia: float = 0.05,
        platform_com=None,
        cylinder_masses=1.0,
        cylinder_com=0.25,
        cylinder_inertias=0.02,
        piston_masses=0.5,
        piston_com=0.25,
        piston_inertias=0.01,
        gravity=(0.0, 0.0),
        distribute_output: bool = False,
    ) -> DynamicParameters:
        """Dynamic parameters (representative values, not a datasheet's).

        Parameters
        ----------
        platform_mass, platform_inertia : float
            The platform [kg] and its moment of inertia about its centre of mass [kg m^2].
        platform_com : pair of float, optional
            Its centre of mass in the platform frame [m]; the origin by default.
        cylinder_masses, cylinder_com, cylinder_inertias : one or three floats
            Each leg's cylinder: mass [kg], centre of mass at this distance from A_i along
            the leg [m], moment of inertia about it [kg m^2].
        piston_masses, piston_com, piston_inertias : one or three floats
            Each leg's piston, its centre of mass this distance back from P_i [m].
        gravity : pair of float
            [m/s^2] in the fixed frame; a horizontal manipulator by default.
        distribute_output : bool
            Split the platform between the legs, eq. (16); by default it has an equation of its own.
        """
        bodies = LEG_LENGTH.bodies(
            PLANAR_POSE, 3, cylinder_masses, cylinder_com, cylinder_inertias, piston_masses, piston_com, piston_inertias
        )
        return self._dynamic_parameters(
            bodies=bodies,
            platform_mass=platform_mass,
            platform_inertia=platform_inertia,
            platform_com=platform_com,
            gravity=gravity,
            distribute_output=distribute_output,
        )


__all__ = ["DEFAULT_BASE", "DEFAULT_PLATFORM", "ThreeRPR", "reference_pose", "regular_triangle"]
