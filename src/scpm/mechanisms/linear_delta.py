"""The linear Delta (as in Delta 3-D printers): three carriages on parallel vertical towers, parallelogram rods.

Frames: the base frame has z up and its origin at the centre of the bed, between the
three towers. Tower i stands at the polar angle phi_i (0, 120 and 240 degrees by
default): its carriage slides along u_i = e_z from A_i = R_z(phi_i) (r_b, 0, 0) at bed
level, where rho_i = 0; r_b is the horizontal distance from the centre to the line of
the carriage's rod joints (the printer's tower radius). The actuated coordinate is the
carriage height rho_i [m] (effort: the vertical force on the carriage [N]). Each carriage
carries a parallelogram of two equal rods, whose far ends hold the effector (the
platform) at the points P_i = p + c_i, c_i = R_z(phi_i) (r_p, 0, 0). The parallelograms
keep the effector parallel to the bed, so the output is its position x = p = (x, y, z)
[m], n = 3; each parallelogram is modelled as one rod of its rods' length m_i from the
middle of its carriage bar, B_i = A_i + rho_i u_i, to the middle of its effector bar,
P_i (the two rods move alike).

Built from legs (:mod:`scpm.mechanisms.legs`, leg type :mod:`scpm.mechanisms.legs.slider`,
output :data:`scpm.mechanisms.legs.outputs.SPATIAL_POINT`): f_i = |P_i - B_i|^2 - m_i^2
[m^2]; two inverse-kinematics branches per leg, rho_i = a_i + w_i sqrt(m_i^2 - |e_i|^2),
a_i the height of P_i, |e_i| its horizontal distance from the tower's joint line: w_i = +1
is the printer's, the carriage above the effector, w_i = -1 the carriage below it.
reach_margin = 1 - |e_i|^2 / m_i^2: the reachable positions lie inside the three vertical
cylinders of radius m_i about the lines through A_i - c_i. Passive joints per leg: the
parallelogram as a universal joint [u_1, u_2] (n_p = 6, rad), u_1 about the carriage's
horizontal hinge axis (along the tangent R_z(phi_i) e_y at the reference pose), u_2 the
parallelogram's sideways swing; both zero at the reference pose p = (0, 0, 0) (the
effector on the bed at the centre) and singular only with the rods along the hinge axis.

DK singularities: row i of D_x f is 2 (P_i - B_i)^T, the rod's direction, so D_x f is
singular exactly when the three rods are parallel to one plane (the parallel, type II
singularity of Gosselin and Angeles, IEEE Trans. Robot. Autom. 6(3), 1990, in the form
it takes for Delta-type translational robots): the effector can move across that plane
while the carriages stand still, to first order, and the rods, which push only along
themselves, cannot hold a force across it. With the default dimensions no such position
lies in the printer's mode (+1, +1, +1): over the whole reachable region |det D_x f| is
smallest at the centre and at most 13 % larger anywhere else. It is met in mixed modes, e.g. carriage 1
below the effector (-1, +1, +1), which the SC motion enters through leg 1's IK singularity
(rod 1 horizontal at the reach boundary, where the output reverses along its path).

Default dimensions, representative of a small Delta printer, not measured ones: tower
radius r_b = 0.2 m, effector attachment radius r_p = 0.04 m, rods m = 0.25 m (effective
radius r_b - r_p = 0.16 m; printers' firmware calls it the delta radius). Pass a real
printer's dimensions in the scenario's [mechanism] table.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from scpm._pytree import pytree_dataclass
from scpm.errors import ArgumentError
from scpm.mechanisms.base import positive_scalar
from scpm.mechanisms.delta import LEG_ANGLES
from scpm.mechanisms.inertia import DynamicParameters
from scpm.mechanisms.legs.outputs import SPATIAL_POINT
from scpm.mechanisms.legs.robot import LegRobot, check_points
from scpm.mechanisms.legs.slider import SLIDER_ROD

DEFAULT_TOWER_RADIUS = 0.2
DEFAULT_PLATFORM_RADIUS = 0.04
DEFAULT_ROD = 0.25


def tower_layout(tower_radius: float, platform_radius: float, angles=LEG_ANGLES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A_i, u_i, c_i), each (3, 3): towers at the polar ``angles`` [rad], vertical, joint lines at
    ``tower_radius`` [m], effector points at ``platform_radius`` [m], A_i at bed level z = 0."""
    radial = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(len(angles))])
    axes = np.tile([0.0, 0.0, 1.0], (len(angles), 1))
    return tower_radius * radial, axes, platform_radius * radial


