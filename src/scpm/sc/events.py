"""Singularity events along an SC trajectory: location and classification.

Events are the zero crossings and touchings (zeros without a sign change, such as the
fourth-order zero of det D_x f at the five-bar's coincident elbows) of

* det D_x f, the direct-kinematics (DK) determinant, and
* det D_theta f = v0, the inverse-kinematics (IK) determinant,

plus the approach to a stationary point (n(q) -> 0). Candidates are screened on the
samples, then located by root finding (scipy's ``brentq``) on a dense output: one RK4
step of the SC flow from the nearest sample, projected onto h(q) = 0. A crossing is the
root of the (normalised) determinant; a touching is the root of its time derivative.

Classification follows section 2.2 and Proposition 2 of the paper, on the null vector
normalised by prod_i |row_i of D_q h| (elements in [-1, 1], see ``row_scale``):

* ``trivial_self_motion``: v0 = 0 and exactly one v_i != 0 (the workspace boundary,
  where the output reverses along the path);
* ``dual_self_motion``: v0 != 0, all v_i = 0: the output moves, all active joints
  stand still. Then x' lies in Ker D_x f, so det D_x f = 0 too (Proposition 2). It is
  located where the active-joint velocity vanishes, a simple zero, rather than at the
  zero of det D_x f, which can be of high order;
* ``stationary_point``: n = 0;
* ``dk_masked``: det D_x f = 0 with x' outside Ker D_x f: v0 != 0 and some v_i != 0;
* ``ik_dk_simultaneous``: both determinants vanish and n != 0.
"""

from __future__ import annotations

import dataclasses
import enum
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from scipy.optimize import brentq

from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.sc.integrate import project_to_closure, rk4_step, velocity
from scpm.sc.nullspace import augmented_jacobian, dk_measure, null_vector_from_jacobian, output_jacobian, row_scale
from scpm.sc.timelaw import TimeLaw


class EventKind(str, enum.Enum):
    """Kinds of singularity event (paper sections 2.2 and 3)."""

    TRIVIAL_SELF_MOTION = "trivial_self_motion"
    DUAL_SELF_MOTION = "dual_self_motion"
    STATIONARY_POINT = "stationary_point"
    DK_MASKED = "dk_masked"
    IK_DK_SIMULTANEOUS = "ik_dk_simultaneous"


@dataclasses.dataclass(frozen=True)
class EventOptions:
    """Tolerances of event detection; all are dimensionless.

    Attributes
    ----------
    zero_tol : float
        An element of the normalised null vector counts as zero below this.
    singular_tol : float
        A normalised determinant counts as zero below this (used to flag the other
        determinant at an event, and to accept a touching).
    screen : float
        A local minimum of a normalised determinant on the samples is refined only if
        it is below this.
    time_tol : float
        Root-finding tolerance on the event time [s].
    """

    zero_tol: float = 1e-6
    singular_tol: float = 1e-6
    screen: float = 0.05
    time_tol: float = 1e-12


@dataclasses.dataclass(frozen=True)
class Event:
    """One singularity event.

    Attributes
    ----------
    t, s : float
        Time [s] and path parameter.
    kind : EventKind
    source : str
        ``"dk"``, ``"ik"``, ``"dk+ik"`` or ``"stationary"``: which test found it.
    contact : str
        ``"crossing"`` (sign change), ``"touching"`` (zero without sign change) or
        ``"approach"`` (asymptotic approach to a stationary point).
    x : ndarray, shape (n,)
    theta_a : ndarray, shape (n,)
    null_vector : ndarray, shape (n+1,)
        n(q) at the event (not normalised).
    dx, dtheta_a : ndarray, shape (n,)
        Output and active-joint velocities at the event.
    dk_measure, ik_measure : float
        det D_x f / prod |rows| and v0 / prod |rows of D_q h| at the event.
    """

    t: float
    s: float
    kind: EventKind
    source: str
    contact: str
    x: np.ndarray
    theta_a: np.ndarray
    null_vector: np.ndarray
    dx: np.ndarray
    dtheta_a: np.ndarray
    dk_measure: float
    ik_measure: float

    def to_dict(self) -> dict:
        return {
            "t": self.t,
            "s": self.s,
            "kind": self.kind.value,
            "source": self.source,
            "contact": self.contact,
            "x": self.x.tolist(),
            "theta_a": self.theta_a.tolist(),
            "null_vector": self.null_vector.tolist(),
            "dx": self.dx.tolist(),
            "dtheta_a": self.dtheta_a.tolist(),
            "dk_measure": self.dk_measure,
            "ik_measure": self.ik_measure,
        }


