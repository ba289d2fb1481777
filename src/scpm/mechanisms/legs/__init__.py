"""Robots built from legs: an output (the platform's pose or position) plus n legs of one structure.

The paper's class (section 2): n sub-chains, one actuated joint each, whose closure row
f_i depends on that joint alone. A leg-built robot is described, not hand-written:

* an **output kind** (``outputs``): how the platform's attachments move with x, its
  frame and chart, and the passive joints shared by every leg type: the *direction joint*
  that points a leg's straight link along a direction (a revolute in the plane, a
  universal joint in space) and the *platform joint* between the leg and the platform
  (a revolute for a planar pose, a spherical joint for a spatial one, none for a point
  that only translates);
* a **leg type**, one actuated joint and a passive distance constraint to the platform:
  ``length`` (the prismatic leg length, RPR / UPS), ``slider`` (an actuated slider on a
  fixed axis and a rod of fixed length, PRR / the linear Delta's) and ``arm`` (an actuated
  revolute arm and a rod of fixed length, RR / R-(SS) / R-U-S: the five-bar's, the 3-RRR's,
  the Delta's and the HEXA's). Per leg, each gives the closure row, the inverse kinematics,
  the reach margin, the working mode, the passive joints, the serial chain's link frames
  and closure (11), the bodies on its links and the box of its reach, each written for one
  leg and one output kind;
* the **robot** (``robot.LegRobot``): the Mechanism protocol from those two, every
  per-leg quantity as one ``jax.vmap`` over the leg arrays.

Every leg-built robot of scpm is a LegRobot: the five-bar, 3-RRR, Delta and HEXA
(``scpm.mechanisms.five_bar`` ... ``hexa``, on ``arm.ArmRobot``), the 3-RPR and the
Gough-Stewart platform (leg lengths), the 3-PRR and the linear Delta (sliders), and the
robots of a description (``described``, a scenario's ``kind = "legs"``). A new leg type is
one more class with the methods of :class:`length.LegLength`, reusing the output kinds'
joints.
"""

from scpm.mechanisms.legs.arm import ARM_ROD, ArmLegs, ArmRobot, ArmRod
from scpm.mechanisms.legs.length import LEG_LENGTH, LegLength, LengthLegs
from scpm.mechanisms.legs.outputs import (
    PLANAR_POINT,
    PLANAR_POSE,
    SPATIAL_POINT,
    SPATIAL_POSE,
    PlanarPoint,
    PlanarPose,
    SpatialPoint,
    SpatialPose,
)
from scpm.mechanisms.legs.robot import LegRobot
from scpm.mechanisms.legs.slider import SLIDER_ROD, SliderLegs, SliderRod

__all__ = [
    "ARM_ROD",
    "ArmLegs",
    "ArmRobot",
    "ArmRod",
    "LEG_LENGTH",
    "PLANAR_POINT",
    "PLANAR_POSE",
    "SLIDER_ROD",
    "SPATIAL_POINT",
    "SPATIAL_POSE",
    "LegLength",
    "LegRobot",
    "LengthLegs",
    "PlanarPoint",
    "PlanarPose",
    "SliderLegs",
    "SliderRod",
    "SpatialPoint",
    "SpatialPose",
]
