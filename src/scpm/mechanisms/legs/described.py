"""Robots described by data: an output kind and a list of legs of one type, no Python class per robot.

``describe("planar_pose", [LengthLeg(base=..., platform=...), ...])`` builds the same
:class:`scpm.mechanisms.legs.robot.LegRobot` that a built-in robot (``ThreeRPR``,
``ThreePRR``, ``FiveBar``, ``ThreeRRR``, ``Delta``, ``Hexa``, ...) is, from plain numbers; a scenario file's ``[mechanism] kind = "legs"``
(:mod:`scpm.io.legs_file`) calls it. The pieces:

* ``OUTPUTS``: the output kinds by name (``planar_point``, ``planar_pose``,
  ``spatial_point``, ``spatial_pose``); the output fixes the number of legs, n = its
  degrees of freedom (2, 3, 3, 6), and the dimension d of every point (2 or 3);
* ``LEG_TYPES``: the leg types by name, each a frozen dataclass of one leg's values (its
  fields are the keys of a ``[[mechanism.leg]]`` table) that knows its leg type
  (:mod:`scpm.mechanisms.legs.length`, ``.slider``, ``.arm``), how to build the leg arrays
  and the robot class that carries its ``dynamic_parameters`` (its defaults those of the
  built-in robot of that leg type: by dimension for lengths and sliders, by output kind for
  arms, the five-bar's, 3-RRR's, Delta's or HEXA's). A new leg type is one more such
  dataclass and one entry in ``LEG_TYPES``;
* the reference pose, where every passive joint reads zero (the built-in robots' choice
  unless ``reference_pose`` is given): a planar pose at the base centroid with phi = 0
  (as the 3-RPR's and 3-PRR's), a point output at mean(A_i - c_i) (as the linear
  Delta's: the legs' base-to-platform vectors sum to zero), a spatial pose 1 m above the
  base centroid with R = I (as the Gough-Stewart's), or on arm legs the mean rod length
  below it (as the HEXA's). An arm's direction joint is seen from the arm: only its
  platform joint reads zero there.

Every problem is an :class:`scpm.errors.ArgumentError` (a ``ValueError``) whose message starts with the field: ``output``,
``reference_pose``, ``leg`` (the list: its length, the legs' type, what two legs do
together) or ``leg[i].key`` for leg i's value, legs numbered from 1 as in every message
of scpm about legs. Units: SI, positions in m.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from typing import Any, ClassVar

import jax.numpy as jnp
import numpy as np

from scpm._pytree import pytree_dataclass
from scpm.errors import ArgumentError
from scpm.mechanisms.inertia import DynamicParameters
from scpm.mechanisms.legs.arm import ARM_ROD
from scpm.mechanisms.legs.length import LEG_LENGTH
from scpm.mechanisms.legs.outputs import PLANAR_POINT, PLANAR_POSE, SPATIAL_POINT, SPATIAL_POSE
from scpm.mechanisms.legs.robot import LegRobot, check_attachments
from scpm.mechanisms.legs.slider import SLIDER_ROD, check_slider_stroke
from scpm.se3 import exp_so3, pose_vector

OUTPUTS: dict[str, Any] = {
    "planar_point": PLANAR_POINT,
    "planar_pose": PLANAR_POSE,
    "spatial_point": SPATIAL_POINT,
    "spatial_pose": SPATIAL_POSE,
}
"""Output kinds by the name a description gives them."""

REFERENCE_HEIGHT = 1.0
"""Height of a spatial pose's default reference above the base centroid [m] (the Gough-Stewart's)."""

# The leg builder's checks name a robot's fields (ThreePRR.create's keywords); a description
# names them per leg. A check of two legs together, or of all, keeps its text and names the
# list's field instead (``m: leg 1's rod ...`` -> ``leg.rod: leg 1's rod ...``).
_FIELDS = {
    "base_points": "leg.base",
    "platform_points": "leg.platform",
    "axes": "leg.axis",
    "outward": "leg.outward",
    "l": "leg.arm",
    "m": "leg.rod",
    "stroke": "leg.stroke",
}

_GRAVITY = {2: (0.0, 0.0), 3: (0.0, 0.0, -9.81)}
"""Default gravity [m/s^2] by dimension: a horizontal plane, g along -z in space (the built-in robots')."""


def leg_field(i: int, key: str) -> str:
    """The field of leg i's (0-based) value ``key`` in messages: ``leg[i + 1].key``."""
    return f"leg[{i + 1}].{key}"


def check_point(field: str, value, output_name: str) -> np.ndarray:
    """One finite point of the output's dimension, shape (d,) [m]; ArgumentError naming ``field``."""
    dim = OUTPUTS[output_name].dim
    arr = np.asarray(value, dtype=float)
    names = "(x, y)" if dim == 2 else "(x, y, z)"
    if arr.shape != (dim,):
        raise ArgumentError(f"{field}: expected {dim} coordinates {names} for a {output_name} robot, got {arr.tolist()}")
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{field}: coordinates must be finite numbers, got {arr.tolist()}")
    return arr


def _length(field: str, value, why: str) -> float:
    """One link length > 0 [m] from a number or a one-element list; ArgumentError naming ``field``, saying
    ``why`` a zero length cannot be."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.shape != (1,) or not np.isfinite(arr[0]):
        raise ArgumentError(f"{field}: expected one finite number [m], got {np.asarray(value).tolist()}")
    if arr[0] <= 0.0:
        raise ArgumentError(f"{field}: must be positive [m], got {arr[0]} ({why})")
    return float(arr[0])


# A rod of zero length pins P_i to the actuated joint B_i: D_theta f_i = -2 (P_i - B_i) . dB_i/dtheta_i = 0.
_SLIDER_ROD = "without a rod the slider's position would not enter the closure to first order"
_ARM_ROD = "without a rod the arm's angle would not enter the closure to first order"
# An arm of zero length keeps its tip B_i at the hinge A_i, whatever its angle.
_ARM = "without an arm its angle would not move the rod, so it would not enter the leg's closure"


@dataclasses.dataclass(frozen=True, kw_only=True)
class LegDescription:
    """One leg as plain numbers: what every leg type has, the base and platform attachments.

    Attributes
    ----------
    base : sequence of float, shape (d,)
        The leg's base point in the base frame [m] (the leg type says which point).
    platform : sequence of float, shape (d,)
        Its platform attachment c_i in the platform frame [m] (for a point output, its
        offset from the output point).
    """

    base: Sequence[float]
    platform: Sequence[float]

    leg: ClassVar[Any]
    """The leg type (``LEG_LENGTH``, ``SLIDER_ROD``, ``ARM_ROD``)."""
    robot: ClassVar[type[DescribedRobot]]
    """The robot class of this leg type, which carries its ``dynamic_parameters``."""

    @classmethod
    def robot_for(cls, output_name: str) -> type[DescribedRobot]:
        """The robot class of this leg type on the output kind ``output_name``: ``robot`` (one for every output)."""
        return cls.robot

    @classmethod
    def default_reference(cls, output_name: str, legs: Sequence[Any], base: np.ndarray, plate: np.ndarray) -> np.ndarray:
        """x_ref where the description gives no ``reference_pose``: the module docstring's."""
        return reference_x(output_name, base, plate)

    @classmethod
    def build(cls, output_name: str, legs: Sequence[Any], base: np.ndarray, plate: np.ndarray, x_ref: np.ndarray) -> Any:
        """The leg arrays (leading axis n) from the legs with their checked points A_i and c_i, both (n, d)
        [m], at the reference pose x_ref; ArgumentError naming the field."""
        raise NotImplementedError


@pytree_dataclass
class DescribedRobot(LegRobot):
    """A robot of n legs of one type on one output kind, built by :func:`describe` from plain numbers.

    One concrete class per (output kind, leg type), made by :func:`robot_class`, fixes the
    class variables ``output``, ``leg``, ``n``, ``k``, ``n_p`` (and names the compiled
    programs); the leg type's subclass (:class:`DescribedLengthRobot`,
    :class:`DescribedSliderRobot`, :class:`DescribedArmRobot`) adds its ``dynamic_parameters``.
    """

    kind: ClassVar[str] = "legs"
    parameter_names: ClassVar[tuple[str, ...]] = ("output", "leg", "reference_pose")
    output_name: ClassVar[str]
    body_defaults: ClassVar[dict[Any, dict[str, Any]]]
    """The default masses and inertias by dimension d (2 or 3): the platform's and the leg bodies'."""

    def _body_defaults(self) -> dict[str, Any]:
        """The default masses and inertias of this robot: ``body_defaults`` of its dimension."""
        return self.body_defaults[self.output.dim]

    @classmethod
    def create(cls, output: str, leg: Sequence[LegDescription], reference_pose=None) -> DescribedRobot:
        """:func:`describe` (the Mechanism protocol's constructor; keywords as ``parameter_names``)."""
        return describe(output, leg, reference_pose=reference_pose)

    def _defaults_filled(self, given: dict[str, Any]) -> dict[str, Any]:
        """The keywords of ``dynamic_parameters`` with the defaults of this dimension filled in; a point
        output, which only translates, takes no platform inertia and no centre-of-mass offset."""
        if not self.output.rotates:
            for key in ("platform_inertia", "platform_com"):
                if given[key] is not None:
                    raise ArgumentError(f"{key}: a {self.output_name} platform only translates, so it takes none")
        defaults = {**self._body_defaults(), "gravity": _GRAVITY[self.output.dim]}
        if not self.output.rotates:
            defaults["platform_inertia"] = np.zeros(1 if self.output.dim == 2 else 3)
        values = {key: defaults[key] if given[key] is None else given[key] for key in defaults}
        return {**values, "platform_com": given["platform_com"], "distribute_output": given["distribute_output"]}

    def _described_dynamics(self, values: dict[str, Any], bodies) -> DynamicParameters:
        platform = ("platform_mass", "platform_inertia", "platform_com", "gravity", "distribute_output")
        return self._dynamic_parameters(bodies=bodies, **{key: values[key] for key in platform})


class DescribedLengthRobot(DescribedRobot):
    """Leg-length legs (RPR / UPS): the dynamic parameters of :class:`scpm.mechanisms.three_rpr.ThreeRPR`."""

    body_defaults: ClassVar[dict[int, dict[str, Any]]] = {
        # The 3-RPR's in the plane, the Gough-Stewart's in space.
        2: {
            "platform_mass": 2.0,
            "platform_inertia": 0.05,
            "cylinder_masses": 1.0,
            "cylinder_com": 0.25,
            "cylinder_inertias": 0.02,
            "piston_masses": 0.5,
            "piston_com": 0.25,
            "piston_inertias": 0.01,
        },
        3: {
            "platform_mass": 10.0,
            "platform_inertia": (0.625, 0.625, 1.25),
            "cylinder_masses": 2.0,
            "cylinder_com": 0.3,
            "cylinder_inertias": 0.05,
            "piston_masses": 1.0,
            "piston_com": 0.3,
            "piston_inertias": 0.03,
        },
    }

    def dynamic_parameters(
        self,
        *,
        platform_mass=None,
        platform_inertia=None,
        platform_com=None,
        cylinder_masses=None,
        cylinder_com=None,
        cylinder_inertias=None,
        piston_masses=None,
        piston_com=None,
        piston_inertias=None,
        gravity=None,
        distribute_output: bool = False,
    ) -> DynamicParameters:
        """Dynamic parameters; a value left None takes the default of this dimension (module docstring).

        Parameters
        ----------
        platform_mass : float
            The platform and its load [kg] (2.0 in the plane, 10.0 in space).
        platform_inertia : float or three floats
            About its centre of mass [kg m^2]: one number in the plane (0.05), the principal moments
            along the platform axes in space ((0.625, 0.625, 1.25)); none for a point output.
        platform_com : d floats, optional
            Its centre of mass in the platform frame [m]; the origin by default; none for a point output.
        cylinder_masses, cylinder_com, cylinder_inertias : one or n floats
            Each leg's cylinder: mass [kg], centre of mass this far from A_i along the leg [m],
            moment of inertia about it across the leg [kg m^2].
        piston_masses, piston_com, piston_inertias : one or n floats
            Each leg's piston, its centre of mass this far back from P_i [m].
        gravity : d floats
            [m/s^2] in the base frame: (0, 0) in the plane, (0, 0, -9.81) in space.
        distribute_output : bool
            Split the platform between the legs, eq. (16); by default it has an equation of its own.
        """
        values = self._defaults_filled(dict(locals()))  # every keyword by name: the defaults go by dimension
        bodies = LEG_LENGTH.bodies(
            self.output,
            self.n,
            *(values[key] for key in ("cylinder_masses", "cylinder_com", "cylinder_inertias")),
            *(values[key] for key in ("piston_masses", "piston_com", "piston_inertias")),
        )
        return self._described_dynamics(values, bodies)


class DescribedSliderRobot(DescribedRobot):
    """Slider-and-rod legs (PRR / the linear Delta's): the dynamic parameters of :class:`scpm.mechanisms.three_prr.ThreePRR`."""

    body_defaults: ClassVar[dict[int, dict[str, Any]]] = {
        # The 3-PRR's in the plane, the linear Delta's in space; its effector does not turn, so the
        # spatial pose's inertia is a uniform disc of its mass and radius (0.3 kg, 0.04 m).
        2: {"platform_mass": 2.0, "platform_inertia": 0.05, "slider_masses": 1.0, "rod_masses": 0.5, "rod_inertias": 0.01},
        3: {
            "platform_mass": 0.3,
            "platform_inertia": (1.2e-4, 1.2e-4, 2.4e-4),
            "slider_masses": 0.2,
            "rod_masses": 0.04,
            "rod_inertias": 2e-4,
        },
    }

    def dynamic_parameters(
        self,
        *,
        platform_mass=None,
        platform_inertia=None,
        platform_com=None,
        slider_masses=None,
        rod_masses=None,
        rod_inertias=None,
        gravity=None,
        distribute_output: bool = False,
    ) -> DynamicParameters:
        """Dynamic parameters; a value left None takes the default of this dimension (module docstring).

        Parameters
        ----------
        platform_mass, platform_inertia, platform_com
            As for :meth:`DescribedLengthRobot.dynamic_parameters`, with the defaults 2.0 kg and
            0.05 kg m^2 in the plane, 0.3 kg and (1.2e-4, 1.2e-4, 2.4e-4) kg m^2 in space.
        slider_masses : one or n floats
            Each slider with its joint, a point mass at B_i [kg] (1.0 in the plane, 0.2 in space).
        rod_masses, rod_inertias : one or n floats
            Each rod, uniform: mass [kg], centre of mass at mid-length, moment of inertia about it
            across the rod [kg m^2] (0.5 and 0.01 in the plane, 0.04 and 2e-4 in space).
        gravity : d floats
            [m/s^2] in the base frame: (0, 0) in the plane, (0, 0, -9.81) in space.
        distribute_output : bool
            Split the platform between the legs, eq. (16); by default it has an equation of its own.
        """
        values = self._defaults_filled(dict(locals()))  # every keyword by name: the defaults go by dimension
        bodies = SLIDER_ROD.bodies(self.output, self.legs, values["slider_masses"], values["rod_masses"], values["rod_inertias"])
        return self._described_dynamics(values, bodies)


class DescribedArmRobot(DescribedRobot):
    """Arm-and-rod legs (RR / R-(SS) / R-U-S): the dynamic parameters of the built-in robot of its output kind,
    the five-bar's (planar point), the 3-RRR's (planar pose), the Delta's (spatial point) or the HEXA's
    (spatial pose), under one set of keywords."""

    body_defaults: ClassVar[dict[Any, dict[str, Any]]] = {
        # By output kind, not by dimension; None: no elbow masses, the links' centres of mass at mid-length.
        "planar_point": {
            "platform_mass": 1.0,
            "elbow_masses": 0.01,
            "arm_masses": 0.0,
            "arm_com": None,
            "arm_inertias": 0.0,
            "rod_masses": 0.0,
            "rod_com": None,
            "rod_inertias": 0.0,
        },
        "planar_pose": {
            "platform_mass": 10.0,
            "platform_inertia": 10.0,
            "elbow_masses": None,
            "arm_masses": 10.0,
            "arm_com": None,
            "arm_inertias": 0.0,
            "rod_masses": 10.0,
            "rod_com": None,
            "rod_inertias": 0.0,
        },
        "spatial_point": {
            "platform_mass": 0.5,
            "elbow_masses": None,
            "arm_masses": 0.4,
            "arm_com": None,
            "arm_inertias": 0.004,
            "rod_masses": 0.2,
            "rod_com": None,
            "rod_inertias": 0.01,
        },
        "spatial_pose": {
            "platform_mass": 1.0,
            "platform_inertia": (0.004, 0.004, 0.007),
            "elbow_masses": None,
            "arm_masses": 0.3,
            "arm_com": None,
            "arm_inertias": 0.001,
            "rod_masses": 0.1,
            "rod_com": None,
            "rod_inertias": 0.0017,
        },
    }

    def _body_defaults(self) -> dict[str, Any]:
        return self.body_defaults[self.output_name]

    def dynamic_parameters(
        self,
        *,
        platform_mass=None,
        platform_inertia=None,
        platform_com=None,
        elbow_masses=None,
        arm_masses=None,
        arm_com=None,
        arm_inertias=None,
        rod_masses=None,
        rod_com=None,
        rod_inertias=None,
        gravity=None,
        distribute_output: bool = False,
    ) -> DynamicParameters:
        """Dynamic parameters; a value left None takes the default of the built-in robot of this output kind.

        Parameters
        ----------
        platform_mass : float
            The platform (a point output: the mass at the output point) and its load [kg]: 1.0
            (five-bar), 10.0 (3-RRR), 0.5 (Delta), 1.0 (HEXA).
        platform_inertia : float or three floats
            About its centre of mass [kg m^2]: one number in the plane (10.0), the principal moments
            along the platform axes in space ((0.004, 0.004, 0.007)); none for a point output.
        platform_com : d floats, optional
            Its centre of mass in the platform frame [m]; the origin by default; none for a point output.
        elbow_masses : one or n floats, optional
            A point mass at each elbow B_i [kg]: 0.01 on a planar point (the five-bar's), none elsewhere.
        arm_masses, arm_com, arm_inertias : one or n floats
            Each arm: mass [kg], centre of mass this far from the hinge A_i along the arm [m]
            (mid-length by default), moment of inertia about it across the arm [kg m^2]: 0 and 0
            (five-bar), 10.0 and 0 (3-RRR), 0.4 and 0.004 (Delta), 0.3 and 0.001 (HEXA).
        rod_masses, rod_com, rod_inertias : one or n floats
            Each rod, its centre of mass this far from the elbow B_i [m] (mid-length by default): 0 and
            0 (five-bar), 10.0 and 0 (3-RRR), 0.2 and 0.01 (Delta), 0.1 and 0.0017 (HEXA).
        gravity : d floats
            [m/s^2] in the base frame: (0, 0) in the plane, (0, 0, -9.81) in space.
        distribute_output : bool
            Split the platform between the legs, eq. (16): by default on a planar point (the
            five-bar's); elsewhere it has an equation of its own by default.
        """
        values = self._defaults_filled(dict(locals()))  # every keyword by name: the defaults go by output kind
        arm, rod = np.asarray(self.legs.arm), np.asarray(self.legs.rod)
        bodies = ARM_ROD.bodies(
            self.output,
            self.legs,
            elbow_masses=values["elbow_masses"],
            arm_masses=values["arm_masses"],
            arm_com=0.5 * arm if values["arm_com"] is None else values["arm_com"],
            arm_inertias=values["arm_inertias"],
            rod_masses=values["rod_masses"],
            rod_com=0.5 * rod if values["rod_com"] is None else values["rod_com"],
            rod_inertias=values["rod_inertias"],
        )
        return self._described_dynamics(values, bodies)


class DescribedPlanarPointArmRobot(DescribedArmRobot):
    """Arm-and-rod legs on a planar point, a five-bar: the output point's mass split between the legs by
    default (eq. (16)), as :meth:`scpm.mechanisms.FiveBar.dynamic_parameters` does."""

    # The same keywords with another default: dynamics_from_table reads them off the signature.
    dynamic_parameters = functools.partialmethod(DescribedArmRobot.dynamic_parameters, distribute_output=True)


@dataclasses.dataclass(frozen=True, kw_only=True)
class LengthLeg(LegDescription):
    """A leg of actuated length (RPR in the plane, UPS in space; :mod:`scpm.mechanisms.legs.length`).

    Attributes
    ----------
    base, platform : sequence of float, shape (d,)
        A_i and c_i [m]: the leg joins them, its length rho_i = |P_i - A_i| the actuated coordinate.
    stroke : pair of float, optional
        [rho_min, rho_max] [m], 0 <= rho_min < rho_max, which ``reach_margin`` reports; none by default.
    """

    stroke: Sequence[float] | None = None

    leg: ClassVar[Any] = LEG_LENGTH
    robot: ClassVar[type[DescribedRobot]] = DescribedLengthRobot

    @classmethod
    def build(cls, output_name: str, legs: Sequence[Any], base: np.ndarray, plate: np.ndarray, x_ref: np.ndarray) -> Any:
        output = OUTPUTS[output_name]
        stroke = np.array([_stroke(leg_field(i, "stroke"), leg.stroke) for i, leg in enumerate(legs)])
        if output.rotates:
            check_attachments(output, base, plate, x_ref)
        else:
            _check_spheres(output, base, plate, x_ref)
        return LEG_LENGTH.build(output, base, plate, x_ref, stroke)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SliderLeg(LegDescription):
    """An actuated slider and a rod of fixed length (PRR in the plane, the linear Delta's leg in space;
    :mod:`scpm.mechanisms.legs.slider`).

    Attributes
    ----------
    base : sequence of float, shape (d,)
        A_i, the slider's origin (rho_i = 0) [m].
    axis : sequence of float, shape (d,)
        u_i, its direction, non-zero (normalised here); rho_i is the position along it [m].
    platform : sequence of float, shape (d,)
        c_i [m]; the rod joins the slider's joint B_i = A_i + rho_i u_i to P_i.
    rod : float
        m_i, the rod length [m], > 0.
    stroke : pair of float, optional
        [rho_min, rho_max] [m], rho_min < rho_max, the slider's travel along u_i from A_i, which
        ``reach_margin`` reports (:mod:`scpm.mechanisms.legs.slider`); none by default.
    """

    axis: Sequence[float]
    rod: float
    stroke: Sequence[float] | None = None

    leg: ClassVar[Any] = SLIDER_ROD
    robot: ClassVar[type[DescribedRobot]] = DescribedSliderRobot

    @classmethod
    def build(cls, output_name: str, legs: Sequence[Any], base: np.ndarray, plate: np.ndarray, x_ref: np.ndarray) -> Any:
        output = OUTPUTS[output_name]
        axes = []
        for i, leg in enumerate(legs):
            axis = check_point(leg_field(i, "axis"), leg.axis, output_name)
            if np.linalg.norm(axis) <= 1e-12:
                raise ArgumentError(
                    f"{leg_field(i, 'axis')}: a zero direction: the slider would not move, so its position would not enter the leg's closure"
                )
            axes.append(axis)
        rods = [_length(leg_field(i, "rod"), leg.rod, _SLIDER_ROD) for i, leg in enumerate(legs)]
        stroke = np.concatenate([_slider_stroke(leg_field(i, "stroke"), leg.stroke) for i, leg in enumerate(legs)])
        return SLIDER_ROD.build(output, base, np.array(axes), plate, np.array(rods), x_ref, stroke)


@dataclasses.dataclass(frozen=True, kw_only=True)
class ArmLeg(LegDescription):
    """An actuated revolute arm and a rod of fixed length (RR in the plane, the five-bar's and the 3-RRR's leg;
    R-(SS) / R-U-S in space, the Delta's and the HEXA's; :mod:`scpm.mechanisms.legs.arm`).

    Attributes
    ----------
    base : sequence of float, shape (d,)
        A_i, the arm's hinge [m].
    platform : sequence of float, shape (d,)
        c_i [m]; the rod joins the arm's tip B_i to P_i.
    arm : float
        l_i, the arm length [m], > 0.
    rod : float
        m_i, the rod length [m], > 0.
    axis : sequence of float, shape (3,); space only
        u_i, the hinge axis, non-zero (normalised here): theta_i turns the arm about it. In the
        plane the arm turns about the plane's normal, and the leg takes no axis.
    outward : sequence of float, shape (d,), optional
        w_i, the arm's direction at theta_i = 0, non-zero (normalised here), in space perpendicular
        to u_i. By default the base x axis in the plane (theta_i from +x counter-clockwise, the
        five-bar's and the 3-RRR's), the horizontal u_i x e_z in space (for a horizontal u_i,
        theta_i is the arm's angle below the horizontal, the Delta's and the HEXA's); a vertical
        u_i needs it given.
    """

    arm: float
    rod: float
    axis: Sequence[float] | None = None
    outward: Sequence[float] | None = None

    leg: ClassVar[Any] = ARM_ROD
    robot: ClassVar[type[DescribedRobot]] = DescribedArmRobot

    @classmethod
    def robot_for(cls, output_name: str) -> type[DescribedRobot]:
        """On a planar point the five-bar's default ``distribute_output``, elsewhere ``robot``."""
        return DescribedPlanarPointArmRobot if output_name == "planar_point" else cls.robot

    @classmethod
    def default_reference(cls, output_name: str, legs: Sequence[Any], base: np.ndarray, plate: np.ndarray) -> np.ndarray:
        """A spatial pose hangs below its arms: R = I, the origin the mean rod length below the base centroid
        (the HEXA's reference: 0.45 m below its base, the length of its rods); otherwise the module docstring's.
        """
        if output_name != "spatial_pose":
            return reference_x(output_name, base, plate)
        rods = [_length(leg_field(i, "rod"), leg.rod, _ARM_ROD) for i, leg in enumerate(legs)]
        return np.concatenate([np.mean(base, axis=0) - [0.0, 0.0, float(np.mean(rods))], np.eye(3).ravel()])

    @classmethod
    def build(cls, output_name: str, legs: Sequence[Any], base: np.ndarray, plate: np.ndarray, x_ref: np.ndarray) -> Any:
        output = OUTPUTS[output_name]
        axes = np.array([_hinge_axis(i, leg.axis, output_name) for i, leg in enumerate(legs)])
        outward = np.array([_arm_zero(i, leg.outward, axes[i], output_name) for i, leg in enumerate(legs)])
        arms = np.array([_length(leg_field(i, "arm"), leg.arm, _ARM) for i, leg in enumerate(legs)])
        rods = np.array([_length(leg_field(i, "rod"), leg.rod, _ARM_ROD) for i, leg in enumerate(legs)])
        spatial_axes = axes if output.dim == 3 else None
        _check_distinct_arms(output, base, spatial_axes, outward, plate, arms, rods)
        try:
            return ARM_ROD.build(output, base, outward, plate, arms, rods, x_ref, axes=spatial_axes)
        except ValueError as exc:
            if str(exc).startswith("m: "):  # out of reach at x_ref: a default pose may not suit the robot
                raise ArgumentError(f"{exc}; reference_pose sets another") from None
            raise


LEG_TYPES: dict[str, type[LegDescription]] = {"length": LengthLeg, "slider": SliderLeg, "arm": ArmLeg}
"""Leg types by the name a description gives them (a ``[[mechanism.leg]]`` table's ``type``)."""


def _stroke(field: str, value) -> np.ndarray:
    """[rho_min, rho_max] [m] of one leg, [0, inf] for None; ArgumentError naming ``field``."""
    if value is None:
        return np.array([0.0, np.inf])
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or np.any(np.isnan(arr)) or not np.isfinite(arr[0]) or not (0.0 <= arr[0] < arr[1]):
        raise ArgumentError(
            f"{field}: expected [rho_min, rho_max] with 0 <= rho_min < rho_max [m], got {np.asarray(value).tolist()}"
        )
    return arr


def _slider_stroke(field: str, value) -> np.ndarray:
    """[[rho_min, rho_max]] [m] of one slider, shape (1, 2), [-inf, inf] for None (either end may be negative
    or infinite: a position along the axis); ArgumentError naming ``field``."""
    if value is None:
        return check_slider_stroke(None, 1)
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2,) or np.any(np.isnan(arr)) or not arr[0] < arr[1]:
        raise ArgumentError(f"{field}: expected [rho_min, rho_max] with rho_min < rho_max [m], got {np.asarray(value).tolist()}")
    return arr[None, :]


