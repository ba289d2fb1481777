"""The leg-length leg (RPR in the plane, UPS in space): a prismatic actuator between two passive joints.

Leg i joins the base attachment A_i to the platform attachment P_i(x) = the platform
point c_i (platform frame) at pose x. Its actuated coordinate is the leg length
rho_i [m] (effort: a force along the leg [N], positive pushing the platform away from
A_i), so the closure is

    f_i = |P_i(x) - A_i|^2 - rho_i^2   [m^2],

which depends on rho_i alone (D_theta f = diag(-2 rho_i)); one inverse-kinematics branch,
rho_i = |P_i - A_i| (``working_mode`` is +1).

Joints, physical order from the base: the direction joint at A_i (a revolute in the plane,
a universal joint in space; :mod:`scpm.mechanisms.legs.outputs`), the prismatic joint,
the platform joint at P_i (a revolute, or a spherical joint as three revolutes).
phi_i = [rho_i, direction angles, platform angles]: k = 3 (RPR) or 6 (UPS).

Links (``link_frames``), base to tip, with x axes along the leg: the direction joint's
links at A_i (planar: the cylinder; spatial: the universal joint's cross, then the
cylinder), the piston, at P_i = A_i + rho_i e_i (its origin slides with rho_i: the joint
enters as a translation along the leg axis e_i, the cylinder's x axis), then the platform
joint's links at P_i, the last one the platform itself on the closure. The cylinder's
body sits a distance along e_i from A_i, the piston's a distance back from P_i.

Sub-chain closure (11), shape (k,): [f_i, the components of P_i - A_i across the cylinder
axis (direction_residual), the mismatch of the chain's last link and the platform
(orientation_residual)]. f_i has no passive joint; J_pp is block triangular, its blocks
regular for rho_i > 0 away from the universal joint's lock (leg along E_i's y axis) and the
spherical joint's (|s_2| = 90 degrees): planar J_pp = [[-rho_i, 0], [1, 1]].
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import Array

from scpm._arrays import device_array
from scpm._pytree import pytree_dataclass
from scpm.errors import ArgumentError
from scpm.mechanisms.base import slender_inertia
from scpm.mechanisms.inertia import ChainBodies, check_masses


@pytree_dataclass
class LengthLegs:
    """Per-leg arrays of leg-length legs, row i = leg i (the axis ``jax.vmap`` maps over).

    Attributes
    ----------
    base : Array, shape (n, d)
        A_i in the base frame [m].
    plate : Array, shape (n, d)
        c_i in the platform frame [m].
    frame : Array, shape (n,) planar [rad] or (n, 3, 3)
        E_i, the fixed frame of the direction joint, x axis along the leg at the reference pose.
    offset : Array, shape (n,) planar [rad] or (n, 3, 3)
        S_i of the platform joint (its angles are zero at the reference pose).
    stroke : Array, shape (n, 2)
        [rho_min, rho_max] [m]; [0, inf] without limits.
    """

    base: Array
    plate: Array
    frame: Array
    offset: Array
    stroke: Array


def check_stroke(stroke, n: int) -> np.ndarray:
    """(n, 2) stroke limits from None, one pair or one pair per leg [m]; ArgumentError naming ``stroke``."""
    if stroke is None:
        return np.tile([0.0, np.inf], (n, 1))
    arr = np.asarray(stroke, dtype=float)
    if arr.shape == (2,):
        arr = np.tile(arr, (n, 1))
    elif arr.shape == (2 * n,):
        arr = arr.reshape(n, 2)
    if arr.shape != (n, 2):
        raise ArgumentError(
            f"stroke: expected [rho_min, rho_max] or one such pair per leg ({n}, 2), got shape {np.shape(stroke)}"
        )
    if np.any(np.isnan(arr)) or not np.all(np.isfinite(arr[:, 0])):
        raise ArgumentError(f"stroke: rho_min must be finite and no limit NaN, got {arr.tolist()}")
    if not (np.all(arr[:, 0] >= 0.0) and np.all(arr[:, 1] > arr[:, 0])):
        raise ArgumentError(f"stroke: expected 0 <= rho_min < rho_max per leg [m], got {arr.tolist()}")
    return arr


def per_leg(value, n: int):
    """One number (or a one-element list) for every leg, else the values as given."""
    arr = np.asarray(value, dtype=float)
    return np.full(n, arr.ravel()[0]) if arr.size == 1 else arr


class PrismaticLeg:
    """What every leg type with one prismatic actuator and angular passive joints shares:
    the actuator's unit, the passive joints' units and the joint count
    (the actuator, the direction joint, the platform joint)."""

    actuator_unit = "m"

    def passive_units(self, output) -> tuple[str, ...]:
        """Units of one leg's passive coordinates [direction angles, platform angles]: all rad."""
        return ("rad",) * (output.direction_dof + output.platform_dof)

    def joints(self, output) -> int:
        """k: the actuated joint, the direction joint and the platform joint."""
        return 1 + output.direction_dof + output.platform_dof


