"""The generic robot of n legs of one type on one output: the whole Mechanism protocol, written once.

A concrete robot (``ThreeRPR``, ``GoughStewart``) is a subclass that names its output kind
and leg type as class variables, with ``n``, ``k``, ``n_p``, ``kind``,
``parameter_names``, ``create`` (the geometry in, legs built by ``leg.build``) and
``dynamic_parameters``. Everything per leg is evaluated as one batched computation,
``jax.vmap`` over the rows of the leg arrays: the compiled closure is the same size for
any number of legs. The sub-chain methods take a leg index i (a Python int, as
``scpm.dynamics`` passes it) and read row i.
"""

from __future__ import annotations

from functools import partial
from typing import Any, ClassVar

import jax
import numpy as np
from jax import Array

from scpm._arrays import device_array
from scpm._pytree import pytree_dataclass
from scpm.errors import ArgumentError
from scpm.mechanisms.base import Mechanism
from scpm.mechanisms.inertia import DynamicParameters, OutputBody, check_masses
from scpm.se3 import newton_direct_kinematics


def check_points(field: str, values, n: int, dim: int) -> np.ndarray:
    """n finite points, shape (n, dim) or flattened (n * dim,), as an (n, dim) array [m]."""
    arr = np.asarray(values, dtype=float)
    if arr.shape == (n * dim,):
        arr = arr.reshape(n, dim)
    if arr.shape != (n, dim):
        names = "(x, y)" if dim == 2 else "(x, y, z)"
        raise ArgumentError(f"{field}: expected {n} points {names}, shape ({n}, {dim}), got shape {np.shape(values)}")
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{field}: coordinates must be finite numbers, got {arr.tolist()}")
    return arr


def check_attachments(output, base: np.ndarray, plate: np.ndarray, x_ref: np.ndarray, *, tol: float = 1e-9) -> None:
    """Descriptions no leg-built robot can move: coincident attachments, zero-length legs at the reference pose."""
    scale = max(np.ptp(base, axis=0).max(), np.ptp(plate, axis=0).max(), 1.0)
    for field, points in (("base_points", base), ("platform_points", plate)):
        if np.ptp(points, axis=0).max() <= tol * scale:
            raise ArgumentError(f"{field}: all {len(points)} points coincide, so every leg's line passes through one point")
    n = len(base)
    for i in range(n):
        for j in range(i + 1, n):
            if np.abs(base[i] - base[j]).max() <= tol * scale and np.abs(plate[i] - plate[j]).max() <= tol * scale:
                raise ArgumentError(f"platform_points: legs {i + 1} and {j + 1} join the same two points (one line twice)")
    lengths = np.linalg.norm(output.numpy_points(x_ref, plate) - base, axis=1)
    if np.any(lengths <= tol * scale):
        leg = int(np.argmax(lengths <= tol * scale)) + 1
        raise ArgumentError(f"platform_points: leg {leg} has zero length at the reference pose x = {x_ref.round(6).tolist()}")


def output_body(output, platform_mass, platform_inertia, platform_com) -> OutputBody:
    """The platform: mass [kg], centre of mass in the platform frame [m], inertia about it [kg m^2]
    (planar: one number; spatial: principal moments along the platform axes)."""
    mass = check_masses("platform_mass", np.asarray(platform_mass, dtype=float).reshape(-1), 1)[0]
    count = 1 if output.dim == 2 else 3
    inertia = check_masses("platform_inertia", np.asarray(platform_inertia, dtype=float).reshape(-1), count)
    com = np.zeros(output.dim) if platform_com is None else np.asarray(platform_com, dtype=float)
    if com.shape != (output.dim,) or not np.all(np.isfinite(com)):
        raise ArgumentError(f"platform_com: expected {output.dim} finite numbers [m], got {np.asarray(platform_com).tolist()}")
    return OutputBody(
        mass=device_array(mass),
        offset=device_array(com),
        inertia=device_array(inertia[0] if output.dim == 2 else np.diag(inertia)),
    )


def one_number(field: str, value) -> np.ndarray:
    """One finite, non-negative number (a mass or an inertia), shape (); ArgumentError naming ``field``."""
    arr = check_masses(field, value)
    if arr.shape != ():
        raise ArgumentError(f"{field}: expected one number, got shape {arr.shape}")
    return arr


def check_gravity(gravity, dim: int) -> np.ndarray:
    """Gravity [m/s^2] in the base frame, ``dim`` finite numbers; ArgumentError naming ``gravity``."""
    g = np.asarray(gravity, dtype=float)
    if g.shape != (dim,) or not np.all(np.isfinite(g)):
        raise ArgumentError(f"gravity: expected {dim} finite numbers [m/s^2], got {np.asarray(gravity).tolist()}")
    return g


def _outline(points: np.ndarray) -> np.ndarray:
    """Indices of the points in angular order about their centroid, closed: an outline that does not cross itself."""
    centred = points - points.mean(axis=0)
    order = np.argsort(np.arctan2(centred[:, 1], centred[:, 0]))
    return np.concatenate([order, order[:1]])


