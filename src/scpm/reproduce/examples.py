"""The paper's examples (section 5, Figures 2-8): how each is run and what it claims.

Each example is a bundled scenario file (``scpm/scenarios/<name>.toml``, with the
choices the paper leaves open written into it) plus the list of claims the paper makes
about it. A run adds to the scenario's trajectory what the claims need:

* the torque on a fine grid (``ZOOM_STEP``) around every DK singularity, from the dense
  output of the SC flow, with exact derivatives: the samples every 0.01 s step over
  the narrow peaks;
* the torque at the samples with the paper's procedure, central differences of the
  sampled positions (``derivatives="numerical"``), to see whether a difference from the
  paper comes from it;
* the torque verdicts of the same motion sampled at ``SWEEP_STEPS``, which must agree.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from scpm.dynamics.analysis import trajectory_dynamics
from scpm.dynamics.reduced import ILL_CONDITIONED
from scpm.dynamics.singular_limit import TorqueVerdict
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.mechanisms import FiveBar
from scpm.pipeline import Scenario, ScenarioError, run_scenario
from scpm.reproduce.claims import DK_KINDS, Claim, angle_distance, direction_reversals, sign_changes
from scpm.sc.events import Event
from scpm.sc.integrator import SimulationResult, Status

ZOOM_HALF_WIDTH = 0.05
"""Half width of the fine grid around each DK singularity [s]."""

ZOOM_STEP = 1e-4
"""Spacing of the fine grid [s]."""

SWEEP_STEPS = (0.01, 0.001, 1e-4)
"""Sample steps [s] at which the report restates every DK event's torque verdict."""

MATCH_TIME = 1e-3
"""Events of runs at different steps within this time of each other are the same event [s]."""


@dataclasses.dataclass(frozen=True)
class Zoom:
    """The torque on a fine grid around one DK event.

    Attributes
    ----------
    event : Event
    t : ndarray, shape (M,)
        Times [s], ``event.t`` +- ``ZOOM_HALF_WIDTH`` every ``ZOOM_STEP``.
    tau : ndarray, shape (M, n)
        Actuator torques [N m], exact derivatives.
    cond_dk : ndarray, shape (M,)
        cond(D_x f).
    """

    event: Event
    t: np.ndarray
    tau: np.ndarray
    cond_dk: np.ndarray


@dataclasses.dataclass(frozen=True)
class ExampleRun:
    """Everything the claims, the figure and the report of one example need.

    Attributes
    ----------
    example : Example
    scenario : Scenario
    result : SimulationResult
        The trajectory with exact torques (``tau``, ``cond_dk``, ...) and torque verdicts.
    numerical : dict of ndarray
        ``trajectory_dynamics`` at the samples with the paper's numerical differentiation.
    zooms : list of Zoom
        One per DK event, in time order.
    step_verdicts : dict
        step [s] -> list of (t [s], torque verdict) of the DK events of the run at that step.
    """

    example: Example
    scenario: Scenario
    result: SimulationResult
    numerical: dict
    zooms: list
    step_verdicts: dict = dataclasses.field(default_factory=dict)

    @property
    def dk_events(self) -> list[Event]:
        return [z.event for z in self.zooms]

    def events_of(self, kind: str) -> list[Event]:
        return [e for e in self.result.events if e.kind.value == kind]

    def verdicts_across_steps(self) -> list[tuple[Event, list[str | None]]]:
        """Per DK event of the run: its verdict at each step of ``step_verdicts`` (None: not found there)."""
        rows = []
        for event in self.dk_events:
            found = []
            for step in sorted(self.step_verdicts, reverse=True):
                match = [v for t, v in self.step_verdicts[step] if abs(t - event.t) <= MATCH_TIME]
                found.append(match[0] if match else None)
            rows.append((event, found))
        return rows

    def zoom_of(self, event: Event) -> Zoom:
        return next(z for z in self.zooms if z.event is event)

    def typical_torque(self) -> float:
        """Third quartile of max_i |tau_i| over the samples farther than the zoom half width
        from any DK event [N m]: the torque of the regular stretches.

        Near an infeasible DK singularity the torque can stay high for tenths of a second
        (a high-order zero of det D_x f), so a high percentile would follow the peak; the
        third quartile stays regular, and unlike the median it does not vanish when the
        motion fades out at a stationary point.
        """
        t = self.result.t
        far = np.ones(len(t), dtype=bool)
        for event in self.dk_events:
            far &= np.abs(t - event.t) > ZOOM_HALF_WIDTH
        tau = np.max(np.abs(self.result["tau"]), axis=1)
        return float(np.percentile(tau[far] if far.any() else tau, 75))

    def peak_near(self, event: Event) -> float:
        """max |tau| on the fine grid around a DK event [N m]."""
        return float(np.max(np.abs(self.zoom_of(event).tau)))

    def numerical_peak_near(self, event: Event) -> float:
        """max |tau| at the samples within the zoom half width, with numerical differentiation [N m]."""
        near = np.abs(self.result.t - event.t) <= ZOOM_HALF_WIDTH
        return float(np.max(np.abs(self.numerical["tau"][near]), initial=0.0))