def _hinge_axis(i: int, value, output_name: str) -> np.ndarray:
    """Leg i's unit hinge axis u_i, shape (3,) (e_z in the plane, where a leg gives none); ArgumentError naming the field."""
    field = leg_field(i, "axis")
    if OUTPUTS[output_name].dim == 2:
        if value is not None:
            raise ArgumentError(f"{field}: a planar arm turns about the plane's normal, so it takes no axis")
        return np.array([0.0, 0.0, 1.0])
    if value is None:
        raise ArgumentError(f"{field}: missing key (an arm leg of a {output_name} robot needs its hinge axis)")
    axis = check_point(field, value, output_name)
    if np.linalg.norm(axis) <= 1e-12:
        raise ArgumentError(f"{field}: a zero direction: the arm would have no hinge axis to turn about")
    return axis / np.linalg.norm(axis)


def _arm_zero(i: int, value, axis: np.ndarray, output_name: str) -> np.ndarray:
    """Leg i's w_i, the unit arm direction at theta_i = 0, shape (d,), :class:`ArmLeg`'s default for None;
    ArgumentError naming the field."""
    field = leg_field(i, "outward")
    dim = OUTPUTS[output_name].dim
    if value is None:
        if dim == 2:
            return np.array([1.0, 0.0])
        horizontal = np.cross(axis, [0.0, 0.0, 1.0])
        if np.linalg.norm(horizontal) <= 1e-9:
            raise ArgumentError(
                f"{field}: missing key (the hinge axis {leg_field(i, 'axis')} is vertical, so the default, "
                "the horizontal u x e_z, does not exist)"
            )
        return horizontal / np.linalg.norm(horizontal)
    w = check_point(field, value, output_name)
    if np.linalg.norm(w) <= 1e-12:
        raise ArgumentError(f"{field}: a zero direction: the arm's angle would have no zero")
    w = w / np.linalg.norm(w)
    if dim == 3 and abs(w @ axis) > 1e-9:
        angle = np.degrees(np.arccos(np.clip(w @ axis, -1.0, 1.0)))
        raise ArgumentError(
            f"{field}: must be perpendicular to the hinge axis {leg_field(i, 'axis')} (the arm turns across it), "
            f"got {angle:.6g} degrees from it"
        )
    return w


