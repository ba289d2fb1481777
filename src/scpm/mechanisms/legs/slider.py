"""The slider-and-rod leg (PRR in the plane, the linear Delta's leg in space): an actuated slider and a rigid rod.

Leg i has an actuated prismatic slider moving along the fixed unit axis u_i from the base
point A_i, and a rigid rod of fixed length m_i from the slider's joint
B_i = A_i + rho_i u_i to the platform attachment P_i(x). Its actuated coordinate is the
slider position rho_i [m] (effort: a force along u_i [N], positive pushing the slider
towards +u_i), and the closure is

    f_i = |P_i(x) - B_i(rho_i)|^2 - m_i^2   [m^2],

which depends on rho_i alone: D_theta f = diag(-2 (P_i - B_i) . u_i).

Inverse kinematics in closed form: with a_i = (P_i - A_i) . u_i, the position of the foot
of P_i's perpendicular on the axis, and e_i = (P_i - A_i) - a_i u_i, the part across it,

    rho_i = a_i + w_i sqrt(m_i^2 - |e_i|^2),

working mode w_i = +1: the slider beyond the foot, towards +u_i, so that the rod leans
back from B_i against u_i ((B_i - P_i) . u_i > 0; a linear Delta's carriage above the
effector when u_i points up); w_i = -1: the slider short of the foot. ``working_mode``
is the sign of (B_i - P_i) . u_i (+1 where it is zero).

``reach_margin`` (dimensionless) is >= 0 exactly where a slider position within the stroke
rho_i in [rho_min, rho_max] reaches P_i, i.e. where one of the two branches lies in it:
|P_i - B_i(rho)|^2 = |e_i|^2 + (a_i - rho)^2 is convex in rho, so it takes the value m_i^2
on the stroke where its minimum there, d_i^2 (d_i: P_i's distance from the stroke's segment
of the axis), is at most m_i^2 and its maximum, D_i^2 at the farther end, at least:

    reach_margin_i = min(1 - d_i^2 / m_i^2, D_i^2 / m_i^2 - 1).

Without a stroke ([-inf, inf]) it is 1 - |e_i|^2 / m_i^2: 1 with P_i on the axis, 0 where
the rod stands perpendicular to the axis, the leg's IK singularity (D_rho f = 0) and the
boundary between the two branches. The stroke adds zeros where a branch reaches one of its
ends (as a leg length's margin is zero at its stroke's ends). The margin is a function of x
alone (the Mechanism protocol's), so it says that a branch lies within the stroke, not which
one: the working mode's may lie beyond it.

Joints, physical order from the base: the prismatic slider, the direction joint at B_i
(a revolute in the plane, a universal joint in space; :mod:`scpm.mechanisms.legs.outputs`),
mounted on the slider, which translates without turning, so its fixed frame E_i is
fixed in the base frame; the platform joint at P_i (a revolute, a spherical joint, or
none for a translating point: a linear Delta's parallelogram keeps the platform's
orientation and is one rod with the universal joint's two angles).
phi_i = [rho_i, direction angles, platform angles]: k = 3 (3-PRR), 3 (linear Delta),
6 (a 6-PUS on a spatial pose).

Links (``link_frames``), base to tip: the slider at B_i (fixed rotation F_i, x axis along
u_i; the joint enters as a translation of its origin), the direction joint's links at
B_i, the last of them the rod (x axis along B_i P_i), then the platform joint's links at
P_i = B_i + m_i (rod axis), the last one the platform itself on the closure.

Sub-chain closure (11), shape (k,): [f_i, the components of P_i - B_i across the rod
(direction_residual), the mismatch of the chain's last link and the platform
(orientation_residual; empty for a point)]. f_i has no passive joint; J_pp is block
triangular with blocks regular on the closure (|P_i - B_i| = m_i > 0) away from the
universal joint's lock (rod along E_i's y axis) and the spherical joint's
(|s_2| = 90 degrees): planar pose J_pp = [[-m_i, 0], [1, 1]].
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from jax import Array

from scpm._arrays import device_array
from scpm._pytree import pytree_dataclass
from scpm.errors import ArgumentError
from scpm.mechanisms.base import check_positive_lengths, slender_inertia
from scpm.mechanisms.inertia import ChainBodies, check_masses
from scpm.mechanisms.legs.length import PrismaticLeg, per_leg


@pytree_dataclass
class SliderLegs:
    """Per-leg arrays of slider-and-rod legs, row i = leg i (the axis ``jax.vmap`` maps over).

    Attributes
    ----------
    base : Array, shape (n, d)
        A_i, where rho_i = 0, in the base frame [m].
    axis : Array, shape (n, d)
        u_i, the unit slider direction.
    plate : Array, shape (n, d)
        c_i in the platform frame [m].
    rod : Array, shape (n,)
        m_i, the rod length [m].
    stroke : Array, shape (n, 2)
        [rho_min, rho_max] [m], the slider's travel along u_i from A_i; [-inf, inf] without limits.
    slider_frame : Array, shape (n,) planar [rad] or (n, 3, 3)
        F_i, the slider's constant rotation, x axis along u_i.
    frame : Array, shape (n,) planar [rad] or (n, 3, 3)
        E_i, the fixed frame of the direction joint, x axis along the rod at the reference pose.
    offset : Array, shape (n,) planar [rad] or (n, 3, 3)
        S_i of the platform joint (its angles are zero at the reference pose).
    """

    base: Array
    axis: Array
    plate: Array
    rod: Array
    stroke: Array
    slider_frame: Array
    frame: Array
    offset: Array


def check_axes(values, n: int, dim: int) -> np.ndarray:
    """n slider directions (n, dim) or flattened, normalised to unit length; ArgumentError naming ``axes``."""
    axes = np.asarray(values, dtype=float)
    if axes.shape == (n * dim,):
        axes = axes.reshape(n, dim)
    if axes.shape != (n, dim):
        raise ArgumentError(f"axes: expected {n} slider directions, shape ({n}, {dim}), got shape {np.shape(values)}")
    if not np.all(np.isfinite(axes)):
        raise ArgumentError(f"axes: components must be finite numbers, got {axes.tolist()}")
    norms = np.linalg.norm(axes, axis=1)
    if np.any(norms <= 1e-12):
        raise ArgumentError(f"axes: slider {int(np.argmax(norms <= 1e-12)) + 1}'s direction has zero length, got {axes.tolist()}")
    return axes / norms[:, None]


def check_slider_stroke(stroke, n: int) -> np.ndarray:
    """(n, 2) slider travel limits [rho_min, rho_max] [m] from None, one pair or one pair per leg;
    ArgumentError naming ``stroke``. rho is a position along the axis from A_i, so either limit may be
    negative or infinite ([-inf, inf] for None)."""
    if stroke is None:
        return np.tile([-np.inf, np.inf], (n, 1))
    arr = np.asarray(stroke, dtype=float)
    if arr.shape == (2,):
        arr = np.tile(arr, (n, 1))
    elif arr.shape == (2 * n,):
        arr = arr.reshape(n, 2)
    if arr.shape != (n, 2):
        raise ArgumentError(
            f"stroke: expected [rho_min, rho_max] or one such pair per leg ({n}, 2), got shape {np.shape(stroke)}"
        )
    if np.any(np.isnan(arr)) or not np.all(arr[:, 1] > arr[:, 0]):
        raise ArgumentError(f"stroke: expected rho_min < rho_max per slider [m], got {arr.tolist()}")
    return arr


def check_rods(values, n: int) -> np.ndarray:
    """n rod lengths from one number or n [m]; ArgumentError naming ``m``."""
    rods = per_leg(values, n)
    check_positive_lengths("m", rods, n)
    return np.asarray(rods, dtype=float)


def reference_slider(output, base: np.ndarray, axes: np.ndarray, plate: np.ndarray, rods: np.ndarray, x_ref: np.ndarray):
    """Slider positions rho_i (working mode +1) and rod vectors P_i - B_i at x_ref, (n,) [m] and (n, d) [m];
    ArgumentError naming ``m`` where a rod cannot reach its platform point there."""
    points = output.numpy_points(x_ref, plate)
    relative = points - base
    along = np.sum(relative * axes, axis=1)
    across = np.linalg.norm(relative - along[:, None] * axes, axis=1)
    short = across > rods
    if np.any(short):
        i = int(np.argmax(short))
        raise ArgumentError(
            f"m: leg {i + 1}'s rod ({rods[i]:.6g} m) cannot reach the reference pose x = {(np.round(x_ref, 6) + 0.0).tolist()}: "
            f"its platform point lies {across[i]:.6g} m from the slider's axis"
        )
    rho = along + np.sqrt(rods**2 - across**2)
    return rho, points - (base + rho[:, None] * axes)


def check_distinct_legs(
    output, base: np.ndarray, axes: np.ndarray, plate: np.ndarray, rods: np.ndarray, *, tol: float = 1e-9
) -> None:
    """Descriptions no slider-and-rod robot can move: one constraint twice, or (for a turning platform)
    every rod ending at one platform point."""
    scale = max(np.ptp(base, axis=0).max(), np.ptp(plate, axis=0).max(), rods.max(), 1.0)
    n = len(base)
    if output.rotates and np.ptp(plate, axis=0).max() <= tol * scale:
        raise ArgumentError(f"platform_points: all {n} points coincide, so no rod can turn the platform")
    # A leg constrains P_i = p + R c_i to the tube of radius m_i about its slider's line; a point
    # output only sees the line through A_i - c_i.
    origins = base if output.rotates else base - plate
    for i in range(n):
        for j in range(i + 1, n):
            relative = origins[j] - origins[i]
            same_line = (
                np.linalg.norm(axes[i] - (axes[i] @ axes[j]) * axes[j]) <= tol  # |sin| of their angle
                and np.linalg.norm(relative - (relative @ axes[i]) * axes[i]) <= tol * scale
            )
            same_plate = (not output.rotates) or np.abs(plate[i] - plate[j]).max() <= tol * scale
            if same_line and same_plate and abs(rods[i] - rods[j]) <= tol * scale:
                raise ArgumentError(
                    f"axes: legs {i + 1} and {j + 1} are the same slider, rod and platform point (one constraint twice)"
                )


class SliderRod(PrismaticLeg):
    """The slider-and-rod leg type; static (a class variable of the robot), per-leg values in :class:`SliderLegs`.

    Every method takes the output kind and one leg's arrays (no leading axis); the robot
    maps them over its legs with ``jax.vmap``. See the module docstring.
    """

    def body_links(self, output) -> tuple[int, int]:
        """Links carrying the slider and the rod."""
        return 0, output.direction_dof

    # -- closure and inverse kinematics (one leg) -----------------------------------------
    def slider_joint(self, leg: SliderLegs, theta: Array) -> Array:
        """B_i = A_i + rho_i u_i, shape (d,) [m]."""
        return leg.base + theta * leg.axis

    def _foot(self, leg: SliderLegs, point: Array) -> tuple[Array, Array]:
        """(a_i, |e_i|^2): P_i's position along the axis [m] and its squared distance from it [m^2]."""
        relative = point - leg.base
        along = relative @ leg.axis
        return along, jnp.sum((relative - along * leg.axis) ** 2)

    def closure(self, output, leg: SliderLegs, point: Array, theta: Array) -> Array:
        return jnp.sum((point - self.slider_joint(leg, theta)) ** 2) - leg.rod**2

    def inverse_kinematics(self, output, leg: SliderLegs, point: Array, working_mode: Array) -> Array:
        """rho_i = a_i + w_i sqrt(m_i^2 - |e_i|^2) [m]; out of reach the root is clipped to 0 (a meaningless value there)."""
        along, across = self._foot(leg, point)
        return along + jnp.sign(working_mode) * jnp.sqrt(jnp.maximum(leg.rod**2 - across, 0.0))

    def reach_margin(self, output, leg: SliderLegs, point: Array) -> Array:
        """min(1 - d_i^2 / m_i^2, D_i^2 / m_i^2 - 1), P_i's distances from the stroke's segment of the axis
        and from its farther end: >= 0 where the rod reaches P_i from a slider position within the stroke,
        1 - |e_i|^2 / m_i^2 without one, 0 at the leg's IK singularity (module docstring)."""
        along, across = self._foot(leg, point)
        beyond = along - jnp.clip(along, leg.stroke[0], leg.stroke[1])  # 0 within the stroke and without one
        farther = jnp.maximum((along - leg.stroke[0]) ** 2, (along - leg.stroke[1]) ** 2)  # inf without a stroke
        return jnp.minimum(1.0 - (across + beyond**2) / leg.rod**2, (across + farther) / leg.rod**2 - 1.0)

    def working_mode(self, output, leg: SliderLegs, point: Array, theta: Array) -> Array:
        """sign((B_i - P_i) . u_i) = sign(rho_i - a_i), +1 where zero."""
        return jnp.where(theta - self._foot(leg, point)[0] >= 0.0, 1, -1)

    def passive_joints(self, output, leg: SliderLegs, point: Array, rotation: Array, theta: Array) -> Array:
        """[direction angles, platform angles], shape (k - 1,) [rad], from the geometry."""
        direction = output.direction_angles(leg.frame, point - self.slider_joint(leg, theta))
        rod = output.direction_rotations(leg.frame, direction)[-1]
        return jnp.concatenate([direction, output.platform_angles(rod, rotation, leg.offset)])

    # -- the serial chain (one leg) ---------------------------------------------------------
    def _split(self, output, phi: Array) -> tuple[Array, Array, Array]:
        return phi[0], phi[1 : 1 + output.direction_dof], phi[1 + output.direction_dof :]

    def _chain(self, output, leg: SliderLegs, phi: Array):
        """(B_i, the direction joint's links, P_i through the chain, the platform joint's links)."""
        rho, direction, platform = self._split(output, phi)
        joint = self.slider_joint(leg, rho)
        links = output.direction_rotations(leg.frame, direction)
        tip = joint + leg.rod * output.axis(links[-1])
        return joint, links, tip, output.platform_rotations(links[-1], platform, leg.offset)

    def link_frames(self, output, leg: SliderLegs, phi: Array) -> tuple[Array, Array]:
        """Origins (k, d) [m] and rotations, (k,) or (k, 3, 3): the slider and the direction links at B_i,
        the platform joint's links at P_i (see the module docstring)."""
        joint, links, tip, platform = self._chain(output, leg, phi)
        rotations = [leg.slider_frame] + links + platform
        origins = [joint] * (1 + len(links)) + [tip] * len(platform)
        return jnp.stack(origins), jnp.stack(rotations)

    def chain_closure(self, output, leg: SliderLegs, point: Array, rotation: Array, phi: Array) -> Array:
        """(11) for one leg, shape (k,): [f_i, direction residual, orientation residual]."""
        joint, links, _, platform = self._chain(output, leg, phi)
        d = point - joint
        last = platform[-1] if platform else links[-1]
        return jnp.concatenate(
            [
                (jnp.sum(d**2) - leg.rod**2)[None],
                output.direction_residual(links[-1], d),
                output.orientation_residual(last, rotation),
            ]
        )

    def chain_tip(self, output, leg: SliderLegs, phi: Array) -> tuple[Array, Array]:
        """(P_i, the chain's last rotation) through the chain's forward kinematics: the platform's, or for a
        point output, which has no platform joint, the rod's (the output's ``pose`` ignores it)."""
        _, links, tip, platform = self._chain(output, leg, phi)
        return tip, (platform[-1] if platform else links[-1])

    # -- building (NumPy, at create) --------------------------------------------------------
    def validate(self, output, legs: SliderLegs) -> None:
        """The per-leg values beyond the attachments; ArgumentError naming the field."""
        n = len(np.asarray(legs.base))
        axes = np.asarray(legs.axis)
        check_axes(axes, n, output.dim)
        if not np.allclose(np.linalg.norm(axes, axis=1), 1.0, rtol=0, atol=1e-12):
            raise ArgumentError(f"axes: slider directions must be unit vectors, got {axes.tolist()}")
        check_rods(np.asarray(legs.rod), n)
        check_slider_stroke(np.asarray(legs.stroke), n)

    def build(self, output, base: np.ndarray, axes, plate: np.ndarray, rods, x_ref: np.ndarray, stroke=None) -> SliderLegs:
        """Leg arrays with the passive joints' frames fixed at the reference pose x_ref, the sliders in
        working mode +1 there; ``axes`` normalised; ``stroke`` as :func:`check_slider_stroke` takes it
        (none by default). ArgumentError naming the field for an impossible description."""
        n = len(base)
        unit = check_axes(axes, n, output.dim)
        rod = check_rods(rods, n)
        limits = check_slider_stroke(stroke, n)
        check_distinct_legs(output, base, unit, plate, rod)
        _, directions = reference_slider(output, base, unit, plate, rod, x_ref)
        frame, offset = output.reference_frames(x_ref, directions)
        return SliderLegs(
            base=device_array(base),
            axis=device_array(unit),
            plate=device_array(plate),
            rod=device_array(rod),
            stroke=device_array(limits),
            slider_frame=device_array(output.direction_frames(unit)),
            frame=device_array(frame),
            offset=device_array(offset),
        )

    def reach_box(self, output, legs: SliderLegs) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi), each (n, d) [m]: the axis-aligned box around each leg's reach, the slider's travel
        A_i + [rho_min, rho_max] u_i widened by the rod m_i, which holds every position of its platform
        attachment P_i; -+inf along the axis's components without a stroke limit; NumPy."""
        base, axis, rod = np.asarray(legs.base), np.asarray(legs.axis), np.asarray(legs.rod)
        stroke = np.asarray(legs.stroke)
        # rho u per stroke end; a component of u that is 0 moves nothing, also at an infinite end (0 inf = nan)
        ends = np.zeros((len(base), 2, base.shape[1]))
        np.multiply(stroke[:, :, None], axis[:, None, :], out=ends, where=axis[:, None, :] != 0.0)
        return base + ends.min(axis=1) - rod[:, None], base + ends.max(axis=1) + rod[:, None]

    def polylines(self, output, legs: SliderLegs, points: np.ndarray, theta_a: np.ndarray) -> list[np.ndarray]:
        """Per leg [A_i, B_i, B_i + m_i e] with e the unit vector towards P_i (= P_i on the closure): the
        slider's travel from its origin, then the rod; each (3, d) [m]; NumPy."""
        base, axis, rod = np.asarray(legs.base), np.asarray(legs.axis), np.asarray(legs.rod)
        joints = base + theta_a[:, None] * axis
        d = points - joints
        unit = d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
        return [np.stack([base[i], joints[i], joints[i] + rod[i] * unit[i]]) for i in range(len(base))]

    def bodies(self, output, legs: SliderLegs, slider_masses, rod_masses, rod_inertias) -> ChainBodies:
        """Slider and rod of every leg: the slider a point mass at B_i [kg] (it translates, so its inertia plays
        no role), the rod uniform, centre of mass at mid-length, with its mass [kg] and moment of inertia
        about the centre of mass across the rod [kg m^2] (slender: none about its own axis)."""
        n = len(np.asarray(legs.rod))
        values = {
            name: check_masses(name, per_leg(value, n), n)
            for name, value in (("slider_masses", slider_masses), ("rod_masses", rod_masses), ("rod_inertias", rod_inertias))
        }
        offset = np.zeros((n, 2, output.dim))
        offset[:, 1, 0] = 0.5 * np.asarray(legs.rod)
        inertia = np.stack([np.zeros(n), values["rod_inertias"]], axis=1)
        return ChainBodies(
            mass=device_array(np.stack([values["slider_masses"], values["rod_masses"]], axis=1)),
            offset=device_array(offset),
            inertia=device_array(inertia if output.dim == 2 else slender_inertia(inertia)),
            link=self.body_links(output),
        )


SLIDER_ROD = SliderRod()

__all__ = [
    "SLIDER_ROD",
    "SliderLegs",
    "SliderRod",
    "check_axes",
    "check_distinct_legs",
    "check_rods",
    "check_slider_stroke",
    "reference_slider",
]