@dataclasses.dataclass(frozen=True)
class Example:
    """One of the paper's examples.

    Attributes
    ----------
    name : str
        Also the bundled scenario's name.
    figure : str
        The paper's figure(s).
    title : str
    claims : callable
        ExampleRun -> list of Claim.
    zoom_kinds : tuple of str
        Event kinds whose fine-grid torque the figure shows in zoom panels.
    """

    name: str
    figure: str
    title: str
    claims: Callable[[ExampleRun], list[Claim]]
    zoom_kinds: tuple[str, ...] = DK_KINDS


def run_example(name: str, *, scenario: Scenario | None = None) -> ExampleRun:
    """Simulate an example with torques, fine-grid torques around DK events and numerical torques."""
    example = EXAMPLES[name]
    scenario = scenario or load_scenario(bundled_scenario(name))
    result = run_scenario(scenario)
    mech, params, path, law = scenario.mechanism, scenario.dynamics, scenario.path, scenario.law
    if params is None:
        raise ScenarioError(f"dynamics: example {name!r} needs the masses: add a [dynamics] table")
    numerical = trajectory_dynamics(mech, params, path, law, result.q, derivatives="numerical", t=result.t)
    dk = [e for e in result.events if e.kind.value in DK_KINDS]
    zooms = []
    if dk:
        offsets = ZOOM_STEP * np.arange(-round(ZOOM_HALF_WIDTH / ZOOM_STEP), round(ZOOM_HALF_WIDTH / ZOOM_STEP) + 1)
        grids = [np.clip(e.t + offsets, result.t[0], result.t[-1]) for e in dk]
        if result.sol is None:  # never: run_scenario's results carry their dense output
            raise RuntimeError("run_scenario gave a result without its dense output")
        states = result.sol(np.concatenate(grids))
        fine = trajectory_dynamics(mech, params, path, law, states)
        for j, (event, grid) in enumerate(zip(dk, grids)):
            rows = slice(j * len(offsets), (j + 1) * len(offsets))
            zooms.append(Zoom(event=event, t=grid, tau=fine["tau"][rows], cond_dk=fine["cond_dk"][rows]))
    return ExampleRun(
        example=example,
        scenario=scenario,
        result=result,
        numerical=numerical,
        zooms=zooms,
        step_verdicts=_step_sweep(scenario, result),
    )


def _step_sweep(scenario: Scenario, result: SimulationResult) -> dict:
    """step -> [(t, verdict)] of the DK events of the same motion at each of ``SWEEP_STEPS``."""
    sweep = {}
    for step in SWEEP_STEPS:
        run = result if step == scenario.step else run_scenario(dataclasses.replace(scenario, step=step))
        sweep[step] = [(e.t, e.dynamics.verdict.value) for e in run.events if e.dynamics is not None]
    return sweep


CHATTER_SIGN_CHANGES = 3
"""Sign changes of a torque component near a dual self-motion that count as chattering."""


def check_claims(run: ExampleRun) -> list[Claim]:
    """The example's claims, each with what this run measured."""
    return run.example.claims(run)


# -- shared measurements -----------------------------------------------------------


def _rate_ratio(event: Event) -> float:
    """|theta_a'| / |x'| at an event."""
    return float(np.linalg.norm(event.dtheta_a) / max(np.linalg.norm(event.dx), np.finfo(float).tiny))


def _reverses(run: ExampleRun, event: Event) -> bool:
    """Whether s' changes sign across the event (the output reverses along the path)."""
    ds = run.result["ds"]
    i = int(np.searchsorted(run.result.t, event.t))
    before, after = ds[max(i - 2, 0)], ds[min(i + 1, len(ds) - 1)]
    return bool(np.sign(before) != np.sign(after))


def _verdict(event: Event) -> str:
    return event.dynamics.verdict.value if event.dynamics is not None else "none"