def reference_pose(base, plate) -> np.ndarray:
    """p = mean(A_i - c_i), shape (3,): the effector centred between the towers at the level of the A_i
    (the origin for the default layout), where every passive joint is zero."""
    return np.mean(np.asarray(base, dtype=float) - np.asarray(plate, dtype=float), axis=0)


@pytree_dataclass
class LinearDelta(LegRobot):
    """Linear Delta with three actuated carriages and a translating effector; x = p (3,) [m], theta_a = carriage heights [m].

    ``legs`` holds A_i, u_i, c_i, m_i and the universal joints' reference frames
    (:class:`scpm.mechanisms.legs.slider.SliderLegs`); build it with :meth:`create` (the
    printer's symmetric layout) or :meth:`from_legs` (any three sliders).
    """

    output: ClassVar = SPATIAL_POINT
    leg: ClassVar = SLIDER_ROD
    n: ClassVar[int] = 3
    k: ClassVar[int] = 3
    n_p: ClassVar[int] = 6
    kind: ClassVar[str] = "linear_delta"
    parameter_names: ClassVar[tuple[str, ...]] = ("tower_radius", "platform_radius", "m")

    @classmethod
    def create(cls, tower_radius=DEFAULT_TOWER_RADIUS, platform_radius=DEFAULT_PLATFORM_RADIUS, m=DEFAULT_ROD) -> LinearDelta:
        """The symmetric printer: vertical towers at 0, 120 and 240 degrees.

        Parameters
        ----------
        tower_radius : float (or a one-element list)
            r_b, the horizontal distance of each carriage's rod joint line from the centre [m].
        platform_radius : float (or a one-element list)
            r_p, the distance of each rod's effector joint from the effector's centre [m].
        m : float or three floats
            Rod lengths [m]; each must exceed r_b - r_p, so that the centre is reachable.
        """
        r_b = positive_scalar("tower_radius", tower_radius)
        r_p = positive_scalar("platform_radius", platform_radius)
        if r_p >= r_b:
            raise ArgumentError(f"platform_radius: must be smaller than tower_radius ({r_b} m), got {r_p} m")
        return cls.from_legs(*tower_layout(r_b, r_p), m)

    @classmethod
    def from_legs(cls, base_points, axes, platform_points, m) -> LinearDelta:
        """Any three sliders with rods to a translating effector.

        Parameters
        ----------
        base_points : array_like, shape (3, 3) (or flattened, 9)
            A_i, slider i's origin (rho_i = 0) [m].
        axes : array_like, shape (3, 3) (or flattened, 9)
            u_i, slider i's direction (normalised here).
        platform_points : array_like, shape (3, 3) (or flattened, 9)
            c_i, rod i's effector joint relative to the effector's centre p [m].
        m : float or three floats
            Rod lengths [m]; each rod must reach at the reference pose mean(A_i - c_i).
        """
        base = check_points("base_points", base_points, 3, 3)
        plate = check_points("platform_points", platform_points, 3, 3)
        return cls(legs=SLIDER_ROD.build(SPATIAL_POINT, base, axes, plate, m, reference_pose(base, plate)))

    def dynamic_parameters(
        self,
        *,
        platform_mass: float = 0.3,
        slider_masses=0.2,
        rod_masses=0.04,
        rod_inertias=2e-4,
        gravity=(0.0, 0.0, -9.81),
        distribute_output: bool = False,
    ) -> DynamicParameters:
        """Dynamic parameters (representative values of a small printer; not a datasheet's).

        Parameters
        ----------
        platform_mass : float
            Effector with its hot end [kg], centre of mass at p. It does not rotate, so its
            inertia tensor plays no role.
        slider_masses : one or three floats
            Each carriage with its share of the belt, a point mass at B_i [kg].
        rod_masses, rod_inertias : one or three floats
            Each parallelogram's two rods together, centre of mass at the middle of B_i P_i [kg],
            moment of inertia about it for axes across the rods [kg m^2] (default about
            m L^2 / 12 of 0.04 kg, 0.25 m).
        gravity : three floats
            [m/s^2] in the base frame; g along -z by default.
        distribute_output : bool
            Split the effector between the legs, eq. (16); by default it has an equation of its own.
        """
        return self._dynamic_parameters(
            bodies=SLIDER_ROD.bodies(SPATIAL_POINT, self.legs, slider_masses, rod_masses, rod_inertias),
            platform_mass=platform_mass,
            platform_inertia=(0.0, 0.0, 0.0),
            platform_com=None,
            gravity=gravity,
            distribute_output=distribute_output,
        )


__all__ = [
    "DEFAULT_PLATFORM_RADIUS",
    "DEFAULT_ROD",
    "DEFAULT_TOWER_RADIUS",
    "LinearDelta",
    "reference_pose",
    "tower_layout",
]