@pytree_dataclass
class LegRobot(Mechanism):
    """n legs of the type ``leg`` between the base and a platform of the kind ``output``.

    Attributes
    ----------
    legs : pytree of arrays, leading axis n
        The leg type's per-leg arrays (e.g. :class:`scpm.mechanisms.legs.length.LengthLegs`);
        every leg type's have ``base`` (n, d), the base attachments A_i, and ``plate``
        (n, d), the platform attachments c_i in the platform frame [m].
    output : class variable
        The output kind (:data:`scpm.mechanisms.legs.outputs.PLANAR_POSE`, ``SPATIAL_POSE``).
    leg : class variable
        The leg type (:data:`scpm.mechanisms.legs.length.LEG_LENGTH`).
    """

    legs: Any

    output: ClassVar[Any]
    leg: ClassVar[Any]

    @property
    def actuator_units(self) -> tuple[str, ...]:
        """Unit of each actuated coordinate (m for a leg length, rad for an angle)."""
        return (self.leg.actuator_unit,) * self.n

    @property
    def passive_units(self) -> tuple[str, ...]:
        """Unit of each passive joint coordinate, leg by leg, from the leg type."""
        return tuple(self.leg.passive_units(self.output)) * self.n

    def leg_arrays(self, i: int):
        """Leg i's arrays (row i of every leaf)."""
        return jax.tree_util.tree_map(lambda leaf: leaf[i], self.legs)

    def platform_points(self, x: Array) -> Array:
        """Platform attachments P_i(x), shape (n, d) [m]."""
        return self.output.platform_points(x, self.legs.plate)

    # -- Mechanism protocol, every leg at once ------------------------------------------------
    def _per_leg(self, method: str, x: Array, *rest: Array) -> Array:
        fn = partial(getattr(self.leg, method), self.output)
        return jax.vmap(fn)(self.legs, self.platform_points(x), *rest)

    def constraint(self, x: Array, theta_a: Array) -> Array:
        """f(x, theta_a), eq. (1), shape (n,); row i from leg i alone."""
        return self._per_leg("closure", x, theta_a)

    def inverse_kinematics(self, x: Array, working_mode: Array) -> Array:
        return self._per_leg("inverse_kinematics", x, working_mode)

    def reach_margin(self, x: Array) -> Array:
        return self._per_leg("reach_margin", x)

    def working_mode(self, x: Array, theta_a: Array) -> Array:
        return self._per_leg("working_mode", x, theta_a)

    def passive_joints(self, x: Array, theta_a: Array) -> Array:
        """theta_p, shape (n_p,) = (n (k - 1),), leg by leg [rad]."""
        rotation = self.output.rotation(x)
        fn = partial(self.leg.passive_joints, self.output)
        passive = jax.vmap(fn, in_axes=(0, 0, None, 0))(self.legs, self.platform_points(x), rotation, theta_a)
        return passive.ravel()

    def direct_kinematics(self, theta_a: Array, x_guess: Array, iterations: int = 30) -> tuple[Array, Array]:
        """Pose from the actuated coordinates by Newton in the chart from a nearby guess; returns it and max_i |f_i|."""
        # From the nearest valid pose (R back on SO(3) for a spatial pose): the chart keeps it valid from there.
        return newton_direct_kinematics(self, theta_a, self.output.project(x_guess), iterations)

    # -- sub-chains, for the dynamics (section 4) ------------------------------------------------
    def sub_chain_closure(self, i: int, x: Array, phi_i: Array) -> Array:
        leg = self.leg_arrays(i)
        point = self.output.platform_points(x, leg.plate)
        return self.leg.chain_closure(self.output, leg, point, self.output.rotation(x), phi_i)

    def sub_chain_output(self, i: int, phi_i: Array) -> Array:
        leg = self.leg_arrays(i)
        point, rotation = self.leg.chain_tip(self.output, leg, phi_i)
        return self.output.pose(point, rotation, leg.plate)

    def link_frames(self, i: int, phi_i: Array) -> tuple[Array, Array]:
        return self.leg.link_frames(self.output, self.leg_arrays(i), phi_i)

    def output_frame(self, x: Array) -> tuple[Array, Array]:
        return self.output.frame(x)

    def retract(self, x: Array, xi: Array) -> Array:
        return self.output.retract(x, xi)

    def chart_velocity(self, x: Array, dx: Array) -> Array:
        return self.output.chart_velocity(x, dx)

    def link_polylines(self, x: Array, theta_a: Array) -> list[Array]:
        """Base and platform outlines, then one polyline per leg; each (points, d) [m]."""
        # NumPy: drawing runs outside compiled code, where eager jnp calls are slow.
        base, plate = np.asarray(self.legs.base), np.asarray(self.legs.plate)
        points = self.output.numpy_points(np.asarray(x, dtype=float), plate)
        legs = self.leg.polylines(self.output, self.legs, points, np.asarray(theta_a, dtype=float))
        return [base[_outline(base)], points[_outline(plate)]] + legs

    def validate(self) -> None:
        check_points("base_points", self.legs.base, self.n, self.output.dim)
        check_points("platform_points", self.legs.plate, self.n, self.output.dim)
        self.leg.validate(self.output, self.legs)

    def _dynamic_parameters(self, *, bodies, platform_mass, platform_inertia, platform_com, gravity, distribute_output):
        return DynamicParameters(
            chains=bodies,
            output=output_body(self.output, platform_mass, platform_inertia, platform_com),
            gravity=device_array(check_gravity(gravity, self.output.dim)),
            distribute_output=distribute_output,
        )


__all__ = ["LegRobot", "check_attachments", "check_gravity", "check_points", "one_number", "output_body"]