def _blowup(event: Event) -> str:
    """The torque's growth law at a DK event, from its singular limit."""
    if event.dynamics is None:
        return "bounded (det order None, numerator order None)"
    limit = event.dynamics.limit
    if limit.verdict != TorqueVerdict.INFEASIBLE:
        return f"bounded (det order {limit.det_order}, numerator order {limit.numerator_order})"
    return f"|tau| ~ {limit.blowup_coefficient:.3g} |t - t*|^-{limit.blowup_exponent}"


def _elbows(run: ExampleRun, event: Event) -> np.ndarray:
    """Five-bar elbow positions B_i at an event, shape (2, 2) [m]."""
    mech = run.scenario.mechanism
    if not isinstance(mech, FiveBar):
        raise TypeError(f"the elbows of a five-bar, not of a {type(mech).__name__}")
    return np.asarray(mech.elbows(event.theta_a))


def _chattering(zoom: Zoom) -> tuple[int, int]:
    """(most sign changes, most direction reversals) of any torque component on the fine grid."""
    return (
        max(sign_changes(zoom.tau[:, i]) for i in range(zoom.tau.shape[1])),
        max(direction_reversals(zoom.tau[:, i]) for i in range(zoom.tau.shape[1])),
    )


# -- the claims, example by example -------------------------------------------------


def _fig2_claims(run: ExampleRun) -> list[Claim]:
    r = run.result
    trivial = run.events_of("trivial_self_motion")
    boundary = np.sqrt(3.0) - 1.0
    off_boundary = max((abs(abs(e.x[0]) - boundary) for e in trivial), default=np.inf)
    reversing = sum(_reverses(run, e) for e in trivial)
    ik = max((abs(e.ik_measure) for e in trivial), default=np.inf)
    claims = [
        Claim(
            "trivial_self_motions",
            "Several trivial self-motions occur (at the zeros of the IK determinant).",
            f"{len(trivial)} trivial self-motions; |normalised det D_theta f| <= {ik:.1e} there; "
            f"at |x| = sqrt(3) - 1 to {off_boundary:.1e} m (a leg stretched); the output reverses at "
            f"{reversing} of them.",
            len(trivial) >= 2 and ik <= 1e-6 and off_boundary <= 1e-6 and reversing == len(trivial),
        )
    ]
    dk = run.dk_events
    passed = all(e.t < r.t[-1] - 2 * (r.t[1] - r.t[0]) for e in dk) and r.status == Status.COMPLETED
    claims.append(
        Claim(
            "three_dk_singularities",
            "Three direct-kinematics singularities are passed (zeros of the DK determinant).",
            f"{len(dk)} DK singularities ({', '.join(f'{e.kind.value} at {e.t:.3f} s' for e in dk)}); "
            f"the motion goes on through each to the end of the window ({r.message})",
            len(dk) >= 3 and passed,
        )
    )
    duals = run.events_of("dual_self_motion")
    claims.append(
        _dual_rates_claim(
            duals,
            "At one of them a dual self-motion occurs: both active-joint velocities are exactly zero while the output-point velocity is not.",
        )
    )
    if duals:
        dual = duals[0]
        peak, typical = run.peak_near(dual), run.typical_torque()
        claims.append(
            Claim(
                "dual_high_torque",
                "With the dual self-motion the torque requirement is very high (ill-conditioned (20)).",
                f"peak |tau| = {peak:.2e} N m on a {ZOOM_STEP:g} s grid around t = {dual.t:.3f} s, "
                f"{peak / typical:.1e} times the typical {typical:.2f} N m; verdict {_verdict(dual)} "
                f"(torque {_blowup(dual)}).",
                peak / typical >= 1e3 and _verdict(dual) == "torque_infeasible",
            )
        )
        sign, reversals = _chattering(run.zoom_of(dual))
        near = np.abs(r.t - dual.t) <= 4 * ZOOM_HALF_WIDTH
        numerical_sign = max(sign_changes(run.numerical["tau"][near, i]) for i in range(2))
        flat = np.abs(r["dk_measure"]) < 1e-3
        claims.append(
            Claim(
                "dual_chattering",
                "The dual self-motion continues for a relatively long period, with chattering-type behaviour of the torque.",
                f"normalised |det D_x f| stays below 1e-3 for {flat.sum() * (r.t[1] - r.t[0]):.2f} s per pass "
                f"(a fourth-order zero), but the exact torque on the fine grid changes sign {sign} time(s) "
                f"per component with {reversals} turning points; with numerical differentiation at the "
                f"0.01 s samples within 0.2 s: {numerical_sign} sign change(s).",
                sign >= CHATTER_SIGN_CHANGES,
                ""
                if sign >= CHATTER_SIGN_CHANGES
                else "Not seen here: the torque has one sharp, smooth peak with few sign changes. The long "
                "near-zero stretch of det D_x f is real (fourth-order zero), so an integrator or a "
                "differentiation scheme that is not exact there can chatter; the SC motion itself "
                "does not.",
            )
        )
    return claims


