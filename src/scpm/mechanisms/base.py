"""The mechanism model shared by every parallel manipulator in scpm.

The class of the paper (section 2): an n-DOF output x, n serial sub-chains, one active
joint per sub-chain, and the closure written as f(x, theta_a) = 0 (eq. (1)) with
D_theta f diagonal (Proposition 1 with one active joint per sub-chain). A mechanism
is an immutable pytree: its geometry and inertia are array leaves, its sizes static.
State travels separately as plain arrays.

Every method below must be JAX-traceable (no Python control flow on array values):
the SC core differentiates ``constraint`` automatically and calls the kinematics
inside compiled loops.
"""

from __future__ import annotations

import abc
import contextlib
import contextvars
from collections.abc import Iterator
from typing import ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array
from jax.typing import ArrayLike

from scpm.errors import ArgumentError


class Mechanism(abc.ABC):
    """Protocol of a parallel manipulator with one active joint per sub-chain.

    Subclasses are frozen pytree dataclasses (see :func:`scpm._pytree.pytree_dataclass`).

    Attributes
    ----------
    n : int
        Degrees of freedom of the output link = number of sub-chains = number of
        active joints.
    k : int
        Joints per sub-chain: one active, k - 1 passive (paper section 4.1).
    n_p : int
        Total number of passive joint coordinates, n (k - 1), ordered sub-chain by
        sub-chain.
    kind : str
        Name used in scenario files (``[mechanism] kind = ...``).
    parameter_names : tuple of str
        Keyword arguments of ``create``, read from the scenario's ``[mechanism]`` table.
    """

    n: ClassVar[int]
    k: ClassVar[int]
    n_p: ClassVar[int]
    kind: ClassVar[str]
    parameter_names: ClassVar[tuple[str, ...]]

    @classmethod
    @abc.abstractmethod
    def create(cls, **parameters) -> Mechanism:
        """Build a validated mechanism from plain numbers (SI units)."""

    @abc.abstractmethod
    def constraint(self, x: Array, theta_a: Array) -> Array:
        """Closure function f(x, theta_a), eq. (1).

        Parameters
        ----------
        x : Array, shape (n,)
            Output-link coordinates.
        theta_a : Array, shape (n,)
            Active joint angles [rad].

        Returns
        -------
        Array, shape (n,)
            Row i depends on theta_a[i] only, so that D_theta f is diagonal.
        """

    @abc.abstractmethod
    def inverse_kinematics(self, x: Array, working_mode: Array) -> Array:
        """Closed-form inverse kinematics, one sub-chain at a time (eq. (3)).

        Parameters
        ----------
        x : Array, shape (n,)
        working_mode : Array, shape (n,)
            Branch of each sub-chain's solution, +1 or -1.

        Returns
        -------
        Array, shape (n,)
            Active joint angles [rad]. Where x is out of a sub-chain's reach the
            result is meaningless; check :meth:`reach_margin` first.
        """

    @abc.abstractmethod
    def reach_margin(self, x: Array) -> Array:
        """Per sub-chain, >= 0 where x can be reached and < 0 where it cannot; shape (n,)."""

    @abc.abstractmethod
    def working_mode(self, x: Array, theta_a: Array) -> Array:
        """Branch (+1 or -1) of each sub-chain's inverse kinematics at (x, theta_a); shape (n,)."""

    @abc.abstractmethod
    def passive_joints(self, x: Array, theta_a: Array) -> Array:
        """Passive joint coordinates theta_p from the geometry; shape (n_p,), rad."""

    @abc.abstractmethod
    def link_polylines(self, x: ArrayLike, theta_a: ArrayLike) -> list[np.ndarray]:
        """Points to draw the mechanism: a list of polylines, each shape (points, dim) in m.

        For drawing, outside compiled code: x and theta_a may be NumPy arrays, and the
        polylines are NumPy arrays.
        """

    # -- sub-chains, for the dynamics (section 4) ------------------------------------
    @abc.abstractmethod
    def sub_chain_closure(self, i: int, x: Array, phi_i: Array) -> Array:
        """Closure phi_i(x, phi_i) of sub-chain i, eq. (11); shape (k,).

        phi_i = [theta_ai, theta_pi]. The first row must be f_i(x, theta_ai), free of the
        passive joints, so that D_phi phi_i has the partition (14); the passive block
        J_pp must be nonsingular at regular configurations.
        """

    @abc.abstractmethod
    def sub_chain_output(self, i: int, phi_i: Array) -> Array:
        """Output coordinates reached through sub-chain i's forward kinematics; shape (n,)."""

    @abc.abstractmethod
    def link_frames(self, i: int, phi_i: Array) -> tuple[Array, Array]:
        """Frames of sub-chain i's k links: origins (k, d) [m] and rotations, (k,) planar angles or (k, 3, 3)."""

    @abc.abstractmethod
    def output_frame(self, x: Array) -> tuple[Array, Array]:
        """Frame of the output link at x: origin (d,) [m] and rotation (planar angle or (3, 3))."""

    @abc.abstractmethod
    def dynamic_parameters(self, **parameters):
        """:class:`scpm.mechanisms.inertia.DynamicParameters` from plain numbers.

        Its keyword names are the keys of the scenario's ``[dynamics]`` table.
        """

    @abc.abstractmethod
    def validate(self) -> None:
        """Raise :class:`scpm.errors.ArgumentError` ("field: reason") for non-physical parameters."""

    # -- actuators: what theta_a and tau measure -----------------------------------------
    @property
    def actuator_units(self) -> tuple[str, ...]:
        """Unit of each actuated coordinate theta_ai: ``"rad"`` (revolute) or ``"m"`` (prismatic); length n."""
        return ("rad",) * self.n

    @property
    def effort_units(self) -> tuple[str, ...]:
        """Unit of each actuator's effort tau_i: ``"N m"`` (a torque) or ``"N"`` (a force); length n."""
        return tuple("N m" if unit == "rad" else "N" for unit in self.actuator_units)

    @property
    def angular_actuators(self) -> np.ndarray:
        """Which actuated coordinates are angles (periodic, wrapped modulo 2 pi); shape (n,) bool."""
        return np.array([unit == "rad" for unit in self.actuator_units])

    @property
    def passive_units(self) -> tuple[str, ...]:
        """Unit of each passive joint coordinate theta_p, sub-chain by sub-chain: ``"rad"`` or ``"m"``; length n_p."""
        return ("rad",) * self.n_p

    @property
    def angular_joints(self) -> np.ndarray:
        """Which joint coordinates phi_i = [theta_ai, theta_pi] are angles; shape (n, k) bool, row i = sub-chain i."""
        passive = np.array([unit == "rad" for unit in self.passive_units], dtype=bool).reshape(self.n, self.k - 1)
        return np.concatenate([self.angular_actuators[:, None], passive], axis=1)

    # -- the chart of the output coordinates -----------------------------------------
    # Every D_x in scpm (D_x f, the blocks (13), the output body's generalized forces)
    # is taken in the chart xi -> retract(x, xi) at xi = 0, and output velocities are
    # chart velocities. Planar outputs are Euclidean, so both defaults are the identity
    # maps; a spatial pose (position and rotation matrix) overrides them with a twist
    # chart, so that no Euler angle enters D_x f (see scpm.se3).
    def retract(self, x: Array, xi: Array) -> Array:
        """The pose x moved by chart coordinates xi, shape (n,); retract(x, 0) = x.

        It must be a second-order retraction: along a motion x(t), the chart
        acceleration at xi = 0 is the time derivative of ``chart_velocity``.
        """
        return x + xi

    def chart_velocity(self, x: Array, dx: Array) -> Array:
        """Velocity in the chart at x, shape (n,), from dx = d/dt of the pose representation."""
        return dx