class LegLength(PrismaticLeg):
    """The leg-length leg type; static (a class variable of the robot), per-leg values in :class:`LengthLegs`.

    Every method takes the output kind and one leg's arrays (no leading axis); the robot
    maps them over its legs with ``jax.vmap``.
    """

    def body_links(self, output) -> tuple[int, int]:
        """Links carrying the cylinder and the piston."""
        return output.direction_dof - 1, output.direction_dof

    # -- closure and inverse kinematics (one leg) -----------------------------------------
    def closure(self, output, leg: LengthLegs, point: Array, theta: Array) -> Array:
        return jnp.sum((point - leg.base) ** 2) - theta**2

    def inverse_kinematics(self, output, leg: LengthLegs, point: Array, working_mode: Array) -> Array:
        return jnp.sqrt(jnp.sum((point - leg.base) ** 2))

    def reach_margin(self, output, leg: LengthLegs, point: Array) -> Array:
        """min(rho - rho_min, rho_max - rho) [m]: >= 0 inside the stroke (rho >= 0 without limits)."""
        rho = jnp.sqrt(jnp.sum((point - leg.base) ** 2))
        return jnp.minimum(rho - leg.stroke[0], leg.stroke[1] - rho)

    def working_mode(self, output, leg: LengthLegs, point: Array, theta: Array) -> Array:
        return jnp.ones((), dtype=int)

    def passive_joints(self, output, leg: LengthLegs, point: Array, rotation: Array, theta: Array) -> Array:
        """[direction angles, platform angles], shape (k - 1,) [rad], from the geometry."""
        direction = output.direction_angles(leg.frame, point - leg.base)
        cylinder = output.direction_rotations(leg.frame, direction)[-1]
        return jnp.concatenate([direction, output.platform_angles(cylinder, rotation, leg.offset)])

    # -- the serial chain (one leg) ---------------------------------------------------------
    def _split(self, output, phi: Array) -> tuple[Array, Array, Array]:
        return phi[0], phi[1 : 1 + output.direction_dof], phi[1 + output.direction_dof :]

    def link_frames(self, output, leg: LengthLegs, phi: Array) -> tuple[Array, Array]:
        """Origins (k, d) [m] and rotations, (k,) or (k, 3, 3): direction links at A_i, the piston and
        the platform joint's links at P_i (see the module docstring)."""
        rho, direction, platform = self._split(output, phi)
        links = output.direction_rotations(leg.frame, direction)
        cylinder = links[-1]
        tip = leg.base + rho * output.axis(cylinder)
        rotations = links + [cylinder] + output.platform_rotations(cylinder, platform, leg.offset)
        origins = [leg.base] * len(links) + [tip] * (1 + output.platform_dof)
        return jnp.stack(origins), jnp.stack(rotations)

    def chain_closure(self, output, leg: LengthLegs, point: Array, rotation: Array, phi: Array) -> Array:
        """(11) for one leg, shape (k,): [f_i, direction residual, orientation residual]."""
        rho, direction, platform = self._split(output, phi)
        d = point - leg.base
        cylinder = output.direction_rotations(leg.frame, direction)[-1]
        last = output.platform_rotations(cylinder, platform, leg.offset)[-1]
        return jnp.concatenate(
            [(jnp.sum(d**2) - rho**2)[None], output.direction_residual(cylinder, d), output.orientation_residual(last, rotation)]
        )

    def chain_tip(self, output, leg: LengthLegs, phi: Array) -> tuple[Array, Array]:
        """(P_i, platform rotation) through the chain's forward kinematics."""
        origins, rotations = self.link_frames(output, leg, phi)
        return origins[-1], rotations[-1]

    # -- building (NumPy, at create) --------------------------------------------------------
    def validate(self, output, legs: LengthLegs) -> None:
        """The per-leg values beyond the attachments; ArgumentError naming the field."""
        check_stroke(np.asarray(legs.stroke), len(np.asarray(legs.base)))

    def build(self, output, base: np.ndarray, plate: np.ndarray, x_ref: np.ndarray, stroke) -> LengthLegs:
        """Leg arrays with the passive joints' frames fixed at the reference pose x_ref."""
        directions = output.numpy_points(x_ref, plate) - base
        frame, offset = output.reference_frames(x_ref, directions)
        return LengthLegs(
            base=device_array(base),
            plate=device_array(plate),
            frame=device_array(frame),
            offset=device_array(offset),
            stroke=device_array(check_stroke(stroke, len(base))),
        )

    def reach_box(self, output, legs: LengthLegs) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi), each (n, d) [m]: the axis-aligned box A_i -+ rho_max around each leg's reach, which holds
        every position of its platform attachment P_i; -+inf without a stroke limit; NumPy."""
        base, longest = np.asarray(legs.base), np.asarray(legs.stroke)[:, 1]
        return base - longest[:, None], base + longest[:, None]

    def polylines(self, output, legs: LengthLegs, points: np.ndarray, theta_a: np.ndarray) -> list[np.ndarray]:
        """Per leg [A_i, A_i + rho_i e_i] (= P_i on the closure), each (2, d) [m]; NumPy."""
        base = np.asarray(legs.base)
        d = points - base
        unit = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
        return [np.stack([base[i], base[i] + theta_a[i] * unit[i]]) for i in range(len(base))]

    def bodies(
        self, output, n: int, cylinder_masses, cylinder_com, cylinder_inertias, piston_masses, piston_com, piston_inertias
    ) -> ChainBodies:
        """Cylinder and piston of every leg: masses [kg], centre-of-mass distances [m] (the cylinder's from
        A_i along the leg, the piston's from P_i back along it), moments of inertia about the centre of
        mass across the leg [kg m^2] (slender: none about the leg's own axis)."""
        values = {}
        for name, value in (
            ("cylinder_masses", cylinder_masses),
            ("cylinder_com", cylinder_com),
            ("cylinder_inertias", cylinder_inertias),
            ("piston_masses", piston_masses),
            ("piston_com", piston_com),
            ("piston_inertias", piston_inertias),
        ):
            values[name] = check_masses(name, per_leg(value, n), n)
        zero = np.zeros((n, output.dim - 1))
        offset = np.stack(
            [np.column_stack([values["cylinder_com"], zero]), np.column_stack([-values["piston_com"], zero])], axis=1
        )
        inertia = np.stack([values["cylinder_inertias"], values["piston_inertias"]], axis=1)
        return ChainBodies(
            mass=device_array(np.stack([values["cylinder_masses"], values["piston_masses"]], axis=1)),
            offset=device_array(offset),
            inertia=device_array(inertia if output.dim == 2 else slender_inertia(inertia)),
            link=self.body_links(output),
        )


LEG_LENGTH = LegLength()

__all__ = ["LEG_LENGTH", "LegLength", "LengthLegs", "check_stroke", "per_leg"]