def _dual_rates_claim(duals: list[Event], statement: str) -> Claim:
    if not duals:
        return Claim("dual_self_motion", statement, "no dual self-motion found", False)
    worst = max(_rate_ratio(e) for e in duals)
    speed = min(float(np.linalg.norm(e.dx)) for e in duals)
    where = ", ".join(f"t = {e.t:.4f} s at x = ({', '.join(f'{v:+.4f}' for v in e.x)})" for e in duals)
    return Claim(
        "dual_self_motion",
        statement,
        f"{len(duals)} dual self-motion(s), {where}; |theta_a'| / |x'| <= {worst:.1e} with |x'| >= {speed:.2f}.",
        worst <= 1e-6 and speed > 0,
    )


def _fig3_claims(run: ExampleRun) -> list[Claim]:
    masked = run.events_of("dk_masked")
    typical = run.typical_torque()
    exact = max((run.peak_near(e) for e in masked), default=0.0)
    numerical = max((run.numerical_peak_near(e) for e in masked), default=0.0)
    amplification = min((run.numerical_peak_near(e) / run.peak_near(e) for e in masked), default=0.0)
    verdicts = sorted({_verdict(e) for e in masked})
    claims = [
        Claim(
            "other_dk_peaks",
            "At the two DK singularities that are not dual self-motions the equation of motion is "
            "ill-conditioned too: there are high peak torques.",
            f"{len(masked)} such singularities (collinear rods, {', '.join(f'{e.t:.3f} s' for e in masked)}); "
            f"exact derivatives: peak |tau| = {exact:.2f} N m on the fine grid, {exact / typical:.2f} times the "
            f"typical {typical:.2f} N m, verdict {', '.join(verdicts)}; the paper's numerical "
            f"differentiation: peak |tau| = {numerical:.3g} N m at the 0.01 s samples, "
            f"{numerical / typical:.0f} times typical and at least {amplification:.0f} times the exact peak at "
            "each of them.",
            exact / typical >= 10,
            "Contradicted with exact derivatives, reproduced with the paper's procedure: the peaks come "
            "from the numerical differentiation. There the output point moves along the collinear rods, "
            "and the kernel of D_x f is the direction across them; the output's acceleration is along "
            "the path, so the right-hand side of (20) has no component along the kernel "
            "(t^T (d_x - h) = 0) and the exact torque passes smoothly. Central differences of the "
            "sampled positions leave an O(step^2) error in that component, which (20) divides by "
            "sigma_min(D_x f) -> 0.",
        )
    ]
    worst_sign, worst_reversals = max((_chattering(run.zoom_of(e)) for e in masked), default=(0, 0))
    claims.append(
        Claim(
            "no_chattering",
            "No chattering occurs at these singularities.",
            f"on the fine grid each torque component changes sign at most {worst_sign} time(s), with at most "
            f"{worst_reversals} turning point(s), within +-{ZOOM_HALF_WIDTH} s.",
            bool(masked) and worst_sign <= 1 and worst_reversals <= 2,
        )
    )
    return claims


