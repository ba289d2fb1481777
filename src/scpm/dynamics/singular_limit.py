"""The torque at a DK singularity from the exact limit of (19)-(20) along the SC flow.

Near a DK singularity met at t*, (20) gives w_a = adj(D_x f)^T r / det D_x f with
r = d_x - h, and (19) the torque tau = d_a - D_theta f w_a. Along the SC flow the
numerator N(t) = D_theta f adj(D_x f)^T r (n,) and the denominator D(t) = det D_x f are
smooth functions of time; d_a is bounded. So the torque stays bounded through t*
exactly when every element of N vanishes at t* to at least the order of D, and
otherwise grows like

    |tau| ~ C |t - t*|^-k,   k = ord D - ord N,   C = max_i |N_i^(p) / p!| / |D^(d) / d!|.

Both orders come from Taylor coefficients at the singular state itself, not from the
trajectory's samples, so the verdict does not depend on the sample step:

1. the solution curve through the event state is evaluated at ``NODES`` Chebyshev
   nodes t* + rho u_j, u_j in (-1, 1): one RK4 step of the flow from the event state
   by each offset, projected onto the closure h = 0 (``expansion_states``). On the
   one-dimensional closure curve this is a smooth parameterisation; the orders of zeros
   do not depend on the parameterisation, and it equals time to RK4 accuracy, so C is
   in seconds. rho is the time in which the fastest joint turns by ``RADIUS`` rad, or
   the fastest length (a prismatic joint) changes by ``RADIUS`` times the longest one
   (``RADIUS`` m on a robot of legs about 1 m long), whichever comes first: a relative
   length change, so that rho does not depend on the unit or the size of the robot;
2. D and N at the nodes come from the ordinary torque computation (D_x f, r and
   D_theta f are among its outputs), and their Chebyshev interpolants give the Taylor
   coefficients (``singular_limit``);
3. the round-off floor of each coefficient comes from the plateau that the tail of the
   Chebyshev coefficients of a resolved function reaches (Chebfun's "chop" rule),
   propagated to the Taylor coefficients; a coefficient counts as nonzero above
   ``SIGNIFICANCE`` times its floor. The Taylor coefficients are taken about the
   centre of the root cluster of D nearest the event (a high-order zero's roots spread
   by eps^(1/d) in float64; their mean does not), and both radii rho and rho/4 must
   agree on the orders.

Where D vanishes to an order beyond ``MAX_ORDER`` (or identically), or the two radii
disagree, the verdict is ``torque_undetermined`` with the reason.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from numpy.polynomial import chebyshev

from scpm.dynamics.kinematics import joint_coordinates, passive_rates
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.sc.integrator import project_to_closure, rk4_step, velocity
from scpm.sc.timelaw import TimeLaw

NODES = 21
"""Chebyshev nodes per radius: resolves D and N to the round-off plateau within about
ten coefficients on every bundled mechanism, the rest measure that plateau."""

RADIUS = 0.05
"""Largest joint rotation [rad] over the expansion's time radius rho; for a length
coordinate, the largest change relative to the longest length coordinate (dimensionless)."""

RADII = (1.0, 0.25)
"""The expansion radii, as fractions of rho: both must give the same orders."""

SIGNIFICANCE = 1e3
"""A Taylor coefficient counts as nonzero above this multiple of its round-off floor."""

MAX_ORDER = 8
"""Highest order of zero of det D_x f that the expansion resolves in float64."""

CLUSTER = 0.1
"""Roots of D within this fraction of the radius form the singular instant's cluster."""

PROJECTIONS = 3
"""Gauss-Newton projections of each node state onto h = 0 (quadratic convergence from
the RK4 step's error: machine precision after three)."""


class TorqueVerdict(enum.StrEnum):
    """Whether a motion through a DK singularity needs finite torque."""

    CONSISTENT = "torque_consistent"
    INFEASIBLE = "torque_infeasible"
    UNDETERMINED = "torque_undetermined"


@dataclasses.dataclass(frozen=True)
class SingularLimit:
    """The torque's limit at one DK singularity.

    Attributes
    ----------
    verdict : TorqueVerdict
    det_order : int
        Order of the zero of det D_x f along the flow (0: it does not reach zero).
    numerator_order : int or None
        Lowest order of the zero of the elements of N = D_theta f adj(D_x f)^T r; None
        where N vanishes to at least ``det_order`` (the order is not needed).
    blowup_exponent : int
        k in |tau| ~ C |t - t*|^-k; 0 where the torque stays bounded.
    blowup_coefficient : float
        C [N m s^k for revolute actuators]; 0 where bounded.
    t_singular : float
        t* [s], the centre of the root cluster of det D_x f.
    reason : str
        Why the verdict is undetermined ('' otherwise).
    """

    verdict: TorqueVerdict
    det_order: int
    numerator_order: int | None
    blowup_exponent: int
    blowup_coefficient: float
    t_singular: float
    reason: str = ""

    def to_dict(self) -> dict:
        return {
            "torque_verdict": self.verdict.value,
            "det_order": self.det_order,
            "numerator_order": self.numerator_order,
            "blowup_exponent": self.blowup_exponent,
            "blowup_coefficient": self.blowup_coefficient,
            "t_singular": self.t_singular,
            **({"undetermined_reason": self.reason} if self.reason else {}),
        }


