"""The Gough-Stewart platform (6-UPS): six legs of actuated length between the base and a 6-DOF platform.

Leg i joins the base point A_i (base frame, z up) to the platform point c_i (platform
frame) at P_i = p + R c_i: a passive universal joint at A_i, an actuated prismatic joint
(the leg length rho_i [m], effort a force along the leg [N]), a passive spherical joint at
P_i. The output is the platform's pose x = [p, R.ravel()] (12,), with D_x f and every
output velocity in the twist chart (:mod:`scpm.se3`), as for the HEXA. Built from legs
(:mod:`scpm.mechanisms.legs`): f_i = |p + R c_i - A_i|^2 - rho_i^2 [m^2], one
inverse-kinematics branch rho_i = |P_i - A_i|; passive joints per leg [u_1, u_2, s_1, s_2,
s_3] (n_p = 30, rad), all zero at the reference pose p = base centroid + (0, 0,
reference_height), R = I.

DK singularities: row i of D_x f is 2 [d_i, (R c_i) x d_i], d_i = P_i - A_i: the Pluecker
coordinates of leg i's line (moment about the platform origin). D_x f is singular exactly
where the six lines are linearly dependent (Merlet, Int. J. Robotics Research 8(5), 1989).

Default geometry: the semi-regular 6-6 platform. Base joints at radius 1 m in pairs at
120 j +- 15 degrees, platform joints at radius 0.5 m in pairs turned by 60 degrees,
60 + 120 j +- 15 degrees; each base joint goes to the nearer joint of the platform pair
next to it (legs 2j and 2j + 1, mirror images about the vertical plane at 120 j
degrees); reference height 1 m. Fichter's singularity (Int. J. Robotics Research 5(2),
1986): rotated by psi about the vertical axis through its centre, the platform meets a
DK singularity at psi = +-90 degrees at every height. For a twist (v_z e_z, w e_z) row i
reads 2 (h v_z + w R_b R_p sin(beta_pi + psi - beta_bi)) with beta the joints' polar angles;
the two legs of a base pair give sin(psi + 60 - a - b) and sin(psi - 60 + a + b)
(half-spacings a, b = 15 degrees), equal exactly at psi = +-90 degrees, and the three
pairs agree by symmetry: a screw about the vertical axis is then in the kernel.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from scpm._pytree import pytree_dataclass
from scpm.mechanisms.base import positive_scalar
from scpm.mechanisms.inertia import DynamicParameters
from scpm.mechanisms.legs.length import LEG_LENGTH
from scpm.mechanisms.legs.outputs import SPATIAL_POSE
from scpm.mechanisms.legs.robot import LegRobot, check_attachments, check_points


def semi_regular_layout(
    base_radius: float = 1.0, platform_radius: float = 0.5, base_half_angle: float = 15.0, platform_half_angle: float = 15.0
) -> tuple[np.ndarray, np.ndarray]:
    """Base points A (6, 3) and platform points c (6, 3) [m] of the semi-regular 6-6 platform (see the module docstring).

    Leg 2j + 1 starts at 120 j + base_half_angle degrees and ends at 120 j + 60 -
    platform_half_angle; leg 2j is its mirror image, from 120 j - base_half_angle to
    120 j - 60 + platform_half_angle. Angles in degrees, both plates in z = 0.
    """
    base_angles, plate_angles = [], []
    for j in range(3):
        centre = 120.0 * j
        base_angles += [centre - base_half_angle, centre + base_half_angle]
        plate_angles += [centre - 60.0 + platform_half_angle, centre + 60.0 - platform_half_angle]

    def circle(radius, degrees):
        a = np.radians(degrees)
        return radius * np.column_stack([np.cos(a), np.sin(a), np.zeros_like(a)])

    return circle(base_radius, base_angles), circle(platform_radius, plate_angles)


DEFAULT_BASE, DEFAULT_PLATFORM = semi_regular_layout()


def reference_pose(base, height: float = 1.0) -> np.ndarray:
    """[p, R.ravel()] with p = base centroid + (0, 0, height), R = I, where every passive joint is zero; shape (12,)."""
    p = np.mean(np.asarray(base, dtype=float), axis=0) + np.array([0.0, 0.0, height])
    return np.concatenate([p, np.eye(3).ravel()])


@pytree_dataclass
class GoughStewart(LegRobot):
    """Gough-Stewart platform with six actuated leg lengths; x = [p, R.ravel()] (12,), theta_a = leg lengths [m].

    ``legs`` holds A_i, c_i and the passive joints' reference frames
    (:class:`scpm.mechanisms.legs.length.LengthLegs`); build it with :meth:`create`.
    """

    output: ClassVar = SPATIAL_POSE
    leg: ClassVar = LEG_LENGTH
    n: ClassVar[int] = 6
    k: ClassVar[int] = 6
    n_p: ClassVar[int] = 30
    kind: ClassVar[str] = "gough_stewart"
    parameter_names: ClassVar[tuple[str, ...]] = ("base_points", "platform_points")

    @classmethod
    def create(
        cls, base_points=DEFAULT_BASE, platform_points=DEFAULT_PLATFORM, *, reference_height=1.0, stroke=None
    ) -> GoughStewart:
        """A Gough-Stewart platform from its attachment points.

        Parameters
        ----------
        base_points : array_like, shape (6, 3) (or flattened, 18)
            A_i in the base frame [m].
        platform_points : array_like, shape (6, 3) (or flattened, 18)
            c_i in the platform frame [m]; leg i joins A_i to c_i.
        reference_height : float
            Height of the reference pose above the base centroid [m], where the universal and
            spherical joints read zero (their locks are a quarter turn away from it).
        stroke : None, [rho_min, rho_max] or one pair per leg, optional
            Leg-length limits [m], which ``reach_margin`` reports; none by default.
        """
        base = check_points("base_points", base_points, 6, 3)
        plate = check_points("platform_points", platform_points, 6, 3)
        x_ref = reference_pose(base, positive_scalar("reference_height", reference_height))
        check_attachments(SPATIAL_POSE, base, plate, x_ref)
        return cls(legs=LEG_LENGTH.build(SPATIAL_POSE, base, plate, x_ref, stroke))

    def dynamic_parameters(
        self,
        *,
        platform_mass: float = 10.0,
        platform_inertia=(0.625, 0.625, 1.25),
        platform_com=None,
        cylinder_masses=2.0,
        cylinder_com=0.3,
        cylinder_inertias=0.05,
        piston_masses=1.0,
        piston_com=0.3,
        piston_inertias=0.03,
        gravity=(0.0, 0.0, -9.81),
        distribute_output: bool = False,
    ) -> DynamicParameters:
        """Dynamic parameters (representative values of a 1 m platform, not a datasheet's).

        Parameters
        ----------
        platform_mass : float
            Platform and load [kg].
        platform_inertia : three floats
            Principal moments about the centre of mass along the platform axes [kg m^2]
            (default: a uniform disc of radius 0.5 m).
        platform_com : three floats, optional
            Centre of mass in the platform frame [m]; the origin p by default.
        cylinder_masses, cylinder_com, cylinder_inertias : one or six floats
            Each leg's cylinder: mass [kg], centre of mass at this distance from A_i along
            the leg [m], moment of inertia about it across the leg [kg m^2].
        piston_masses, piston_com, piston_inertias : one or six floats
            Each leg's piston, its centre of mass this distance back from P_i [m].
        gravity : three floats
            [m/s^2] in the base frame; g along -z by default.
        distribute_output : bool
            Split the platform between the legs, eq. (16); by default it has an equation of its own.
        """
        bodies = LEG_LENGTH.bodies(
            SPATIAL_POSE, 6, cylinder_masses, cylinder_com, cylinder_inertias, piston_masses, piston_com, piston_inertias
        )
        return self._dynamic_parameters(
            bodies=bodies,
            platform_mass=platform_mass,
            platform_inertia=platform_inertia,
            platform_com=platform_com,
            gravity=gravity,
            distribute_output=distribute_output,
        )


__all__ = ["DEFAULT_BASE", "DEFAULT_PLATFORM", "GoughStewart", "reference_pose", "semi_regular_layout"]