def _measures(mech: Mechanism, path: Path, q: jax.Array) -> jax.Array:
    """[dk_measure, ik_measure, joint_share] at q; each dimensionless.

    joint_share = |v_1..n|^2 / (|v_1..n|^2 + |g'|^2 v0^2) in [0, 1] vanishes exactly where
    the active joints stand still while the output moves (dual self-motion).
    """
    d_q_h = augmented_jacobian(mech, path, q)
    null = null_vector_from_jacobian(d_q_h)
    tiny = jnp.finfo(q.dtype).tiny
    x = path.point(q[0])
    joints = jnp.sum(null[1:] ** 2)
    output = jnp.sum(path.tangent(q[0]) ** 2) * null[0] ** 2
    return jnp.stack(
        [
            dk_measure(output_jacobian(mech, x, q[1:])),
            null[0] / jnp.maximum(row_scale(d_q_h), tiny),
            joints / jnp.maximum(joints + output, tiny),
        ]
    )


@partial(jax.jit, static_argnames=("correction_iterations",))
def _probe(mech, path, law, q_base, tau, correction_iterations):
    """Dense output at q_base + tau: state, measures and their time derivatives."""
    q = rk4_step(mech, path, law, q_base, tau)
    if correction_iterations:
        q = project_to_closure(mech, path, q, correction_iterations)
    dq = velocity(mech, path, law, q)
    values, rates = jax.jvp(partial(_measures, mech, path), (q,), (dq,))
    null = null_vector_from_jacobian(augmented_jacobian(mech, path, q))
    scale = row_scale(augmented_jacobian(mech, path, q))
    return q, dq, values, rates, null, null / jnp.maximum(scale, jnp.finfo(q.dtype).tiny)


class _DenseOutput:
    """q(t) between samples: one RK4 step from the nearest sample."""

    def __init__(self, mech, path, law, t, q, correction_iterations):
        self.args = (mech, path, law)
        self.t = t
        self.q = q
        self.correction_iterations = correction_iterations

    def probe(self, time: float):
        k = int(np.clip(np.rint((time - self.t[0]) / (self.t[1] - self.t[0])), 0, len(self.t) - 1))
        out = _probe(*self.args, jnp.asarray(self.q[k]), jnp.asarray(time - self.t[k]), self.correction_iterations)
        return [np.asarray(v) for v in out]

    def value(self, time: float, index: int, derivative: bool) -> float:
        _, _, values, rates, _, _ = self.probe(time)
        return float(rates[index] if derivative else values[index])


def _root(func, lo: float, hi: float, tol: float) -> float | None:
    f_lo, f_hi = func(lo), func(hi)
    if f_lo == 0.0:
        return lo
    if f_hi == 0.0:
        return hi
    if np.sign(f_lo) == np.sign(f_hi):
        return None
    return float(brentq(func, lo, hi, xtol=tol, rtol=4 * np.finfo(float).eps))


def _candidates(values: np.ndarray, screen: float) -> list[tuple[str, int]]:
    """('crossing', k) for a sign change in [k, k+1], ('touching', k) for a small local min of |values| at k."""
    out = []
    sign = np.sign(values)
    for k in np.nonzero(sign[:-1] * sign[1:] < 0)[0]:
        out.append(("crossing", int(k)))
    mag = np.abs(values)
    inner = np.arange(1, len(values) - 1)
    is_min = (mag[inner] <= mag[inner - 1]) & (mag[inner] < mag[inner + 1]) & (mag[inner] < screen)
    same_sign = (sign[inner - 1] == sign[inner]) & (sign[inner + 1] == sign[inner]) & (sign[inner] != 0)
    for k in inner[is_min & same_sign]:
        out.append(("touching", int(k)))
    exact = np.nonzero(sign == 0)[0]
    for k in exact[(exact > 0) & (exact < len(values) - 1)]:
        out.append(("crossing", int(k)))
    return out