def _nodes() -> np.ndarray:
    return np.cos(np.pi * (np.arange(NODES) + 0.5) / NODES)


@functools.cache
def _interpolation() -> np.ndarray:
    """V^-1: Chebyshev coefficients = V^-1 @ values at the nodes, (NODES, NODES)."""
    return np.linalg.inv(chebyshev.chebvander(_nodes(), NODES - 1))


@functools.cache
def _chebyshev_to_taylor() -> np.ndarray:
    """C with monomial coefficients = C @ Chebyshev coefficients, (NODES, NODES)."""
    columns = [chebyshev.cheb2poly(np.eye(NODES)[j]) for j in range(NODES)]
    return np.stack([np.pad(c, (0, NODES - len(c))) for c in columns], axis=1)


@functools.cache
def _binomials() -> np.ndarray:
    return np.array([[math.comb(j, k) for j in range(NODES)] for k in range(NODES)], dtype=float)


def _taylor_shift(centre: float) -> np.ndarray:
    """S with coefficients of p(u + centre) = S @ coefficients of p(u), (NODES, NODES)."""
    powers = np.arange(NODES)[None, :] - np.arange(NODES)[:, None]  # j - k
    return _binomials() * np.where(powers >= 0, float(centre) ** np.maximum(powers, 0), 0.0)


def expansion_states(mech: Mechanism, path: Path, law: TimeLaw, q):
    """Offsets and states on the solution curve through one event state q (n+1,).

    Returns
    -------
    offsets : Array, shape (len(RADII), NODES)
        Time offsets from the event [s]: rho * radius * u_j.
    states : Array, shape (len(RADII) * NODES, n+1)
        q at each offset, on the closure h = 0.
    """
    # The joint rates alone (first order): the accelerations of chain_state would double
    # the program, which compiles on a user's first run.
    dq = velocity(mech, path, law, q)
    x = path.point(q[0])
    phi = joint_coordinates(mech, x, q[1:])
    dx = mech.chart_velocity(x, path.tangent(q[0]) * dq[0])
    rates = jnp.concatenate([dq[1:, None], passive_rates(mech, x, dx, phi, dq[1:])], axis=1)
    angular = mech.angular_joints
    if angular.all():
        fastest = jnp.max(jnp.abs(rates))
    else:
        # Lengths in units of the longest one (a leg-length robot's size), angles in rad.
        lengths = jnp.abs(phi[~angular])
        scale = jnp.maximum(jnp.max(lengths), jnp.finfo(q.dtype).tiny)
        fastest = jnp.maximum(jnp.max(jnp.abs(rates[angular]), initial=0.0), jnp.max(jnp.abs(rates[~angular])) / scale)
    rho = RADIUS / jnp.maximum(fastest, jnp.finfo(q.dtype).tiny)
    offsets = rho * jnp.asarray(RADII)[:, None] * jnp.asarray(_nodes())[None, :]

    def at(offset):
        return project_to_closure(mech, path, rk4_step(mech, path, law, q, offset), PROJECTIONS)

    return offsets, jax.vmap(at)(offsets.ravel())