def over_sub_chains(mech: Mechanism, fn, *per_chain):
    """``fn(i, *args_i)`` for every sub-chain i as one batched computation (``jax.vmap``).

    ``per_chain`` arrays have the sub-chains along their first axis; the results are
    stacked the same way. The sub-chains of a mechanism share one structure (their
    differences are array leaves indexed by i), so a compiled program holds one copy of
    a sub-chain's closure, derivatives and dynamics whatever the number of legs.
    """
    return jax.vmap(fn)(jnp.arange(mech.n), *per_chain)


def cos_sin(angle: Array) -> tuple[Array, Array]:
    """(cos angle, sin angle), whose derivatives reuse the same two values.

    JAX's own rules evaluate a fresh sin for d cos and a fresh cos for d sin; under the
    nested forward-mode derivatives of the SC flow that multiplies the transcendental
    work of every step (30 % of the RK4 step's time for the five-bar). Traced inside
    :func:`trig_once` it is :func:`cos_sin_once`.
    """
    return cos_sin_once(angle) if _trig_once.get() else _cos_sin(angle)


@jax.custom_jvp
def _cos_sin(angle: Array) -> tuple[Array, Array]:
    return jnp.cos(angle), jnp.sin(angle)


@_cos_sin.defjvp
def _cos_sin_jvp(primals, tangents):
    (angle,), (d_angle,) = primals, tangents
    c, s = _cos_sin(angle)
    return (c, s), (-s * d_angle, c * d_angle)


