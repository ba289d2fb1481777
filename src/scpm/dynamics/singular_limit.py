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

import contextlib
import dataclasses
import enum
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np
from numpy.polynomial import chebyshev

from scpm._linalg import det as small_det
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


TAYLOR_ROWS = MAX_ORDER + 2
"""Taylor coefficients computed: orders up to MAX_ORDER, and the next one (the slope that
widens a numerator coefficient's floor by the centre's uncertainty)."""


@functools.cache
def _taylor_weights() -> np.ndarray:
    """W (NODES, TAYLOR_ROWS * NODES) with the transform of :func:`_taylor_transform` =
    [centre^0 .. centre^(NODES-1)] @ W: Taylor coefficient k about c of p(u) = sum_i a_i u^i is
    sum_m C(m + k, k) c^m a_(m+k), and a = C @ the Chebyshev coefficients."""
    to_taylor = _chebyshev_to_taylor()
    weights = np.zeros((NODES, TAYLOR_ROWS, NODES))
    for m in range(NODES):
        for k in range(min(TAYLOR_ROWS, NODES - m)):
            weights[m, k] = math.comb(m + k, k) * to_taylor[m + k]
    return weights.reshape(NODES, -1)


def time_radius(rates, phi, angular: np.ndarray, xp=jnp):
    """rho [s]: the time in which the fastest joint turns by ``RADIUS`` rad, or the fastest length
    changes by ``RADIUS`` times the longest one (module docstring).

    rates and phi (n, k): the joint rates [rad/s or m/s] and coordinates [rad or m] of each
    sub-chain, phi_i = [theta_ai, theta_pi] (only its lengths are read); angular (n, k) bool
    (``Mechanism.angular_joints``); ``xp`` the array module of rates and phi (jnp or np).
    """
    tiny = xp.finfo(rates.dtype).tiny
    if angular.all():
        fastest = xp.max(xp.abs(rates))
    else:
        # Lengths in units of the longest one (a leg-length robot's size), angles in rad.
        scale = xp.maximum(xp.max(xp.abs(phi[~angular])), tiny)
        fastest = xp.maximum(xp.max(xp.abs(rates[angular]), initial=0.0), xp.max(xp.abs(rates[~angular])) / scale)
    return RADIUS / xp.maximum(fastest, tiny)


def expansion_offsets(rho, xp=jnp):
    """Time offsets from the event [s], shape (len(RADII), NODES): rho * radius * u_j."""
    return rho * xp.asarray(RADII)[:, None] * xp.asarray(_nodes())[None, :]


def expansion_states(mech: Mechanism, path: Path, law: TimeLaw, q):
    """Offsets and states on the solution curve through one event state q (n+1,).

    Returns
    -------
    offsets : Array, shape (len(RADII), NODES)
        Time offsets from the event [s] (:func:`expansion_offsets`).
    states : Array, shape (len(RADII) * NODES, n+1)
        q at each offset: one RK4 step from q, then ``PROJECTIONS`` projections onto h = 0.
    """
    # The joint rates alone (first order): the accelerations of chain_state would double
    # the program, which compiles on a user's first run.
    dq = velocity(mech, path, law, q)
    x = path.point(q[0])
    phi = joint_coordinates(mech, x, q[1:])
    dx = mech.chart_velocity(x, path.tangent(q[0]) * dq[0])
    rates = jnp.concatenate([dq[1:, None], passive_rates(mech, x, dx, phi, dq[1:])], axis=1)
    offsets = expansion_offsets(time_radius(rates, phi, mech.angular_joints))

    def at(offset):
        return project_to_closure(mech, path, rk4_step(mech, path, law, q, offset), PROJECTIONS)

    return offsets, jax.vmap(at)(offsets.ravel())


