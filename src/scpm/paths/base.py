"""Output-link paths x = g(s) and their derivatives (paper section 2.1, eq. (4)).

A path is a pytree: its parameters are array leaves. Derivatives with respect to the
path parameter s come from automatic differentiation, never by hand.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import Any, ClassVar

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from scpm._arrays import device_array
from scpm._pytree import pytree_dataclass, static_field


class Path(abc.ABC):
    """A smooth output-link path x = g(s) with D_s g != 0."""

    @abc.abstractmethod
    def point(self, s: Array) -> Array:
        """g(s), shape (n,)."""

    @property
    @abc.abstractmethod
    def dim(self) -> int:
        """Dimension n of the output coordinates."""

    def tangent(self, s: Array) -> Array:
        """g'(s) = dg/ds, shape (n,)."""
        return jax.jacfwd(self.point)(s)

    def derivatives(self, s: Array) -> tuple[Array, Array, Array]:
        """(g, g', g'') at s, each shape (n,), by forward-mode autodiff."""
        g_prime_fn = lambda u: jax.jvp(self.point, (u,), (jnp.ones_like(u),))  # noqa: E731
        (g, g_prime), (_, g_second) = jax.jvp(g_prime_fn, (s,), (jnp.ones_like(s),))
        return g, g_prime, g_second


@pytree_dataclass
class LinePath(Path):
    """Straight line x = point + s * direction / |direction|.

    The direction is normalised when the path is created, so s is the arc length
    along the line [m] for a point output.

    Attributes
    ----------
    point : Array, shape (n,)
        x at s = 0.
    direction : Array, shape (n,)
        Unit direction of increasing s.
    """

    point0: Array
    direction: Array

    kind: ClassVar[str] = "line"
    parameter_names: ClassVar[tuple[str, ...]] = ("point", "direction")

    @classmethod
    def create(cls, point, direction) -> LinePath:
        point = np.asarray(point, dtype=float)  # NumPy: no compiled dispatch for a check
        direction = np.asarray(direction, dtype=float)
        if point.ndim != 1:
            raise ValueError(f"point: expected a vector, got shape {tuple(point.shape)}")
        if direction.shape != point.shape:
            raise ValueError(f"direction: expected {point.shape[0]} values like point, got shape {tuple(direction.shape)}")
        for name, value in (("point", point), ("direction", direction)):
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name}: values must be finite numbers, got {value.tolist()}")
        largest = np.max(np.abs(direction))
        if not largest > 0.0:
            raise ValueError("direction: must be a non-zero vector")
        direction = direction / largest  # scale first: the norm of a huge vector overflows
        return cls(point0=device_array(point), direction=device_array(direction / np.linalg.norm(direction)))

    @property
    def dim(self) -> int:
        return self.point0.shape[0]

    def point(self, s: Array) -> Array:
        return self.point0 + s * self.direction


@pytree_dataclass
class CustomPath(Path):
    """A user path x = fn(s, params), with fn any JAX-traceable function.

    Attributes
    ----------
    fn : callable
        ``fn(s, params) -> Array, shape (n,)``. Static: a new function compiles anew,
        new ``params`` do not.
    params : pytree of arrays
        Parameters of the path.
    n : int
        Output dimension.
    """

    params: Any
    fn: Callable[[Array, Any], Array] = static_field()
    n: int = static_field(default=2)

    @property
    def dim(self) -> int:
        return self.n

    def point(self, s: Array) -> Array:
        return jnp.asarray(self.fn(s, self.params))