def _fig5_claims(run: ExampleRun) -> list[Claim]:
    r = run.result
    masked = run.events_of("dk_masked")
    first = r.events[0] if r.events else None
    claims = [
        Claim(
            "dual_soon",
            "Very soon after the start (negative y) a dual self-motion is performed.",
            (
                f"start at y = {r['x'][0, 1]:+.3f} m; first event: {first.kind.value} at t = {first.t:.4f} s, "
                f"y = {first.x[1]:+.4f} m, |theta_a'| / |x'| = {_rate_ratio(first):.1e}"
                if first
                else "no events"
            ),
            first is not None
            and r["x"][0, 1] < 0
            and first.kind.value == "dual_self_motion"
            and first.t <= 0.1 * r.t[-1]
            and _rate_ratio(first) <= 1e-6,
        )
    ]
    aligned = None
    for event in masked:
        elbows = _elbows(run, event)
        if np.max(np.linalg.norm(elbows, axis=1)) <= 1e-6:
            aligned = event
    if aligned is None:
        claims.append(Claim("aligned_rods", "A further DK singularity with both rods aligned.", "not found", False))
    else:
        off = angle_distance(aligned.theta_a, [-np.pi, 0.0])
        elbows = np.max(np.linalg.norm(_elbows(run, aligned), axis=1))
        claims.append(
            Claim(
                "aligned_rods",
                "Besides the dual self-motion another DK singularity is met, with the two rods aligned: "
                "active-joint angles -pi and 0 (both elbows at the origin).",
                f"dk_masked at t = {aligned.t:.4f} s, x = ({aligned.x[0]:+.4f}, {aligned.x[1]:+.4f}) m, "
                f"theta_a = -pi and 0 to {off:.1e} rad, elbows within {elbows:.1e} m of the origin.",
                off <= 1e-6,
            )
        )
        zoom = run.zoom_of(aligned)
        peak = run.peak_near(aligned)
        edges = float(np.max(np.abs(zoom.tau[[0, -1]])))  # the torque ZOOM_HALF_WIDTH away
        dynamics = aligned.dynamics  # None only for an event no DK test found (then the verdict is "none")
        residual = "none" if dynamics is None else f"{dynamics.consistency_residual:.1e}"
        cond_dk = "none" if dynamics is None else f"{dynamics.cond_dk:.1e}"
        _, reversals = _chattering(zoom)
        claims.append(
            Claim(
                "aligned_consistent",
                "There (20), and so the equation of motion, is well-conditioned: the torque graph is smooth "
                "and the motion through this singularity is feasible.",
                f"verdict {_verdict(aligned)}: t^T (d_x - h) = {residual}, "
                f"torque {_blowup(aligned)}; on the fine grid (+-{ZOOM_HALF_WIDTH} s) max |tau| = "
                f"{peak:.2f} N m against {edges:.2f} N m at the window's ends (no peak), {reversals} turning point(s).",
                _verdict(aligned) == "torque_consistent" and peak <= 2.0 * edges and reversals <= 2,
                "D_x f itself is singular there (cond(D_x f) = "
                f"{cond_dk}); what stays well-conditioned is the torque, because the "
                "right-hand side of (20) is orthogonal to the kernel of D_x f.",
            )
        )
    last = r.events[-1] if r.events else None
    claims.append(
        Claim(
            "ends_stationary",
            "Finally, the motion ends up at a stationary point.",
            f"{r.message} Last event: {last.kind.value} at t = {last.t:.3f} s, x = ({last.x[0]:+.4f}, {last.x[1]:+.4f}) m"
            if last
            else r.message,
            r.status == Status.STATIONARY_POINT and last is not None and last.kind.value == "stationary_point",
            "Both legs stretch at the same instant (symmetric motion), so every element of n(q) vanishes.",
        )
    )
    return claims


def _fig6_claims(run: ExampleRun) -> list[Claim]:
    r = run.result
    simultaneous = run.events_of("ik_dk_simultaneous")
    normalized = np.abs(r["null_normalized"]).max(axis=1)
    level = min(
        (float(np.max(np.abs(e.null_vector)) / max(np.abs(r["null_vector"]).max(), 1e-300)) for e in simultaneous), default=0.0
    )
    claims = [
        Claim(
            "smooth_through_simultaneous",
            "The SC inverse kinematics delivers a smooth solution through the simultaneous IK and DK "
            "singularity (it is not a bifurcation: no stationary point).",
            f"{len(simultaneous)} pass(es) of the simultaneous singularity "
            f"({', '.join(f't = {e.t:.3f} s' for e in simultaneous)}); |n| there is {level:.2f} of its maximum; "
            f"min over the run of max |normalised n| = {normalized.min():.2e}; {r.message} "
            f"Max closure residual {r['residual'].max():.1e}.",
            bool(simultaneous) and level >= 1e-2 and r.status == Status.COMPLETED and r["residual"].max() <= 1e-10,
        )
    ]
    dk = run.dk_events
    typical = run.typical_torque()
    ratios = [run.peak_near(e) / typical for e in dk]
    claims.append(
        Claim(
            "dk_infeasible",
            "At the direct-kinematics singularities the system is ill-conditioned and the torque requirement is infeasible.",
            f"{len(dk)} DK singularities, verdicts {sorted({_verdict(e) for e in dk})}; peak |tau| near "
            f"them {min(ratios, default=0):.1e} to {max(ratios, default=0):.1e} times the typical {typical:.2f} N m.",
            bool(dk) and all(_verdict(e) == "torque_infeasible" for e in dk) and min(ratios) >= 100,
        )
    )
    return claims