def expansion_terms(d_x_f, rhs, d_theta_f, xp=np):
    """D = det D_x f and N = D_theta f adj(D_x f)^T r at expansion states, from (20)'s terms.

    d_x_f (..., n, n), rhs (..., n) = r = d_x - h, d_theta_f (..., n) (its diagonal); ``xp``
    the array module, np or jnp (with jnp: one state, d_x_f (n, n)). Returns D (...) and
    N (..., n), N_i by Cramer's rule: the det of D_x f^T with column i replaced by r, times
    D_theta f_ii.
    """
    det = np.linalg.det if xp is np else small_det
    n = d_x_f.shape[-1]
    transposed = xp.swapaxes(d_x_f, -1, -2)
    columns = xp.arange(n)
    replaced = [det(xp.where(columns == i, rhs[..., :, None], transposed)) for i in range(n)]
    return det(d_x_f), d_theta_f * xp.stack(replaced, axis=-1)


@dataclasses.dataclass(frozen=True)
class _Expansion:
    """Taylor coefficients in u = (t - t_centre) / radius and their round-off floors."""

    coefficients: np.ndarray  # (B, TAYLOR_ROWS, m)
    floors: np.ndarray  # (B, TAYLOR_ROWS, m)


def _quiet(xp):
    """NumPy's warnings off for divisions that the code masks (jnp has none)."""
    return np.errstate(divide="ignore", invalid="ignore", over="ignore") if xp is np else contextlib.nullcontext()


def _taylor_transform(centre, xp=np):
    """The map from Chebyshev coefficients to the first TAYLOR_ROWS Taylor coefficients about
    ``centre`` (B,), shape (B, TAYLOR_ROWS, NODES), and the norms of its rows (B, TAYLOR_ROWS)
    (they scale a coefficient's floor); ``xp`` np or jnp, as for the functions below."""
    powers = centre[:, None] ** xp.arange(NODES)
    transform = xp.matmul(powers, _taylor_weights()).reshape(-1, TAYLOR_ROWS, NODES)
    return transform, xp.sqrt(xp.sum(transform * transform, axis=2))


