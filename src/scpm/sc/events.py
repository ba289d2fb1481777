"""Singularity events along an SC trajectory: location and classification.

Events are the zero crossings and touchings (zeros without a sign change, such as the
fourth-order zero of det D_x f at the five-bar's coincident elbows) of

* det D_x f, the direct-kinematics (DK) determinant, and
* det D_theta f = v0, the inverse-kinematics (IK) determinant,

plus the approach to a stationary point (n(q) -> 0). Candidates are screened on the
samples, then located by bisection on a dense output (one RK4 step of the SC flow from
the nearest sample, projected onto h(q) = 0), compiled and batched over all candidates.
A crossing is the root of the (normalised) determinant; a touching is the root of its
time derivative, kept only where the determinant reaches zero there.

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

from scpm._arrays import device_array
from scpm._cache import cached_jit
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.sc.integrator import project_to_closure, rk4_step, velocity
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
    dynamics : dict, optional
        Torque verdict of a DK event (see :func:`scpm.dynamics.analysis.torque_verdicts`).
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
    dynamics: dict | None = None

    def to_dict(self) -> dict:
        """Plain JSON types; a DK event analysed for torque adds ``consistency_residual``,
        ``kernel``, ``cond_dk`` and the torque verdict's fields (``torque_verdict``,
        ``det_order``, ``numerator_order``, ``blowup_exponent``, ...)."""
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
            **(self.dynamics or {}),
        }


def event_measures(mech: Mechanism, path: Path, q: jax.Array) -> jax.Array:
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


def _state_at(mech, path, law, samples, t0, step, time, correction_iterations):
    """Dense output: q(time) by one RK4 step from the nearest sample, projected onto h = 0."""
    k = jnp.clip(jnp.round((time - t0) / step).astype(int), 0, samples.shape[0] - 1)
    q = rk4_step(mech, path, law, samples[k], time - (t0 + k * step))
    if correction_iterations:
        q = project_to_closure(mech, path, q, correction_iterations)
    return q


def _describe_one(mech, path, law, samples, t0, step, time, correction_iterations):
    q = _state_at(mech, path, law, samples, t0, step, time, correction_iterations)
    dq = velocity(mech, path, law, q)
    values, rates = jax.jvp(partial(event_measures, mech, path), (q,), (dq,))
    d_q_h = augmented_jacobian(mech, path, q)
    null = null_vector_from_jacobian(d_q_h)
    normalized = null / jnp.maximum(row_scale(d_q_h), jnp.finfo(q.dtype).tiny)
    return {
        "q": q,
        "dq": dq,
        "x": path.point(q[0]),
        "dx": path.tangent(q[0]) * dq[0],
        "values": values,
        "rates": rates,
        "null": null,
        "normalized": normalized,
    }


def locate_one(mech, path, law, samples, t0, step, lo, hi, which, derivative, iterations, correction_iterations):
    """Bisect for a sign change of measure ``which`` (or its rate) in [lo, hi], then describe the state there.

    One loop evaluates the dense output once per pass: pass 0 at lo, passes
    1..iterations at the bracket's midpoint, the last pass at the final midpoint, whose
    description is returned. With ``iterations = 0`` and lo = hi it only describes the
    state at lo. The heavy description is thus traced once per process.
    """
    # jit-wrapped so that eval_shape and the loop body share one trace of the description
    describe = jax.jit(partial(_describe_one, mech, path, law, samples, t0, step, correction_iterations=correction_iterations))

    def body(k, carry):
        lo, hi, f_lo, _ = carry
        mid = 0.5 * (lo + hi)
        d = describe(jnp.where(k == 0, lo, mid))
        f = jnp.where(derivative, d["rates"][which], d["values"][which])
        bisecting = (k > 0) & (k <= iterations)
        same = jnp.sign(f) == jnp.sign(f_lo)
        lo = jnp.where(bisecting & same, mid, lo)
        hi = jnp.where(bisecting & ~same, mid, hi)
        f_lo = jnp.where(k == 0, f, jnp.where(bisecting & same, f, f_lo))
        return lo, hi, f_lo, d

    blank = jax.tree_util.tree_map(jnp.zeros_like, jax.eval_shape(describe, lo))
    lo, hi, _, described = jax.lax.fori_loop(0, iterations + 2, body, (lo, hi, jnp.zeros_like(lo), blank))
    return 0.5 * (lo + hi), described


@cached_jit(static_argnames=("correction_iterations",))
def _locate(mech, path, law, samples, t0, step, lo, hi, which, derivative, iterations, correction_iterations):
    one = partial(locate_one, mech, path, law, samples, t0, step, correction_iterations=correction_iterations)
    return jax.vmap(one, in_axes=(0, 0, 0, 0, None))(lo, hi, which, derivative, iterations)


class DenseOutput:
    """Batched evaluation of the SC flow between samples, compiled once per model."""

    def __init__(self, mech, path, law, t, q, correction_iterations, time_tol):
        step = float(t[1] - t[0])
        self.args = (mech, path, law, device_array(q), device_array(float(t[0])), device_array(step))
        self.correction_iterations = correction_iterations
        # Brackets are at most two steps wide; a fixed count compiles once per step size.
        self.iterations = int(np.ceil(np.log2(2.0 * step / time_tol))) + 1

    _CHUNK = 64  # one batch shape, so each compiled function is traced and compiled once

    def _chunked(self, func, *columns: np.ndarray) -> list:
        size = len(columns[0])
        outputs = []
        for start in range(0, size, self._CHUNK):
            part = [c[start : start + self._CHUNK] for c in columns]
            pad = self._CHUNK - len(part[0])
            part = [np.concatenate([c, np.repeat(c[-1:], pad, axis=0)]) for c in part]
            outputs.append((func(*(device_array(c) for c in part)), len(part[0]) - pad))
        return outputs

    def _run(self, lo, hi, which, derivative, iterations: int):
        chunks = self._chunked(
            lambda *cols: _locate(*self.args, *cols, device_array(iterations), correction_iterations=self.correction_iterations),
            np.asarray(lo, dtype=float),
            np.asarray(hi, dtype=float),
            np.asarray(which, dtype=int),
            np.asarray(derivative, dtype=bool),
        )
        times = np.concatenate([np.asarray(out[0])[:used] for out, used in chunks])
        described = {k: np.concatenate([np.asarray(out[1][k])[:used] for out, used in chunks]) for k in chunks[0][0][1]}
        return times, described

    def describe(self, times) -> dict[str, np.ndarray]:
        """State, measures, rates and null vectors at each time; arrays of leading size len(times)."""
        times = np.asarray(times, dtype=float)
        zeros = np.zeros(len(times), dtype=int)
        return self._run(times, times, zeros, zeros.astype(bool), 0)[1]

    def roots(self, lo, hi, which, derivative) -> np.ndarray:
        """Bisection for sign changes of measure ``which`` (or its rate) in [lo, hi]; NaN where none."""
        lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
        if lo.size == 0:
            return lo
        which, derivative = np.asarray(which, dtype=int), np.asarray(derivative, dtype=bool)
        ends = self.describe(np.concatenate([lo, hi]))
        rows = np.arange(2 * lo.size)
        both = np.concatenate([which, which])
        f = np.where(np.concatenate([derivative, derivative]), ends["rates"][rows, both], ends["values"][rows, both])
        bracketed = np.sign(f[: lo.size]) * np.sign(f[lo.size :]) <= 0
        found, _ = self._run(lo, hi, which, derivative, self.iterations)
        return np.where(bracketed, found, np.nan)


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
    t = np.asarray(t, dtype=float)
    dense = DenseOutput(mech, path, law, t, q, correction_iterations, options.time_tol)
    step = float(t[1] - t[0])
    tol = options.time_tol

    lo, hi, which, derivative, sources, contacts = [], [], [], [], [], []
    for index, source in ((0, "dk"), (1, "ik")):
        for contact, k in _candidates(np.asarray(measures[f"{source}_measure"]), options.screen):
            lo.append(t[k] if contact == "crossing" else t[k - 1])
            hi.append(t[min(k + 1, len(t) - 1)])
            which.append(index)
            derivative.append(contact == "touching")
            sources.append(source)
            contacts.append(contact)
    times = dense.roots(lo, hi, which, derivative)
    keep = np.isfinite(times)
    located = np.nonzero(keep)[0]
    if located.size:
        # A touching is an extremum of the determinant: an event only where it reaches zero.
        at = dense.describe(times[located])["values"][np.arange(located.size), np.asarray(which)[located]]
        keep[located[np.asarray(derivative)[located] & (np.abs(at) > options.singular_tol)]] = False
    found = [(float(times[i]), sources[i], contacts[i]) for i in np.nonzero(keep)[0]]

    # A dual self-motion is where the active joints stand still: a simple zero of
    # joint_share, located far more sharply than a high-order zero of det D_x f.
    dk_found = [i for i, f in enumerate(found) if f[1] == "dk"]
    if dk_found:
        centre = np.array([found[i][0] for i in dk_found])
        near = dense.roots(
            np.maximum(t[0], centre - step),
            np.minimum(t[-1], centre + step),
            np.full(len(dk_found), 2),
            np.ones(len(dk_found), bool),
        )
        ok = np.isfinite(near)
        if ok.any():
            share = dense.describe(near[ok])["values"][:, 2]
            for i, time, value in zip(np.asarray(dk_found)[ok], near[ok], share):
                if value <= options.zero_tol**2:
                    found[i] = (float(time), found[i][1], found[i][2])

    found.sort()
    merged: list[tuple[float, str, str]] = []
    window = max(1e3 * tol, 1e-9)
    for time, source, contact in found:
        if merged and abs(time - merged[-1][0]) <= window:
            prev_time, prev_source, prev_contact = merged[-1]
            if prev_source != source:
                keep_time = time if source == "ik" else prev_time  # IK zeros are simple: locate there
                merged[-1] = (keep_time, "dk+ik", prev_contact if prev_contact == contact else "crossing")
            continue
        merged.append((time, source, contact))
    if stationary_index is not None:
        merged.append((float(t[stationary_index]), "stationary", "approach"))
    if not merged:
        return []
    described = dense.describe([m[0] for m in merged])
    events = [_classify(described, i, m, options) for i, m in enumerate(merged)]
    return sorted(events, key=lambda e: e.t)


def _classify(described: dict, i: int, found: tuple[float, str, str], options: EventOptions) -> Event:
    time, source, contact = found
    q, dq, values, null, nu = (described[k][i] for k in ("q", "dq", "values", "null", "normalized"))
    x, dx = described["x"][i], described["dx"][i]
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
    return Event(
        t=float(time),
        s=float(q[0]),
        kind=kind,
        source=source,
        contact=contact,
        x=x.copy(),
        theta_a=q[1:].copy(),
        null_vector=null.copy(),
        dx=dx.copy(),
        dtheta_a=dq[1:].copy(),
        dk_measure=float(values[0]),
        ik_measure=float(values[1]),
    )