def _cramer_numerator(d_x_f: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """adj(D_x f)^T r by Cramer's rule: element i = det of D_x f^T with column i replaced by r; (..., n)."""
    n = d_x_f.shape[-1]
    transposed = np.swapaxes(d_x_f, -1, -2)
    columns = np.arange(n)
    return np.stack([np.linalg.det(np.where(columns == i, rhs[..., :, None], transposed)) for i in range(n)], axis=-1)


@dataclasses.dataclass(frozen=True)
class _Expansion:
    """Taylor coefficients in u = (t - t_centre) / radius and their round-off floors."""

    coefficients: np.ndarray  # (NODES, m)
    floors: np.ndarray  # (NODES, m)


def _expand(values: np.ndarray, centre: float) -> _Expansion:
    """Taylor coefficients about ``centre`` of functions sampled at the Chebyshev nodes.

    values : (NODES, m). The round-off floor of each Chebyshev coefficient is the level
    of the tail plateau (median of the last third), at least eps times the values.
    """
    cheb = _interpolation() @ values  # (NODES, m)
    tail = np.median(np.abs(cheb[-(NODES // 3) :]), axis=0)
    noise = np.maximum(tail, np.finfo(float).eps * np.max(np.abs(values), axis=0)) + np.finfo(float).tiny
    transform = _taylor_shift(centre) @ _chebyshev_to_taylor()
    return _Expansion(transform @ cheb, np.linalg.norm(transform, axis=1)[:, None] * noise[None, :])


def _order(expansion: _Expansion, column: int) -> int | None:
    """Lowest k with a significant Taylor coefficient in ``column``; None if none."""
    significant = np.abs(expansion.coefficients[:, column]) > SIGNIFICANCE * expansion.floors[:, column]
    hits = np.nonzero(significant[: MAX_ORDER + 1])[0]
    return int(hits[0]) if hits.size else None


def _cluster_centre(det_values: np.ndarray) -> float:
    """Mean of the roots of D's interpolant within ``CLUSTER`` of u = 0 (0 if none)."""
    monomial = _chebyshev_to_taylor() @ (_interpolation() @ det_values)
    nonzero = np.nonzero(monomial)[0]
    if nonzero.size == 0:
        return 0.0
    roots = np.roots(monomial[: nonzero[-1] + 1][::-1])
    near = roots[np.abs(roots) < CLUSTER]
    return float(np.mean(near.real)) if near.size else 0.0


def _radius(offsets: np.ndarray) -> float:
    return float(np.max(np.abs(offsets))) / float(np.max(np.abs(_nodes())))


def _limit_at_radius(offsets: np.ndarray, det: np.ndarray, numerator: np.ndarray, centre: float):
    """(det order, numerator order or None, C) about t* = ``centre`` [s] from one radius's samples, or a reason string."""
    radius = _radius(offsets)
    d_exp = _expand(det[:, None], centre / radius)
    d = _order(d_exp, 0)
    if d is None:
        return f"det D_x f vanishes to an order above {MAX_ORDER} (or identically) along the flow"
    n_exp = _expand(numerator, centre / radius)
    if d > 0:
        # The centre is known to about floor_(d-1) / (d a_d): a numerator's zero closer
        # than that to it cannot be told from one at it.
        uncertainty = d_exp.floors[d - 1, 0] / (d * abs(d_exp.coefficients[d, 0]))
        slope = np.arange(1, NODES)[:, None] * np.abs(n_exp.coefficients[1:])
        floors = n_exp.floors.copy()
        floors[:-1] = np.maximum(floors[:-1], slope * uncertainty)
        n_exp = _Expansion(n_exp.coefficients, floors)
    orders = [_order(n_exp, i) for i in range(numerator.shape[1])]
    finite = [p for p in orders if p is not None]
    p = min(finite) if finite else None
    if p is None or p >= d:
        return d, None, 0.0
    leading = np.max(np.abs(n_exp.coefficients[p, [i for i, o in enumerate(orders) if o == p]]))
    scale = radius ** (d - p)  # Taylor coefficients in u -> in seconds
    return d, p, float(leading / abs(d_exp.coefficients[d, 0]) * scale)


def singular_limit(
    t_event: float, offsets: np.ndarray, d_x_f: np.ndarray, rhs: np.ndarray, d_theta_f: np.ndarray
) -> SingularLimit:
    """The torque's limit at one DK event from the dynamics on its expansion states.

    Parameters
    ----------
    t_event : float
        Event time [s].
    offsets : ndarray, shape (len(RADII), NODES)
        From :func:`expansion_states` [s].
    d_x_f : ndarray, shape (len(RADII) * NODES, n, n)
    rhs : ndarray, shape (len(RADII) * NODES, n)
        r = d_x - h of (20) at each state.
    d_theta_f : ndarray, shape (len(RADII) * NODES, n)
        The diagonal of D_theta f.
    """
    det = np.linalg.det(d_x_f).reshape(len(RADII), NODES)
    numerator = (d_theta_f * _cramer_numerator(d_x_f, rhs)).reshape(len(RADII), NODES, -1)
    centre = _cluster_centre(det[0]) * _radius(offsets[0])  # t* - t_event [s], from the widest radius
    results = [_limit_at_radius(offsets[j], det[j], numerator[j], centre) for j in range(len(RADII))]
    first = results[0]
    if isinstance(first, str):
        return SingularLimit(TorqueVerdict.UNDETERMINED, MAX_ORDER + 1, None, 0, 0.0, t_event, first)
    d, p, coefficient = first
    if any(isinstance(r, str) or r[:2] != (d, p) for r in results[1:]):
        seen = "; ".join(r if isinstance(r, str) else f"det order {r[0]}, numerator order {r[1]}" for r in results)
        return SingularLimit(TorqueVerdict.UNDETERMINED, d, p, 0, 0.0, t_event + centre, f"the expansion radii disagree ({seen})")
    if p is None:
        return SingularLimit(TorqueVerdict.CONSISTENT, d, None, 0, 0.0, t_event + centre)
    return SingularLimit(TorqueVerdict.INFEASIBLE, d, p, d - p, coefficient, t_event + centre)


__all__ = ["NODES", "RADII", "RADIUS", "SingularLimit", "TorqueVerdict", "expansion_states", "singular_limit"]