def _check_distinct_arms(output, base, axes, outward, plate, arms, rods, *, tol: float = 1e-9) -> None:
    """Descriptions no arm-and-rod robot can move: one constraint twice, or (a turning platform) every rod
    ending at one platform point. ``axes`` None in the plane."""
    n = len(base)
    scale = max(np.ptp(base, axis=0).max(), np.ptp(plate, axis=0).max(), arms.max(), rods.max(), 1.0)
    if output.rotates and np.ptp(plate, axis=0).max() <= tol * scale:
        raise ArgumentError(f"platform_points: all {n} points coincide, so no rod can turn the platform")
    # A leg keeps P_i within its rod of its arm's tip; a point output only sees where A_i - c_i lies.
    origins = base if output.rotates else base - plate
    frames = outward if axes is None else np.concatenate([axes, outward], axis=1)
    for i in range(n):
        for j in range(i + 1, n):
            if (
                np.abs(origins[i] - origins[j]).max() <= tol * scale
                and np.abs(frames[i] - frames[j]).max() <= tol
                and abs(arms[i] - arms[j]) <= tol * scale
                and abs(rods[i] - rods[j]) <= tol * scale
                and (not output.rotates or np.abs(plate[i] - plate[j]).max() <= tol * scale)
            ):
                raise ArgumentError(
                    f"base_points: legs {i + 1} and {j + 1} are the same arm, rod and platform point (one constraint twice)"
                )