_trig_once: contextvars.ContextVar[bool] = contextvars.ContextVar("scpm_trig_once", default=False)


@contextlib.contextmanager
def trig_once() -> Iterator[None]:
    """While tracing inside this context, every :func:`cos_sin` is :func:`cos_sin_once`.

    For the bodies of per-state loops that evaluate a whole mechanism's kinematics and its
    derivatives, many passes over the same angles (the torque loop): XLA would copy each
    sin and cos into every fused kernel that reads it. A trace-time choice: the values are
    the same either way (a division by an exact 1), only the compiled program differs (a
    function jitted on its own keeps the trace it first had, inside or outside).
    """
    token = _trig_once.set(True)
    try:
        yield
    finally:
        _trig_once.reset(token)


@jax.custom_jvp
def cos_sin_once(angle: Array) -> tuple[Array, Array]:
    """:func:`cos_sin`, evaluated once per element inside a compiled loop body.

    XLA counts sin and cos of reals as cheap and copies them into every fused kernel
    that reads them, even per element of a kernel's output: with plain cos_sin the
    five-bar's SC RK4 step made 14 sincos calls where its 5 closure evaluations need
    10 (each ~18 ns, most of the step's time). A division is expensive to XLA and
    never copied, so dividing by a runtime 1 (exact) makes XLA compute the pair once
    and keep it in a buffer, for one division per element. For closures evaluated
    inside per-step loops.
    """
    one = angle * 0.0 + 1.0  # 1 at run time (NaN for a non-finite angle, as cos is)
    return jnp.cos(angle) / one, jnp.sin(angle) / one


@cos_sin_once.defjvp
def _cos_sin_once_jvp(primals, tangents):
    (angle,), (d_angle,) = primals, tangents
    c, s = cos_sin_once(angle)
    return (c, s), (-s * d_angle, c * d_angle)


def check_positive_lengths(name: str, values: ArrayLike, count: int) -> None:
    """Shared parameter check: ``count`` finite, strictly positive lengths."""
    arr = np.asarray(values, dtype=float)  # NumPy: no compiled dispatch for a check
    if arr.shape != (count,):
        raise ArgumentError(f"{name}: expected {count} values, got shape {tuple(arr.shape)}")
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{name}: lengths must be finite numbers, got {arr.tolist()}")
    if not np.all(arr > 0):
        raise ArgumentError(f"{name}: lengths must be positive, got {arr.tolist()}")


def positive_scalar(name: str, value) -> float:
    """One finite, strictly positive length from a number or a one-element list."""
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    check_positive_lengths(name, arr, 1)
    return float(arr[0])


def slender_inertia(values: np.ndarray) -> np.ndarray:
    """diag(0, I, I) per value, shape (..., 3, 3): a slender link along its frame's x axis [kg m^2]."""
    out = np.zeros(np.shape(values) + (3, 3))
    out[..., 1, 1] = values
    out[..., 2, 2] = values
    return out