def find_events(
    mech: Mechanism,
    path: Path,
    law: TimeLaw,
    t: np.ndarray,
    q: np.ndarray,
    *,
    measures: dict[str, np.ndarray],
    stationary_index: int | None = None,
    correction_iterations: int = 1,
    options: EventOptions = EventOptions(),
) -> list[Event]:
    """Locate and classify the singularity events of a sampled trajectory.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times [s], uniformly spaced.
    q : ndarray, shape (N, n+1)
        Samples of [s, theta_a].
    measures : dict
        ``dk_measure`` (N,) and ``ik_measure`` (N,) at the samples (normalised
        determinants, see :func:`scpm.sc.nullspace.dk_measure`).
    stationary_index : int, optional
        Sample at which the integrator detected the approach to a stationary point.

    Returns
    -------
    list of Event, in time order.
    """
    if len(t) < 3:
        return []
    dense = _DenseOutput(mech, path, law, np.asarray(t), np.asarray(q), correction_iterations)
    step = float(t[1] - t[0])
    tol = options.time_tol
    found: list[tuple[float, str, str]] = []
    for index, (source, series) in enumerate((("dk", measures["dk_measure"]), ("ik", measures["ik_measure"]))):
        for contact, k in _candidates(np.asarray(series), options.screen):
            if contact == "crossing":
                lo, hi = t[k], t[min(k + 1, len(t) - 1)]
                if series[k] == 0.0:
                    time = float(t[k])
                else:
                    time = _root(lambda u: dense.value(u, index, False), lo, hi, tol)
            else:
                lo, hi = t[k - 1], t[k + 1]
                time = _root(lambda u: dense.value(u, index, True), lo, hi, tol)
                if time is None or abs(dense.value(time, index, False)) > options.singular_tol:
                    continue
            if time is None:
                continue
            if source == "dk":
                # A dual self-motion is where the active joints stand still: a simple zero of
                # joint_share, located far more sharply than a high-order zero of det D_x f.
                near = _root(lambda u: dense.value(u, 2, True), max(t[0], time - step), min(t[-1], time + step), tol)
                if near is not None and dense.value(near, 2, False) <= options.zero_tol**2:
                    time = near
            found.append((time, source, contact))

    found.sort()
    merged: list[tuple[float, str, str]] = []
    for time, source, contact in found:
        if merged and abs(time - merged[-1][0]) <= 1e3 * max(tol, 1e-9) and merged[-1][1] != source:
            prev = merged[-1]
            keep = time if source == "ik" else prev[0]  # IK zeros are simple: locate there
            merged[-1] = (keep, "dk+ik", prev[2] if prev[2] == contact else "crossing")
        elif not (merged and abs(time - merged[-1][0]) <= 1e3 * max(tol, 1e-9)):
            merged.append((time, source, contact))

    events = [_classify(dense, time, source, contact, options) for time, source, contact in merged]
    if stationary_index is not None:
        events.append(_classify(dense, float(t[stationary_index]), "stationary", "approach", options))
    return sorted(events, key=lambda e: e.t)


def _classify(dense: _DenseOutput, time: float, source: str, contact: str, options: EventOptions) -> Event:
    q, dq, values, _, null, nu = dense.probe(time)
    mech, path, _ = dense.args
    zero = np.abs(nu) <= options.zero_tol
    dk_singular = abs(values[0]) <= options.singular_tol or source in ("dk", "dk+ik")
    ik_singular = abs(values[1]) <= options.singular_tol or source in ("ik", "dk+ik")
    if np.all(zero):
        kind = EventKind.STATIONARY_POINT
    elif ik_singular and dk_singular:
        kind = EventKind.IK_DK_SIMULTANEOUS
    elif ik_singular:
        kind = EventKind.TRIVIAL_SELF_MOTION
    elif np.all(zero[1:]):
        kind = EventKind.DUAL_SELF_MOTION
    else:
        kind = EventKind.DK_MASKED
    g_prime = np.asarray(path.tangent(jnp.asarray(q[0])))
    return Event(
        t=float(time),
        s=float(q[0]),
        kind=kind,
        source=source,
        contact=contact,
        x=np.asarray(path.point(jnp.asarray(q[0]))),
        theta_a=q[1:].copy(),
        null_vector=null,
        dx=g_prime * dq[0],
        dtheta_a=dq[1:].copy(),
        dk_measure=float(values[0]),
        ik_measure=float(values[1]),
    )