def _check_spheres(output, base: np.ndarray, plate: np.ndarray, x_ref: np.ndarray, *, tol: float = 1e-9) -> None:
    """Length legs on a point output: leg i keeps p on the sphere of radius rho_i about A_i - c_i, so two legs
    with one centre are one constraint twice; and no leg of zero length at the reference pose."""
    centres = base - plate
    scale = max(np.ptp(centres, axis=0).max(), 1.0)
    for i in range(len(base)):
        for j in range(i + 1, len(base)):
            if np.abs(centres[i] - centres[j]).max() <= tol * scale:
                raise ArgumentError(
                    f"leg.platform: legs {i + 1} and {j + 1} have one centre A - c, so they constrain the point alike"
                )
    lengths = np.linalg.norm(output.numpy_points(x_ref, plate) - base, axis=1)
    if np.any(lengths <= tol * scale):
        leg = int(np.argmax(lengths <= tol * scale)) + 1
        raise ArgumentError(f"leg.platform: leg {leg} has zero length at the reference pose x = {x_ref.round(6).tolist()}")


def reference_x(output_name: str, base: np.ndarray, plate: np.ndarray, given=None) -> np.ndarray:
    """x_ref, the pose where every passive joint reads zero (module docstring), shape (3,), (2,), (3,) or (12,).

    ``given``: the pose as numbers, (x, y, phi) [m, m, rad], a point [m], or for a spatial pose
    [p (3) [m], rotation vector (3) [rad]] (as a ``pose_line`` path's point and rotation).
    """
    output = OUTPUTS[output_name]
    sizes = {"planar_point": 2, "planar_pose": 3, "spatial_point": 3, "spatial_pose": 6}
    if given is None:
        if not output.rotates:
            return np.mean(base - plate, axis=0)
        if output.dim == 2:
            return np.array([*np.mean(base, axis=0), 0.0])
        return np.concatenate([np.mean(base, axis=0) + [0.0, 0.0, REFERENCE_HEIGHT], np.eye(3).ravel()])
    arr = np.asarray(given, dtype=float)
    if arr.shape != (sizes[output_name],) or not np.all(np.isfinite(arr)):
        what = "[p, rotation vector]" if output_name == "spatial_pose" else "coordinates"
        raise ArgumentError(
            f"reference_pose: expected {sizes[output_name]} finite numbers ({what}) for a {output_name} robot, got {np.asarray(given).tolist()}"
        )
    if output_name == "spatial_pose":
        return np.asarray(pose_vector(jnp.asarray(arr[:3]), exp_so3(jnp.asarray(arr[3:]))))
    return arr