def _fig8_claims(run: ExampleRun) -> list[Claim]:
    r = run.result
    dk = run.dk_events
    claims = [
        Claim(
            "one_dk_crossing",
            "The manipulator crosses one direct-kinematics singularity on its path.",
            f"{len(dk)} DK singularity: {', '.join(f'{e.kind.value} ({e.contact}) at t = {e.t:.4f} s, phi = {e.x[2]:+.4f} rad' for e in dk)}",
            len(dk) == 1 and dk[0].contact == "crossing",
        ),
        _dual_rates_claim(
            run.events_of("dual_self_motion"),
            "The velocity relation there is that of a dual self-motion (the active-joint velocities are zero at the singularity).",
        ),
    ]
    ratio = r["dx"][:, 2] / r["det_ik"]
    spread = float(np.ptp(ratio) / abs(np.mean(ratio)))
    claims.append(
        Claim(
            "omega_proportional_to_det_ik",
            "Under natural motion the mobile plate's angular velocity is proportional to det D_theta f.",
            f"phi' / det D_theta f = {np.mean(ratio):.6f} over all {len(ratio)} samples, relative spread {spread:.1e}.",
            spread <= 1e-9,
            "Exact by construction: with the path phi = s, phi' = s' = b n_0 and n_0 = det D_theta f (eq. (10)).",
        )
    )
    if dk:
        zoom, event = run.zoom_of(dk[0]), dk[0]
        ill = float(zoom.cond_dk.max())
        claims.append(
            Claim(
                "ill_conditioned",
                "The equation of motion is ill-conditioned at this singularity.",
                f"cond(D_x f) up to {ill:.1e} on the fine grid (flag threshold {ILL_CONDITIONED:.0e}); verdict "
                f"{_verdict(event)}, {_blowup(event)}; peak |tau| = {run.peak_near(event):.3g} N m.",
                ill > ILL_CONDITIONED and _verdict(event) == "torque_infeasible",
            )
        )
        main = int(np.argmax(np.round(np.abs(zoom.tau).max(axis=0), 6)))  # the first on ties (symmetric legs)
        before = zoom.tau[np.argmin(np.abs(zoom.t - (event.t - 1e-3))), main]
        after = zoom.tau[np.argmin(np.abs(zoom.t - (event.t + 1e-3))), main]
        sign, reversals = _chattering(zoom)
        claims.append(
            Claim(
                "quick_sign_change",
                "Zoomed in, the torque changes sign quickly across the singular point, without chattering.",
                f"tau_{main + 1} = {before:+.3g} N m 1 ms before and {after:+.3g} N m 1 ms after; within "
                f"+-{ZOOM_HALF_WIDTH} s each component changes sign at most {sign} time(s), with at most "
                f"{reversals} turning point(s).",
                np.sign(before) != np.sign(after) and sign <= 1 and reversals <= 2,
            )
        )
    tau = r["tau"]
    asym = float(np.max(np.abs(tau - tau[:, :1])) / np.max(np.abs(tau)))
    claims.append(
        Claim(
            "symmetric_sub_chains",
            "The start and the path are symmetric, so the three sub-chains move alike (the paper shows one).",
            f"max |tau_i - tau_1| / max |tau| = {asym:.1e}; max |theta_a' spread| = "
            f"{np.max(np.ptp(r['dtheta_a'], axis=1)):.1e} rad/s.",
            asym <= 1e-8,
        )
    )
    return claims


EXAMPLES: dict[str, Example] = {
    e.name: e
    for e in (
        Example("fig2", "Figure 2", "Five-bar on a horizontal line (a = l = m = 1 m)", _fig2_claims),
        Example(
            "fig3",
            "Figure 3",
            "Zoom at the DK singularities of Figure 2 that are not dual self-motions",
            _fig3_claims,
            zoom_kinds=("dk_masked",),
        ),
        Example("fig5", "Figures 4-5", "Five-bar on a vertical line through the origin (m = 1.12 m)", _fig5_claims),
        Example("fig6", "Figure 6", "Five-bar through a simultaneous IK and DK singularity (l1 = sqrt 5 m)", _fig6_claims),
        Example("fig8", "Figure 8", "Planar 3-RRR: the plate turning about its own axis", _fig8_claims),
    )
}
"""The paper's examples by name, in the paper's order."""
