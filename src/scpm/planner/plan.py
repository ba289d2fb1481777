"""The planner: time laws through DK singularities with bounded torque.

``plan_time_law`` runs the user's motion, finds its DK singularities whose torque is
infeasible, and for each one

1. traces the SC path q(sigma) through it (dq/dsigma = sign n(q), sigma = 0 at the
   singularity, on a mesh graded towards it) up to the neighbouring events;
2. evaluates the torque decomposition r = b' R1 + b^2 R2 + R0, tau = b' P1 + b^2 P2 + P0
   (``scpm.planner.consistency``) on that mesh and solves the consistency ODE
   u_sigma = -2 sign (u B + C) / A (u = b^2) as u = u* phi_h + phi_p, by Simpson's
   rule on the mesh (phi_h = exp of the integral of the rate);
3. scans the crossing value u* (the crossing speed |x'| = sqrt(u*) |v0| |g'|) and the
   blend zones back to the user's law, evaluating every candidate
   :class:`~scpm.planner.timelaw.PlannedLaw` by automatic differentiation (b and b'
   along the path) and the decomposition: the feasible crossing speeds are those
   whose torques and active-joint speeds stay within the limits everywhere;
   the planned stretch of a side is the blend's [sigma_0, 0] or [0, sigma_3] and u
   must be positive only there, so the stretch may end before u turns non-positive:
   besides blends over most of the traced stretch the scan offers short ones, with
   outer edges at 8 % down to 0.1 % of each side (where gravity's component along
   the kernel is large, |u_sigma| = 2 |C / A| is large and u reaches zero a short way
   from the crossing, as on the HEXA); beyond sigma_0 and sigma_3 the user's law and
   its torques apply, and are checked;
4. picks the requested crossing speed, or the one with the largest torque margin.

The planned law then runs through ``scpm.simulate`` and ``with_dynamics`` unchanged,
and its torques are checked on the trajectory and on a 1e-4 s grid around each crossing.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from scpm._arrays import device_array
from scpm._cache import cached_jit
from scpm.dynamics.analysis import trajectory_dynamics, with_dynamics
from scpm.dynamics.singular_limit import TorqueVerdict
from scpm.mechanisms.base import Mechanism
from scpm.mechanisms.inertia import DynamicParameters
from scpm.paths import Path
from scpm.planner.consistency import torque_parts_batch
from scpm.planner.timelaw import PlannedLaw
from scpm.sc.dense import DenseOutput
from scpm.sc.events import Event, EventOptions
from scpm.sc.integrator import SimulationResult, integrate
from scpm.sc.nullspace import null_vector
from scpm.sc.simulate import simulate
from scpm.sc.timelaw import NaturalMotion, TimeLaw

FINE_STEP = 1e-4
"""Time step [s] of the grid on which torques are checked around each crossing."""

_ZONES = (0.01, 0.1, 1.0)  # outer ends of the mesh zones, as fractions of the traced length
_MIN_A = 0.05  # |A| / |A at the crossing| below which the consistency ODE is too stiff to use
_MIN_PROGRESS = 0.2  # c . n / |n| below which xi no longer tracks the motion
# outer edges of the short blends, fractions of each side: dense, as the best edge is where u
# has come back to the user's u^2 (a gentle blend), which moves with the crossing speed
_SHORT_REACH = (0.08, 0.06, 0.045, 0.035, 0.025, 0.02, 0.015, 0.01, 7e-3, 5e-3, 3e-3, 2e-3, 1e-3)


@dataclasses.dataclass(frozen=True)
class Limits:
    """Actuator limits.

    Attributes
    ----------
    torque : ndarray, shape (n,)
        |tau_i| bound per actuator [N m for revolute actuators].
    joint_speed : ndarray, shape (n,), optional
        |theta_ai'| bound per actuator [rad/s].
    """

    torque: np.ndarray
    joint_speed: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class PlanOptions:
    """Planner settings.

    Attributes
    ----------
    crossing_speed : float, optional
        Requested output speed |x'| = |g'| |s'| at every planned crossing [path units/s];
        by default the feasible speed with the largest torque margin.
    speeds : int
        Crossing speeds scanned, log-spaced over ``speed_range`` times the user's own
        crossing speed.
    speed_range : (float, float)
    gate_radius : float
        Distance from the tabulated path within which the planned law applies.
    steps_per_zone : int
        Half-steps of the path mesh per zone (three zones graded towards the
        singularity); even.
    fine_half_width : float
        Half-width [s] of the 1e-4 s grid checked around each crossing.
    """

    crossing_speed: float | None = None
    speeds: int = 48
    speed_range: tuple[float, float] = (1e-3, 4.0)
    gate_radius: float = 0.05
    steps_per_zone: int = 512
    fine_half_width: float = 0.05


@dataclasses.dataclass(frozen=True)
class WindowReport:
    """What the planner found at one DK singularity.

    Attributes
    ----------
    event : Event
        The singularity in the user's motion.
    feasible : bool
    reason : str
        Why not, when not feasible.
    user_speed : float
        The user's crossing speed |x'| [path units/s].
    slowest, fastest : float
        Slowest and fastest feasible crossing speeds on the scan (NaN when none).
    speed : float
        The chosen crossing speed (NaN when none).
    peak_ratio : float
        max |tau_i| / limit_i of the chosen law over the planned stretch.
    sigma_range : (float, float)
        The planned stretch [sigma_0, sigma_3] (the chosen blends' outer edges) in sigma
        (natural-motion time) from the singularity; the traced extent when not feasible.
    traced_range : (float, float)
        Extent of the traced path in sigma: the planned stretch lies inside it.
    speeds, ratios : ndarray
        The scanned crossing speeds and their peak torque ratios (inf where a speed
        limit fails, or where u = b^2 > 0 fails on the planned stretch of every blend
        offered for a side).
    """

    event: Event
    feasible: bool
    reason: str
    user_speed: float
    slowest: float = float("nan")
    fastest: float = float("nan")
    speed: float = float("nan")
    peak_ratio: float = float("nan")
    sigma_range: tuple[float, float] = (float("nan"), float("nan"))
    traced_range: tuple[float, float] = (float("nan"), float("nan"))
    speeds: np.ndarray | None = None
    ratios: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class PlanResult:
    """The planner's answer.

    Attributes
    ----------
    feasible : bool
        A time law within the limits was found and verified.
    reason : str
        One line: why not, when not feasible; a summary otherwise.
    user : SimulationResult
        The user's motion, with torques.
    planned : SimulationResult or None
        The planned motion, with torques (``None`` when infeasible).
    law : PlannedLaw or None
    windows : list of WindowReport
    fine : list of dict
        Per planned crossing: ``t_user``, ``tau_user`` and ``t_planned``, ``tau_planned``,
        ``q_planned``: the 1e-4 s grids around the crossing, time-major.
    """

    feasible: bool
    reason: str
    user: SimulationResult
    planned: SimulationResult | None
    law: PlannedLaw | None
    windows: list
    fine: list


# -- compiled pieces ----------------------------------------------------------------
@cached_jit
def _law_rates(law: PlannedLaw, mech: Mechanism, path: Path, q):
    """b and b' = b (D_q b . n) for a batch of laws (leading axis) at q, shape (N, n+1): (L, N) each."""

    def one(law, q):
        def rate(u):
            return law.b(u, null_vector(mech, path, u), path.tangent(u[0]))

        null = null_vector(mech, path, q)
        b, db = jax.jvp(rate, (q,), (null,))
        return b, b * db

    return jax.vmap(lambda lw: jax.vmap(lambda u: one(lw, u))(q))(law)


@cached_jit
def _user_rates(law: TimeLaw, mech: Mechanism, path: Path, q):
    """The user's b and d b / d sigma along +n at q, shape (N, n+1)."""

    def one(q):
        def rate(u):
            return law.b(u, null_vector(mech, path, u), path.tangent(u[0]))

        return jax.jvp(rate, (q,), (null_vector(mech, path, q),))

    return jax.vmap(one)(q)


# -- tracing and the consistency ODE -------------------------------------------------
def _trace(mech, path, q_c, sign, length, steps, correction_iterations):
    """Samples of the SC path from q_c over sigma in [0, length] along sign n: (sigma (M,), q (M, n+1)).

    Three zones, graded towards q_c, of ``steps`` RK4 half-steps each; every zone
    boundary falls on an even sample, so even samples are Simpson nodes and odd ones
    midpoints.
    """
    law = NaturalMotion(b0=device_array(float(sign)))
    q, sigma0, qs, sigmas = device_array(q_c), 0.0, [np.asarray(q_c)[None]], [np.zeros(1)]
    for start, end in zip((0.0,) + _ZONES[:-1], _ZONES):
        h = (end - start) * length / steps
        out, _, _ = integrate(
            mech,
            path,
            law,
            q,
            device_array(h),
            n_steps=steps,
            correction_iterations=correction_iterations,
            stop_at_stationary=False,
        )
        out = np.asarray(out)
        qs.append(out[1:])
        sigmas.append(sigma0 + h * np.arange(1, steps + 1))
        sigma0 += h * steps
        q = device_array(out[-1])
    return np.concatenate(sigmas), np.concatenate(qs)


def _simpson_cumulative(sigma: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Integral of ``values`` from sigma[0] to every even sample (Simpson panels), shape (M // 2 + 1,)."""
    h = sigma[2::2] - sigma[:-2:2]
    panels = h / 6.0 * (values[:-2:2] + 4.0 * values[1::2] + values[2::2])
    return np.concatenate([[0.0], np.cumsum(panels)])


def _half_panels(sigma: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Integral of ``values`` from each even sample to the next midpoint (the quadratic through the panel)."""
    h = sigma[2::2] - sigma[:-2:2]
    return h / 24.0 * (5.0 * values[:-2:2] + 8.0 * values[1::2] - values[2::2])


def _solve_side(sigma, parts, sign, side):
    """phi_h, phi_p and their sigma-derivatives at every sample of one side; the usable length.

    ``sigma`` is the tracing distance (>= 0) from the singularity, ``side`` -1 when it
    runs against the motion; the derivatives returned are along the motion.

    Returns a dict of arrays of shape (M,) and ``valid`` (int): the samples [0, valid)
    where the ODE is usable (A away from zero, xi tracking the motion, finite values).
    """
    a_signed = sign * parts["A"]
    rate = -2.0 * parts["B"] / a_signed  # d ln phi_h / d sigma
    forcing = -2.0 * parts["C"] / a_signed
    usable = (np.abs(parts["A"]) >= _MIN_A * abs(parts["A"][0])) & np.isfinite(rate) & np.isfinite(forcing)
    usable &= parts["progress"] >= _MIN_PROGRESS
    valid = len(sigma) if usable.all() else int(np.argmin(usable))
    m = valid if valid % 2 == 1 else valid - 1  # odd: the last kept sample is a Simpson node
    if m < 3:
        return {"count": 0}
    sig, r, f = sigma[:m], side * rate[:m], side * forcing[:m]  # d/d(tracing distance)
    log_h_nodes = _simpson_cumulative(sig, r)
    log_h_mid = log_h_nodes[:-1] + _half_panels(sig, r)
    log_h = np.empty(m)
    log_h[0::2], log_h[1::2] = log_h_nodes, log_h_mid
    phi_h = np.exp(log_h)
    g = f / phi_h
    int_nodes = _simpson_cumulative(sig, g)
    int_mid = int_nodes[:-1] + _half_panels(sig, g)
    integral = np.empty(m)
    integral[0::2], integral[1::2] = int_nodes, int_mid
    phi_p = phi_h * integral
    return {
        "phi_h": phi_h,
        "phi_p": phi_p,
        "dphi_h": rate[:m] * phi_h,
        "dphi_p": rate[:m] * phi_p + forcing[:m],
        "count": m,
    }


def _sigma_of_user(result: SimulationResult) -> np.ndarray:
    """sigma(t) of the user's motion: the integral of |b| dt (trapezoid), shape (N,)."""
    b = np.abs(result["b"])
    return np.concatenate([[0.0], np.cumsum(0.5 * (b[1:] + b[:-1]) * np.diff(result.t))])


class _Unusable(Exception):
    """The consistency ODE cannot be used at this singularity (the message says why)."""


class _Window:
    """The traced path, its decomposition and the ODE solutions around one DK event."""

    def __init__(self, mech, params, path, user_law, event, sign, lengths, options, correction_iterations, b_ref=1.0):
        self.event = event
        # the decomposition taken at rates near the user's: at the singular sample P0 is
        # amplified by 1 / sigma_min, and P2 at b = 1 would keep only the digits of P0
        # that survive a subtraction, for b of 1e4 (the HEXA's natural-motion units)
        b_ref = b_ref if np.isfinite(b_ref) and b_ref > 0.0 else 1.0
        rate_scale = device_array([b_ref, b_ref**2])
        q_c = np.concatenate([[event.s], event.theta_a])
        null_c = np.asarray(event.null_vector)
        self.sign = sign  # of b: the user's direction of motion along n
        self.q_c = q_c
        self.direction = self.sign * null_c / np.linalg.norm(null_c)
        sides = []
        for side, length in zip((-1.0, 1.0), lengths):
            sigma, q = _trace(mech, path, q_c, side * self.sign, length, options.steps_per_zone, correction_iterations)
            parts = {k: np.asarray(v) for k, v in torque_parts_batch(mech, params, path, device_array(q), rate_scale).items()}
            moving = side * self.sign * parts["null"]  # dq/dsigma along this side's tracing direction
            parts["progress"] = side * (moving @ self.direction) / np.linalg.norm(moving, axis=1)
            sol = _solve_side(sigma, parts, self.sign, side)
            m = sol["count"]
            if m == 0:
                raise _Unusable(f"the consistency ODE is unusable right next to the singularity (t^T R1 = {parts['A'][0]:.3g})")
            sides.append(
                {
                    "sigma": side * sigma[:m],
                    "q": q[:m],
                    "parts": {k: v[:m] for k, v in parts.items()},
                    **{k: sol[k] for k in ("phi_h", "phi_p", "dphi_h", "dphi_p")},
                }
            )
        # one increasing sequence in sigma: the backward side reversed, then the forward side
        back, ahead = sides
        order = lambda key: np.concatenate([back[key][::-1], ahead[key][1:]])  # noqa: E731
        self.sigma = order("sigma")
        self.q = order("q")
        self.parts = {k: np.concatenate([back["parts"][k][::-1], ahead["parts"][k][1:]]) for k in back["parts"]}
        self.phi_h, self.phi_p = order("phi_h"), order("phi_p")
        # d/dsigma on the backward side: its tracing ran with -sigma
        self.dphi_h = np.concatenate([back["dphi_h"][::-1], ahead["dphi_h"][1:]])
        self.dphi_p = np.concatenate([back["dphi_p"][::-1], ahead["dphi_p"][1:]])
        self.centre = len(back["sigma"]) - 1
        nodes = np.zeros(len(self.sigma), bool)
        nodes[self.centre % 2 :: 2] = True
        self.nodes = nodes
        n_sample = self.parts["null"] * self.sign  # dq/dsigma
        self.xi = (self.q - q_c) @ self.direction
        self.dxi = n_sample @ self.direction  # dxi/dsigma
        self.dq_dxi = n_sample / self.dxi[:, None]
        b_user, db_user = _user_rates(user_law, mech, path, device_array(self.q))
        self.b_user = np.asarray(b_user)
        self.db_user = np.asarray(db_user)  # d b_user / d sigma along +n
        tangent_c = np.linalg.norm(np.asarray(path.tangent(device_array(event.s))))
        self.speed_per_b = abs(null_c[0]) * tangent_c  # |x'| = |b| |v0| |g'| at the crossing
        self.user_speed = abs(self.b_user[self.centre]) * self.speed_per_b

    def law(self, user_law, u_star, blend, gate_radius) -> PlannedLaw:
        """A one-window PlannedLaw for crossing value u* and blend edges (sigma values, shape (4,))."""
        k = self.nodes
        u = u_star * self.phi_h[k] + self.phi_p[k]
        du = (u_star * self.dphi_h[k] + self.dphi_p[k]) / self.dxi[k]
        xi_blend = np.interp(blend, self.sigma, self.xi)
        return PlannedLaw(
            user=user_law,
            center=device_array(self.q_c[None]),
            direction=device_array(self.direction[None]),
            xi=device_array(self.xi[k][None]),
            u=device_array(u[None]),
            du=device_array(du[None]),
            q_nodes=device_array(self.q[k][None]),
            dq_nodes=device_array(self.dq_dxi[k][None]),
            blend=device_array(xi_blend[None]),
            sign=device_array([self.sign]),
            gate_radius=device_array(float(gate_radius)),
        )


def _stack(laws: list[PlannedLaw]) -> PlannedLaw:
    """Laws of equal shapes, stacked along a new leading axis (a batch for ``_law_rates``)."""
    return jax.tree_util.tree_map(lambda *leaves: jnp.stack(leaves), *laws)


def _merge(laws: list[PlannedLaw]) -> PlannedLaw:
    """One law with the windows of several one-window laws (same user law, same node count)."""
    fields = {f.name: getattr(laws[0], f.name) for f in dataclasses.fields(PlannedLaw)}
    for name in ("center", "direction", "xi", "u", "du", "q_nodes", "dq_nodes", "blend", "sign"):
        fields[name] = jnp.concatenate([getattr(law, name) for law in laws])
    return PlannedLaw(**fields)


def _blend_choices(window: _Window) -> list[np.ndarray]:
    """Candidate blend edges [sigma_0, sigma_1, sigma_2, sigma_3] inside the traced stretch.

    Long blends span most of the stretch (their outer edges at 100 %, 90 % or 75 % of
    each side); short ones end close to the crossing (outer edges at 8 % down to 0.1 %
    of each side, inside the mesh's finest zones), for singularities where u = u*
    phi_h + phi_p turns non-positive a short way from the crossing (a large kernel
    component of gravity, C / A, forces a large |u_sigma|). Each side takes its own
    best choice (its torques depend on its own blend only), so the symmetric list
    covers every pair.
    """
    lo, hi = window.sigma[0], window.sigma[-1]
    choices = []
    for outer in (0.0, 0.1, 0.25):
        for length in (0.15, 0.3, 0.5):
            s0, s3 = lo * (1.0 - outer), hi * (1.0 - outer)
            choices.append(np.array([s0, s0 * (1.0 - length), s3 * (1.0 - length), s3]))
    for reach in _SHORT_REACH:
        for length in (0.3, 0.6):
            s0, s3 = lo * reach, hi * reach
            choices.append(np.array([s0, s0 * (1.0 - length), s3 * (1.0 - length), s3]))
    return choices


def _evaluate(window, mech, path, user_law, u_stars, blends, gate_radius, limits):
    """Peak torque ratios of every (u*, blend) law at every traced sample.

    Outside a blend's outer edges [sigma_0, sigma_3] the law is the user's (W = 0 and
    dW = 0 there), so each group of blends (long, short) is evaluated by automatic
    differentiation only on the samples its widest member covers, and the user's
    torques fill the rest.

    Returns ratio (U, Bl, M) = max_i |tau_i| / limit_i, inf where a joint-speed limit
    is exceeded.
    """
    parts = window.parts

    def ratios(b, db, parts):
        tau = db[..., None] * parts["P1"] + b[..., None] ** 2 * parts["P2"] + parts["P0"]
        out = np.max(np.abs(tau) / limits.torque, axis=-1)
        if limits.joint_speed is not None:
            over = np.any(np.abs(b[..., None] * parts["null"][:, 1:]) > limits.joint_speed, axis=-1)
            out = np.where(over, np.inf, out)
        return out

    user = ratios(window.b_user, window.b_user * window.db_user, parts)  # b' = b db/dsigma
    ratio = np.broadcast_to(user, (len(u_stars), len(blends), len(window.sigma))).copy()
    n_long = len(blends) - 2 * len(_SHORT_REACH)
    for group in (range(n_long), range(n_long, len(blends))):
        group = list(group)
        lo = min(blends[j][0] for j in group)
        hi = max(blends[j][3] for j in group)
        # one sample beyond the widest edges on each side: those samples see the whole blend
        first = max(int(np.searchsorted(window.sigma, lo, side="right")) - 2, 0)
        last = min(int(np.searchsorted(window.sigma, hi, side="left")) + 2, len(window.sigma))
        keep = slice(first, last)
        laws = [window.law(user_law, u, blends[j], gate_radius) for u in u_stars for j in group]
        b, db = (np.asarray(v) for v in _law_rates(_stack(laws), mech, path, device_array(window.q[keep])))
        shape = (len(u_stars), len(group), last - first)
        ratio[:, group, keep] = ratios(b.reshape(shape), db.reshape(shape), {k: v[keep] for k, v in parts.items()})
    return ratio


def _u_positive(window, u_stars, blends):
    """Whether u = u* phi_h + phi_p > 0 on each side's planned stretch: (back, ahead), (U, Bl) each.

    The back side's stretch is [sigma_0, 0], the ahead side's [0, sigma_3] of each blend;
    beyond them the user's law applies and u is not used.
    """
    u = u_stars[:, None] * window.phi_h[None] + window.phi_p[None]  # (U, M)
    bad = ~(u > 0.0)
    sigma = window.sigma
    edges = np.array([[blend[0], blend[3]] for blend in blends])  # (Bl, 2)
    back_span = (sigma[None] >= edges[:, :1]) & (sigma[None] <= 0.0)  # (Bl, M)
    ahead_span = (sigma[None] <= edges[:, 1:]) & (sigma[None] >= 0.0)
    back = ~np.any(bad[:, None, :] & back_span[None], axis=-1)
    ahead = ~np.any(bad[:, None, :] & ahead_span[None], axis=-1)
    return back, ahead


def _scan_window(window, mech, path, user_law, limits, options, user_outside_ratio):
    """Feasible crossing speeds of one window; returns (report fields, best law or None)."""
    speeds = window.user_speed * np.geomspace(*options.speed_range, options.speeds)
    if options.crossing_speed is not None:
        speeds = np.unique(np.concatenate([speeds, [options.crossing_speed]]))
    u_stars = (speeds / window.speed_per_b) ** 2
    blends = _blend_choices(window)
    ratio = _evaluate(window, mech, path, user_law, u_stars, blends, options.gate_radius, limits)  # (U, Bl, M)
    back_ok, ahead_ok = _u_positive(window, u_stars, blends)
    centre = window.centre
    # each side's torque depends on its own blend only: choose the best blend per side;
    # a blend whose stretch has u <= 0 somewhere is infeasible for that u*
    back = np.where(back_ok, ratio[:, :, : centre + 1].max(axis=-1), np.inf)  # (U, Bl)
    ahead = np.where(ahead_ok, ratio[:, :, centre:].max(axis=-1), np.inf)
    best_back, best_ahead = back.argmin(axis=1), ahead.argmin(axis=1)
    own = np.maximum(back.min(axis=1), ahead.min(axis=1))
    peak = np.maximum(own, user_outside_ratio(blends, best_back, best_ahead))
    return speeds, u_stars, peak, own, blends, best_back, best_ahead


def plan_time_law(
    mech: Mechanism,
    params: DynamicParameters,
    path: Path,
    law: TimeLaw,
    q0,
    *,
    limits: Limits,
    duration: float,
    step: float = 0.01,
    correction_iterations: int = 1,
    event_options: EventOptions = EventOptions(),
    options: PlanOptions = PlanOptions(),
) -> PlanResult:
    """Plan a time law along the user's SC path that keeps the torques within ``limits``.

    Parameters
    ----------
    mech, params, path, law
        Mechanism, dynamic parameters, output path and the user's time law.
    q0 : array_like, shape (n+1,)
        Start [s, theta_a] on the closure.
    limits : Limits
    duration, step : float
        The user's time window and RK4 step [s]; the planned motion runs as long as it
        needs to cover the same stretch of path.

    Returns
    -------
    PlanResult
        ``feasible`` False (with ``reason``) when no time law of this form keeps the
        torques and joint speeds within the limits.
    """
    user = with_dynamics(
        simulate(
            mech,
            path,
            law,
            q0,
            duration=duration,
            step=step,
            correction_iterations=correction_iterations,
            event_options=event_options,
        ),
        mech,
        params,
        path,
        law,
    )
    limits = dataclasses.replace(limits, torque=np.broadcast_to(np.asarray(limits.torque, float), (mech.n,)))
    sigma_user = _sigma_of_user(user)
    user_ratio = np.max(np.abs(user["tau"]) / limits.torque, axis=1)
    # An undetermined verdict is planned like an infeasible one: never crossed unplanned.
    targets = [i for i, e in enumerate(user.events) if e.torque_verdict in (TorqueVerdict.INFEASIBLE, TorqueVerdict.UNDETERMINED)]

    def fail(reason, windows=()):
        return PlanResult(feasible=False, reason=reason, user=user, planned=None, law=None, windows=list(windows), fine=[])

    if not targets:
        worst = int(np.argmax(user_ratio))
        if user_ratio[worst] <= 1.0:
            return fail("no DK singularity with infeasible torque on the motion: nothing to plan")
        return fail(
            f"the user's time law needs |tau| = {user_ratio[worst]:.3g} x the limit at t = {user.t[worst]:.3f} s, away from any DK singularity"
        )

    reports, laws, planned_ranges, extra_time = [], [], [], 0.0
    for i in targets:
        event = user.events[i]
        if event.source != "dk":
            reports.append(
                WindowReport(
                    event, False, f"t = {event.t:.4f} s: an IK singularity at the same instant; not planned", float("nan")
                )
            )
            continue
        k_event = int(np.clip(np.searchsorted(user.t, event.t), 1, len(user.t) - 1))
        sigma_event = np.interp(event.t, user.t, sigma_user)
        times = [e.t for e in user.events if e is not event]
        before = max([t for t in times if t < event.t], default=user.t[0])
        after = min([t for t in times if t > event.t], default=user.t[-1])
        lengths = (sigma_event - np.interp(before, user.t, sigma_user), np.interp(after, user.t, sigma_user) - sigma_event)
        if min(lengths) <= 0.0:
            reports.append(
                WindowReport(event, False, f"t = {event.t:.4f} s: the singularity is at an end of the motion", float("nan"))
            )
            continue
        sign = float(np.sign(user["b"][k_event]) or 1.0)
        try:
            window = _Window(
                mech, params, path, law, event, sign, lengths, options, correction_iterations, abs(float(user["b"][k_event]))
            )
        except _Unusable as exc:
            reports.append(WindowReport(event, False, f"t = {event.t:.4f} s: {exc}", float("nan")))
            continue
        a_centre = window.parts["A"][window.centre]
        scale = np.max(np.abs([window.parts[k][window.centre] for k in ("A", "B", "C")]))
        if abs(a_centre) <= 1e-9 * max(scale, np.finfo(float).tiny):
            reports.append(
                WindowReport(
                    event,
                    False,
                    f"t = {event.t:.4f} s: t^T R1 = 0 at the crossing: the crossing speed is forced (u* = -C/B)",
                    window.user_speed,
                )
            )
            continue

        def outside(blends, best_back, best_ahead, window=window, sigma_event=sigma_event):
            """Peak torque ratio of the user's law beyond the chosen blends, per scanned speed."""
            offsets = sigma_user - sigma_event
            out = np.empty(len(best_back))
            for j, (bb, ba) in enumerate(zip(best_back, best_ahead)):
                keep = (offsets < blends[bb][0]) | (offsets > blends[ba][3])
                others = np.zeros(len(user.t), bool)
                for w in planned_ranges:
                    others |= w
                out[j] = np.max(user_ratio[keep & ~others], initial=0.0)
            return out

        speeds, u_stars, peak, own, blends, best_back, best_ahead = _scan_window(
            window, mech, path, law, limits, options, outside
        )
        feasible = peak <= 1.0
        sigma_range = (float(window.sigma[0]), float(window.sigma[-1]))
        if not feasible.any():
            j = int(np.argmin(peak))
            reports.append(
                WindowReport(
                    event,
                    False,
                    f"t = {event.t:.4f} s: no crossing speed in [{speeds[0]:.3g}, {speeds[-1]:.3g}] keeps the torques within the limits "
                    f"(least peak |tau|/limit {peak[j]:.3g} at {speeds[j]:.3g}/s)",
                    window.user_speed,
                    sigma_range=sigma_range,
                    traced_range=sigma_range,
                    speeds=speeds,
                    ratios=peak,
                )
            )
            continue
        if options.crossing_speed is not None:
            j = int(np.argmin(np.abs(speeds - options.crossing_speed)))
            if not feasible[j]:
                reports.append(
                    WindowReport(
                        event,
                        False,
                        f"t = {event.t:.4f} s: crossing speed {options.crossing_speed:.3g}/s exceeds the limits "
                        f"(peak |tau|/limit {peak[j]:.3g}); feasible: {speeds[feasible].min():.3g} to {speeds[feasible].max():.3g}/s",
                        window.user_speed,
                        slowest=float(speeds[feasible].min()),
                        fastest=float(speeds[feasible].max()),
                        sigma_range=sigma_range,
                        traced_range=sigma_range,
                        speeds=speeds,
                        ratios=peak,
                    )
                )
                continue
        else:
            j = int(np.argmin(np.where(feasible, own, np.inf)))  # the largest margin on the planned stretch
        blend = np.array([blends[best_back[j]][0], blends[best_back[j]][1], blends[best_ahead[j]][2], blends[best_ahead[j]][3]])
        chosen = window.law(law, u_stars[j], blend, options.gate_radius)
        laws.append(chosen)
        b_plan = np.asarray(_law_rates(_stack([chosen]), mech, path, device_array(window.q))[0])[0]
        # the planned motion takes this much longer over the window than the user's
        extra_time += float(np.trapezoid(1.0 / np.abs(b_plan) - 1.0 / np.abs(window.b_user), window.sigma))
        offsets = sigma_user - sigma_event
        planned_ranges.append((offsets >= blend[0]) & (offsets <= blend[3]))
        reports.append(
            WindowReport(
                event,
                True,
                "",
                window.user_speed,
                slowest=float(speeds[feasible].min()),
                fastest=float(speeds[feasible].max()),
                speed=float(speeds[j]),
                peak_ratio=float(peak[j]),
                sigma_range=(float(blend[0]), float(blend[3])),
                traced_range=sigma_range,
                speeds=speeds,
                ratios=peak,
            )
        )
    bad = [r for r in reports if not r.feasible]
    if bad:
        return fail("; ".join(r.reason for r in bad), reports)
    outside_all = np.zeros(len(user.t), bool)
    for w in planned_ranges:
        outside_all |= w
    worst = np.max(user_ratio[~outside_all], initial=0.0)
    if worst > 1.0:
        k = int(np.argmax(np.where(outside_all, 0.0, user_ratio)))
        return fail(
            f"the user's time law needs |tau| = {worst:.3g} x the limit at t = {user.t[k]:.3f} s, outside the planned windows",
            reports,
        )

    planned_law = _merge(laws)
    planned = simulate(
        mech,
        path,
        planned_law,
        q0,
        duration=duration + max(extra_time, 0.0),
        step=step,
        correction_iterations=correction_iterations,
        event_options=event_options,
    )
    planned = with_dynamics(planned, mech, params, path, planned_law)
    fine = [
        _fine_grids(user, planned, law, planned_law, mech, params, path, r.event, options, correction_iterations) for r in reports
    ]
    ratio = np.max(np.abs(planned["tau"]) / limits.torque)
    ratio = max([ratio] + [np.max(np.abs(f["tau_planned"]) / limits.torque) for f in fine])
    if ratio > 1.0 + 1e-9:
        return fail(f"the planned law exceeds the torque limits on its own trajectory (peak |tau|/limit {ratio:.3g})", reports)

    def bounds(r):
        # a feasible end of the scanned range is a bound of the scan, not of the feasible set
        slow = f"{r.slowest:.3g}" if r.slowest > r.speeds[0] else f"<= {r.slowest:.3g} (scan end)"
        fast = f"{r.fastest:.3g}" if r.fastest < r.speeds[-1] else f">= {r.fastest:.3g} (scan end)"
        return f"{slow} to {fast}"

    summary = "; ".join(
        f"t = {r.event.t:.4f} s: crossing at {r.speed:.3g}/s (feasible {bounds(r)}/s, user {r.user_speed:.3g}/s), "
        f"peak |tau|/limit {r.peak_ratio:.3g}"
        for r in reports
    )
    return PlanResult(feasible=True, reason=summary, user=user, planned=planned, law=planned_law, windows=reports, fine=fine)


def _fine_grids(user, planned, user_law, planned_law, mech, params, path, event, options, correction_iterations):
    """Torques on a 1e-4 s grid around the crossing, for the user's and the planned motion."""
    q_c = np.concatenate([[event.s], event.theta_a])
    distance = np.linalg.norm(planned.q - q_c, axis=1)
    k = int(np.argmin(distance))
    matches = [
        e for e in planned.events if e.source in ("dk", "dk+ik") and abs(e.t - planned.t[k]) <= 2 * (planned.t[1] - planned.t[0])
    ]
    t_planned = matches[0].t if matches else float(planned.t[k])
    out = {}
    for name, result, law, centre in (("user", user, user_law, event.t), ("planned", planned, planned_law, t_planned)):
        times = centre + FINE_STEP * np.arange(
            -round(options.fine_half_width / FINE_STEP), round(options.fine_half_width / FINE_STEP) + 1
        )
        times = times[(times >= result.t[0]) & (times <= result.t[-1])]
        dense = DenseOutput(mech, path, law, result.t, result.q, correction_iterations, 1e-12)
        q = dense.describe(times)["q"]
        dyn = trajectory_dynamics(mech, params, path, law, q)
        out[f"t_{name}"] = times
        out[f"tau_{name}"] = dyn["tau"]
        out[f"q_{name}"] = q
        out[f"crossing_{name}"] = centre
    return out


def summary_document(result: PlanResult, scenario=None) -> dict:
    """The planner's findings as plain JSON types."""
    windows = []
    for r in result.windows:
        windows.append(
            {
                "t_user": r.event.t,
                "kind": r.event.kind.value,
                "x": r.event.x.tolist(),
                "feasible": r.feasible,
                "reason": r.reason,
                "user_crossing_speed": r.user_speed,
                "slowest_feasible_crossing_speed": r.slowest,
                "fastest_feasible_crossing_speed": r.fastest,
                "crossing_speed": r.speed,
                "peak_torque_ratio": r.peak_ratio,
                "sigma_range": list(r.sigma_range),
                "traced_range": list(r.traced_range),
            }
        )
    doc = {"feasible": result.feasible, "reason": result.reason, "windows": windows}
    if scenario is not None:
        doc["torque_limits"] = np.asarray(scenario.torque_limits).tolist()
    for j, fine in enumerate(result.fine):
        windows[j]["t_planned"] = fine["crossing_planned"]
        windows[j]["fine_grid_max_torque_user"] = float(np.max(np.abs(fine["tau_user"])))
        windows[j]["fine_grid_max_torque_planned"] = float(np.max(np.abs(fine["tau_planned"])))
    if result.planned is not None:
        doc["max_torque_planned"] = float(np.max(np.abs(result.planned["tau"])))
        doc["duration_planned"] = float(result.planned.t[-1])
    return doc