@functools.cache
def robot_class(output_name: str, type_name: str) -> type[DescribedRobot]:
    """The robot class of one output kind and leg type (names in ``OUTPUTS``, ``LEG_TYPES``), e.g.
    ``DescribedPlanarPoseLength``: one class per pair, so that the robots of one pair share their
    compiled programs, which the class's name keys (:mod:`scpm._cache`)."""
    output, leg_type = OUTPUTS[output_name], LEG_TYPES[type_name]
    k = leg_type.leg.joints(output)
    name = "Described" + "".join(part.title() for part in f"{output_name}_{type_name}".split("_"))
    namespace = {
        "__module__": __name__,
        "__qualname__": name,
        "__doc__": f"A {output_name} robot of {output.n} {type_name} legs, built by :func:`describe`.",
        "output": output,
        "leg": leg_type.leg,
        "output_name": output_name,
        "n": output.n,
        "k": k,
        "n_p": output.n * (k - 1),
    }
    return pytree_dataclass(type(name, (leg_type.robot_for(output_name),), namespace))


def describe(output: str, legs: Sequence[LegDescription], *, reference_pose=None) -> DescribedRobot:
    """A robot from its output kind and its legs.

    Parameters
    ----------
    output : str
        ``"planar_point"`` (x, y) [m], ``"planar_pose"`` (x, y, phi) [m, m, rad],
        ``"spatial_point"`` (x, y, z) [m] or ``"spatial_pose"`` [p, R] (12,).
    legs : sequence of LegDescription
        One per output degree of freedom (2, 3, 3 or 6), all of one type (:data:`LEG_TYPES`),
        each point of the output's dimension (2 or 3) [m].
    reference_pose : array_like, optional
        Where the passive joints read zero (see :func:`reference_x`); the module
        docstring's default otherwise.

    Raises
    ------
    ArgumentError
        A message that starts with the field (module docstring).
    """
    if output not in OUTPUTS:
        raise ArgumentError(f"output: unknown output {output!r} (known: {', '.join(OUTPUTS)})")
    kind = OUTPUTS[output]
    legs = list(legs)
    if len(legs) != kind.n:
        raise ArgumentError(f"leg: a {output} robot has {kind.n} legs (one per degree of freedom of its output), got {len(legs)}")
    type_names = {cls: name for name, cls in LEG_TYPES.items()}
    for i, leg in enumerate(legs):
        if type(leg) not in type_names:
            raise ArgumentError(
                f"leg[{i + 1}]: expected a leg description ({', '.join(cls.__name__ for cls in LEG_TYPES.values())}), got {leg!r}"
            )
        if type(leg) is not type(legs[0]):
            raise ArgumentError(
                f"leg[{i + 1}]: a {type(leg).__name__}, but leg[1] is a {type(legs[0]).__name__}: all legs of one robot are of one type"
            )
    leg_type = type(legs[0])
    base = np.array([check_point(leg_field(i, "base"), leg.base, output) for i, leg in enumerate(legs)])
    plate = np.array([check_point(leg_field(i, "platform"), leg.platform, output) for i, leg in enumerate(legs)])
    try:
        if reference_pose is None:
            x_ref = leg_type.default_reference(output, legs, base, plate)
        else:
            x_ref = reference_x(output, base, plate, reference_pose)
        arrays = leg_type.build(output, legs, base, plate, x_ref)
    except ValueError as exc:
        field, _, reason = str(exc).partition(": ")
        if field in _FIELDS:  # the leg builder's robot-level field, for what two legs (or all) do together
            raise ArgumentError(f"{_FIELDS[field]}: {reason}") from None
        raise
    return robot_class(output, type_names[leg_type])(legs=arrays)


__all__ = [
    "LEG_TYPES",
    "OUTPUTS",
    "ArmLeg",
    "DescribedArmRobot",
    "DescribedLengthRobot",
    "DescribedRobot",
    "DescribedSliderRobot",
    "LegDescription",
    "LengthLeg",
    "SliderLeg",
    "check_point",
    "describe",
    "leg_field",
    "reference_x",
    "robot_class",
]