def _expand(values, transform, xp=np) -> _Expansion:
    """Taylor coefficients by ``transform`` (:func:`_taylor_transform`) of functions sampled at
    the Chebyshev nodes.

    values : (B, NODES, m). The round-off floor of each Chebyshev coefficient is the level
    of the tail plateau (median of the last third), at least eps times the values.
    """
    matrix, row_norms = transform
    cheb = xp.matmul(_interpolation(), values)  # (B, NODES, m)
    tail = xp.median(xp.abs(cheb[:, -(NODES // 3) :]), axis=1)
    noise = xp.maximum(tail, np.finfo(float).eps * xp.max(xp.abs(values), axis=1)) + np.finfo(float).tiny
    return _Expansion(xp.matmul(matrix, cheb), row_norms[:, :, None] * noise[:, None, :])


def _orders(expansion: _Expansion, xp=np):
    """Lowest k with a significant Taylor coefficient, per function: (B, m) int, -1 where none."""
    significant = xp.abs(expansion.coefficients) > SIGNIFICANCE * expansion.floors
    significant = significant[:, : MAX_ORDER + 1]
    return xp.where(significant.any(axis=1), xp.argmax(significant, axis=1), -1)


CONTOUR = 128
"""Points of the trapezoidal rule on the circle |u| = ``CLUSTER``. Its error falls like
(r / CLUSTER)^CONTOUR for a root at |u| = r inside and (CLUSTER / r)^CONTOUR outside."""


@functools.cache
def _contour() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Points u_j on |u| = CLUSTER, and T_k(u_j), T_k'(u_j) (CONTOUR, NODES) to evaluate a
    Chebyshev series and its derivative there."""
    u = CLUSTER * np.exp(2j * np.pi * np.arange(CONTOUR) / CONTOUR)
    eye = np.eye(NODES)
    values = np.stack([chebyshev.chebval(u, eye[k]) for k in range(NODES)], axis=1)
    slopes = np.stack([chebyshev.chebval(u, chebyshev.chebder(eye[k])) for k in range(NODES)], axis=1)
    return u, values, slopes


COUNT_TOL = 1e-11
"""How far from an integer the contour's root count may be (and the imaginary part of the
roots' sum from zero, in units of CLUSTER) for its sum to be used: the sum is then within
about this fraction of CLUSTER (the rule's error, the same for both); a root nearer the
circle than a factor 1.2 either way fails it, and the roots are computed one by one."""


def _cluster_centres(det_values: np.ndarray) -> np.ndarray:
    """:func:`_contour_centres` in NumPy, the centres that are not exact found root by root."""
    centres, exact = _contour_centres(det_values)
    for e in np.nonzero(~exact)[0]:
        centres[e] = _centre_by_roots(det_values[e])
    return centres


def _contour_centres(det_values, xp=np):
    """Mean of the roots of each D's interpolant within ``CLUSTER`` of u = 0 (0 if none): (E,) for
    det_values (E, NODES), and whether each is exact (E,) bool.

    The count and the sum of those roots are the contour integrals (1/2 pi i) of p'/p and
    u p'/p over |u| = CLUSTER, by the trapezoidal rule on the Chebyshev series (no root
    finding). Where a root lies so near the circle that the rule cannot tell whether it is
    inside (a count off an integer), or D vanishes identically, the centre is not exact:
    :func:`_centre_by_roots` finds it from all the roots (``np.roots``, the eigenvalues of the
    companion matrix).
    """
    u, values, slopes = _contour()
    cheb = xp.matmul(_interpolation(), det_values.T)  # (NODES, E)
    p, dp = xp.matmul(values, cheb), xp.matmul(slopes, cheb)  # (CONTOUR, E)
    with _quiet(xp):
        weight = u[:, None] * dp / p  # u p'/p
        count = xp.mean(weight, axis=0)
        total = xp.mean(u[:, None] * weight, axis=0)
        roots = xp.rint(count.real)
        centres = xp.where(roots > 0, total.real / xp.where(roots > 0, roots, 1.0), 0.0)
    exact = (
        xp.all(xp.isfinite(weight), axis=0) & (xp.abs(count - roots) <= COUNT_TOL) & (xp.abs(total.imag) <= COUNT_TOL * CLUSTER)
    )
    return centres, exact


def _centre_by_roots(det_values: np.ndarray) -> float:
    """The centre of :func:`_contour_centres` of one D (NODES,) from all the roots of its interpolant."""
    monomial = _chebyshev_to_taylor() @ (_interpolation() @ det_values)  # ascending powers
    nonzero = np.nonzero(monomial)[0]
    roots = np.roots(monomial[: nonzero[-1] + 1][::-1]) if nonzero.size else np.zeros(0)
    near = roots[np.abs(roots) < CLUSTER]
    return float(np.mean(near.real)) if near.size else 0.0


def _radius(offsets, xp=np):
    """The expansion radius [s] of each set of offsets (..., NODES)."""
    return xp.max(xp.abs(offsets), axis=-1) / float(np.max(np.abs(_nodes())))


@dataclasses.dataclass(frozen=True)
class _Limits:
    """The orders and coefficient of B expansions: det order (-1 where none resolves), numerator
    order (-1 where N vanishes to at least the det order) and C [s^(d - p) scaled], each (B,)."""

    det_order: np.ndarray
    numerator_order: np.ndarray
    coefficient: np.ndarray


def _limits_at_radius(offsets, det, numerator, centre, xp=np) -> _Limits:
    """Orders and C about t* = ``centre`` [s] (B,) from one radius's samples each: offsets (B, NODES),
    det (B, NODES), numerator (B, NODES, n)."""
    radius = _radius(offsets, xp)
    transform = _taylor_transform(centre / radius, xp)
    d_exp = _expand(det[:, :, None], transform, xp)
    d = _orders(d_exp, xp)[:, 0]
    n_exp = _expand(numerator, transform, xp)
    rows = xp.arange(d.shape[0])
    d_at = xp.maximum(d, 1)
    # The centre is known to about floor_(d-1) / (d a_d): a numerator's zero closer than that
    # to it cannot be told from one at it (only where d > 0).
    with _quiet(xp):
        uncertainty = d_exp.floors[rows, d_at - 1, 0] / (d_at * xp.abs(d_exp.coefficients[rows, d_at, 0]))
    uncertainty = xp.where(d > 0, uncertainty, 0.0)
    slope = xp.arange(1, TAYLOR_ROWS)[None, :, None] * xp.abs(n_exp.coefficients[:, 1:])
    widened = xp.where(
        (d > 0)[:, None, None], xp.maximum(n_exp.floors[:, :-1], slope * uncertainty[:, None, None]), n_exp.floors[:, :-1]
    )
    floors = xp.concatenate([widened, n_exp.floors[:, -1:]], axis=1)
    orders = _orders(_Expansion(n_exp.coefficients, floors), xp)  # (B, n)
    p = xp.min(xp.where(orders >= 0, orders, NODES), axis=1)
    bounded = (p == NODES) | (p >= d)
    p_at = xp.minimum(p, TAYLOR_ROWS - 1)  # a bounded one's C is not used
    leading = xp.max(xp.where(orders == p[:, None], xp.abs(n_exp.coefficients[rows, p_at]), 0.0), axis=1)
    with _quiet(xp):
        coefficient = leading / xp.abs(d_exp.coefficients[rows, xp.maximum(d, 0), 0]) * radius ** (d - p)  # u -> seconds
    return _Limits(d, xp.where(bounded, -1, p), xp.where(bounded | (d < 0), 0.0, coefficient))


def singular_limits(
    t_events: np.ndarray, offsets: np.ndarray, d_x_f: np.ndarray, rhs: np.ndarray, d_theta_f: np.ndarray
) -> list[SingularLimit]:
    """The torque's limit at each of E DK events from the dynamics on its expansion states.

    One NumPy computation for all the events (a sweep meets thousands), the same for each
    as :func:`singular_limit`.

    Parameters
    ----------
    t_events : ndarray, shape (E,)
        Event times [s].
    offsets : ndarray, shape (E, len(RADII), NODES)
        From :func:`expansion_states` [s].
    d_x_f : ndarray, shape (E, len(RADII) * NODES, n, n)
    rhs : ndarray, shape (E, len(RADII) * NODES, n)
        r = d_x - h of (20) at each state.
    d_theta_f : ndarray, shape (E, len(RADII) * NODES, n)
        The diagonal of D_theta f.
    """
    terms = expansion_terms(*(np.asarray(a, dtype=float) for a in (d_x_f, rhs, d_theta_f)))
    return limits_from_terms(t_events, offsets, *terms)


def limits_from_terms(t_events: np.ndarray, offsets: np.ndarray, det: np.ndarray, numerator: np.ndarray) -> list[SingularLimit]:
    """:func:`singular_limits` from D (E, len(RADII) * NODES) and N (E, len(RADII) * NODES, n)
    at the expansion states (:func:`expansion_terms`)."""
    t_events = np.asarray(t_events, dtype=float)
    if len(t_events) == 0:
        return []
    centre, _, limits = _centres_and_limits(offsets, det, numerator)
    codes = _verdict_codes(limits)
    return [
        _verdict(VERDICTS[codes[e]], float(t_events[e]), float(centre[e]), [_at(limit, e) for limit in limits])
        for e in range(len(t_events))
    ]


def verdicts_from_terms(offsets: np.ndarray, det: np.ndarray, numerator: np.ndarray) -> np.ndarray:
    """The verdicts alone of :func:`limits_from_terms`, as indices into :data:`VERDICTS`, shape (E,)."""
    if len(offsets) == 0:
        return np.zeros(0, int)
    return _verdict_codes(_centres_and_limits(offsets, det, numerator)[2])


def traced_verdicts(offsets, det, numerator):
    """:func:`verdicts_from_terms` in jnp, for a compiled program: the verdict indices (E,) and
    whether each is final (E,) bool. It is not where a root of D lies so near the contour of
    :func:`_cluster_centres` that its roots must be found one by one: there the caller takes
    :func:`verdicts_from_terms`."""
    _, exact, limits = _centres_and_limits(offsets, det, numerator, jnp)
    return _verdict_codes(limits, jnp), exact


def _centres_and_limits(offsets, det, numerator, xp=np):
    """t* - t_event [s] (E,), whether each centre is exact (E,) and the orders and C of each
    radius (widest first). With np the centres that are not exact are found root by root
    (:func:`_cluster_centres`, all exact then); with jnp they are left for the caller."""
    events, radii = offsets.shape[0], len(RADII)
    if xp is np:
        offsets, det, numerator = (np.asarray(a, dtype=float) for a in (offsets, det, numerator))
    det = det.reshape(events, radii, NODES)
    numerator = numerator.reshape(events, radii, NODES, -1)
    # from the widest radius
    if xp is np:
        centre, exact = _cluster_centres(det[:, 0]), np.ones(events, bool)
    else:
        centre, exact = _contour_centres(det[:, 0], xp)
    centre = centre * _radius(offsets[:, 0], xp)
    return centre, exact, [_limits_at_radius(offsets[:, j], det[:, j], numerator[:, j], centre, xp) for j in range(radii)]


VERDICTS = tuple(TorqueVerdict)
"""The verdicts in the order of their indices (:func:`verdicts_from_terms`)."""


def _verdict_codes(limits: list[_Limits], xp=np):
    """Each event's verdict (index into VERDICTS), from each radius's orders, the widest first:
    undetermined where the widest resolves no det order or another radius's (det order,
    numerator order) differs; consistent where N vanishes to at least the det order;
    infeasible otherwise."""
    first = limits[0]
    agree = xp.ones(first.det_order.shape, bool)
    for other in limits[1:]:
        same = (other.det_order == first.det_order) & (other.numerator_order == first.numerator_order)
        agree = agree & (other.det_order >= 0) & same
    index = {verdict: i for i, verdict in enumerate(VERDICTS)}
    return xp.select(
        [(first.det_order < 0) | ~agree, first.numerator_order < 0],
        [index[TorqueVerdict.UNDETERMINED], index[TorqueVerdict.CONSISTENT]],
        index[TorqueVerdict.INFEASIBLE],
    )


VANISHES = f"det D_x f vanishes to an order above {MAX_ORDER} (or identically) along the flow"


def _at(limits: _Limits, e: int) -> tuple[int, int | None, float] | str:
    """(det order, numerator order or None, C) of event e, or why no det order resolves."""
    d, p = int(limits.det_order[e]), int(limits.numerator_order[e])
    if d < 0:
        return VANISHES
    return d, (p if p >= 0 else None), float(limits.coefficient[e])


def _verdict(
    verdict: TorqueVerdict, t_event: float, centre: float, results: list[tuple[int, int | None, float] | str]
) -> SingularLimit:
    """The limit of the ``verdict`` (:func:`_verdict_codes`) from each radius's (det order,
    numerator order, C) or reason, the widest radius first."""
    first = results[0]
    if isinstance(first, str):
        return SingularLimit(TorqueVerdict.UNDETERMINED, MAX_ORDER + 1, None, 0, 0.0, t_event, first)
    d, p, coefficient = first
    if verdict is TorqueVerdict.UNDETERMINED:
        seen = "; ".join(r if isinstance(r, str) else f"det order {r[0]}, numerator order {r[1]}" for r in results)
        return SingularLimit(verdict, d, p, 0, 0.0, t_event + centre, f"the expansion radii disagree ({seen})")
    if p is None:  # consistent: N vanishes to at least the det order
        return SingularLimit(verdict, d, None, 0, 0.0, t_event + centre)
    return SingularLimit(verdict, d, p, d - p, coefficient, t_event + centre)


def singular_limit(
    t_event: float, offsets: np.ndarray, d_x_f: np.ndarray, rhs: np.ndarray, d_theta_f: np.ndarray
) -> SingularLimit:
    """The torque's limit at one DK event from the dynamics on its expansion states
    (:func:`singular_limits` of one event).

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
    return singular_limits(
        np.array([t_event]),
        np.asarray(offsets)[None],
        np.asarray(d_x_f)[None],
        np.asarray(rhs)[None],
        np.asarray(d_theta_f)[None],
    )[0]


__all__ = [
    "NODES",
    "PROJECTIONS",
    "RADII",
    "RADIUS",
    "SingularLimit",
    "TorqueVerdict",
    "VERDICTS",
    "expansion_offsets",
    "expansion_states",
    "expansion_terms",
    "limits_from_terms",
    "singular_limit",
    "singular_limits",
    "time_radius",
    "traced_verdicts",
    "verdicts_from_terms",
]
