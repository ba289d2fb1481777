"""Torque verdicts as properties: the same at every sample step, from any start along
the path and in both directions of motion, and in agreement with the torque seen on
refined grids around each DK singularity."""

from __future__ import annotations

import dataclasses
import functools
import zlib

import numpy as np
import pytest

from scpm.dynamics.analysis import trajectory_dynamics
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario
from scpm.sc.timelaw import NaturalMotion, SpeedLaw

STEPS = (0.02, 0.01, 0.005, 0.002, 0.001, 5e-4, 1e-4)
SAMPLES = 3000
"""Steps of every run here, whatever the step (one compiled program per scenario): the
runs at 1e-4 s cover 0.3 s, long enough for the lead to the target event."""

QUICK = ["demo", "fig2", "fig3", "fig6", "plan_fig2", "plan_fig8"]
"""Scenarios of the default run: they share compiled programs (two starts each, ~70 s)."""
EVERY = QUICK + ["fig5", "fig8", "plan_delta"]
"""Every bundled scenario with dynamics and a DK singularity, but the HEXA's
(tests/mechanisms/test_hexa.py); delta_vertical meets none (test below)."""


@functools.cache
def _reference(name: str):
    scenario = load_scenario(bundled_scenario(name))
    return scenario, run_scenario(scenario)


def _dk(result):
    return [e for e in result.events if e.source in ("dk", "dk+ik")]


def _reversed(law):
    if isinstance(law, NaturalMotion):
        return dataclasses.replace(law, b0=-law.b0)
    assert isinstance(law, SpeedLaw)
    return dataclasses.replace(law, direction=-law.direction)


def _starts(name: str, rng, count: int):
    """(q0, law, lead [s]) of ``count`` starts drawn along the reference run, each a random
    lead before (forward) or after (reversed law) a random DK event."""
    scenario, result = _reference(name)
    assert _dk(result), f"{name}: the reference run meets no DK singularity"
    return _starts_along(scenario, result, rng, count)


def _starts_along(scenario, result, rng, count: int):
    dk = _dk(result)
    dense = result.sol
    starts = []
    for _ in range(count):
        event = dk[rng.integers(len(dk))]
        lead = rng.uniform(0.02, 0.25)
        forward = bool(rng.integers(2))
        at = event.t - lead if forward else event.t + lead
        if not result.t[0] <= at <= result.t[-1]:
            forward, at = not forward, event.t + lead if forward else event.t - lead
        at = float(np.clip(at, result.t[0], result.t[-1]))
        q0 = dense.describe([at])["q"][0]
        starts.append((q0, scenario.law if forward else _reversed(scenario.law), abs(event.t - at)))
    return starts


def _verdicts_at_every_step(name, q0, law, lead: float) -> dict[float, list]:
    """step -> [(t, verdict)] of the DK events of the run from q0 with that step; ``name``
    is a bundled scenario's or a Scenario."""
    scenario = _reference(name)[0] if isinstance(name, str) else name
    out = {}
    for step in STEPS:
        run = dataclasses.replace(
            scenario, q0=np.asarray(q0), law=law, step=step, duration=SAMPLES * step, stop_at_stationary=True
        )
        result = run_scenario(run)
        out[step] = [(e.t, e.torque_verdict) for e in _dk(result)]
    return out


def _assert_step_independent(name: str, by_step: dict[float, list], lead: float):
    """Every DK event of the common window has one verdict at every step; the target event is found at all."""
    window = SAMPLES * min(STEPS) - 0.01
    reference = [(t, v) for t, v in by_step[min(STEPS)] if 0.005 < t < window]
    assert any(abs(t - lead) < 1e-3 for t, _ in reference), (
        f"{name}: target event at {lead:.4f} s not found: {by_step[min(STEPS)]}"
    )
    for t, verdict in reference:
        for step, events in by_step.items():
            match = [v for s, v in events if abs(s - t) < 1e-3]
            assert match == [verdict], f"{name}: event at {t:.6f} s is {verdict} at step 1e-4 but {match} at step {step}"
        assert verdict != "torque_undetermined", f"{name}: undetermined at {t:.6f} s"


@pytest.mark.parametrize("name", QUICK)
def test_verdicts_do_not_depend_on_step_start_or_direction(name):
    for q0, law, lead in _starts(name, np.random.default_rng(zlib.crc32(name.encode())), 2):
        _assert_step_independent(name, _verdicts_at_every_step(name, q0, law, lead), lead)


@pytest.mark.slow
@pytest.mark.parametrize("name", EVERY)
def test_verdicts_do_not_depend_on_step_start_or_direction_many_starts(name):
    for q0, law, lead in _starts(name, np.random.default_rng(7 + zlib.crc32(name.encode())), 6):
        _assert_step_independent(name, _verdicts_at_every_step(name, q0, law, lead), lead)


RESOLVED_COND = 1e11
"""cond(D_x f) up to which a direct solve of (20) keeps several digits."""


def _exact_torques(scenario, result, event, distances):
    """max_i |tau_i| at t* - d and t* + d by a direct (undamped) solve of (20), and cond(D_x f); (2, D)."""
    t_star = event.dynamics.limit.t_singular
    dense = result.sol
    times = np.concatenate([t_star - distances, t_star + distances])
    out = trajectory_dynamics(scenario.mechanism, scenario.dynamics, scenario.path, scenario.law, dense.describe(times)["q"])
    resolved = out["cond_dk"] <= RESOLVED_COND
    w_a = np.full(out["rhs"].shape, np.nan)
    w_a[resolved] = np.linalg.solve(np.swapaxes(out["d_x_f"][resolved], 1, 2), out["rhs"][resolved][..., None])[..., 0]
    tau = out["d_a"] - out["d_theta_f"] * w_a
    return np.max(np.abs(tau), axis=1).reshape(2, -1), out["cond_dk"].reshape(2, -1)


@pytest.mark.slow
def test_verdicts_do_not_depend_on_step_for_other_geometries_and_masses():
    """Five-bars with every length and mass drawn at random (+-15 % of the paper's, masses
    0.5-2 kg and 5-50 g), on the paper's line from the paper's start: each DK event has
    one verdict at every step, from two random starts each."""
    from scpm import FiveBar
    from scpm.sc.start import start_state

    rng = np.random.default_rng(20261217)
    base, _ = _reference("fig2")
    checked = 0
    for _ in range(16):
        lengths = {k: tuple(rng.uniform(0.85, 1.15, 2)) for k in ("a", "l", "m")}
        mech = FiveBar.create(**lengths)
        params = mech.dynamic_parameters(output_mass=rng.uniform(0.5, 2.0), elbow_masses=tuple(rng.uniform(0.005, 0.05, 2)))
        try:
            q0 = start_state(mech, base.path, -0.7, working_mode=[1, -1])
        except Exception:  # noqa: BLE001 - this geometry does not reach the start
            continue
        scenario = dataclasses.replace(base, mechanism=mech, dynamics=params, q0=q0)
        result = run_scenario(scenario)
        if not _dk(result):
            continue
        for q, law, lead in _starts_along(scenario, result, rng, 2):
            _assert_step_independent(str(lengths), _verdicts_at_every_step(scenario, q, law, lead), lead)
            checked += 1
    assert checked >= 8, f"only {checked} starts met a DK singularity"


def test_delta_vertical_meets_no_dk_singularity():
    """So it has no verdict to test; the Delta's DK crossing is plan_delta's."""
    assert not _dk(_reference("delta_vertical")[1])


@pytest.mark.parametrize("name", ["fig2", "fig5", "fig6", "fig8", "plan_delta"])
def test_verdicts_agree_with_the_torque_near_the_singular_instant(name):
    """On a grid of distances from t* (37 ms down to 3.7 us, where (20) is still
    resolved), the exact torque follows C d^-k at an infeasible singularity and stays
    bounded at a consistent one."""
    scenario, result = _reference(name)
    distances = 0.37 * 10.0 ** -np.arange(1.0, 5.5, 0.5)
    assert _dk(result), f"{name}: no DK singularity to check"
    for event in _dk(result):
        tau, cond = _exact_torques(scenario, result, event, distances)
        limit = event.dynamics.limit
        for side in range(2):
            usable = cond[side] <= RESOLVED_COND
            assert usable.sum() >= 3, (name, event.t, cond[side])
            d, peak = distances[usable], tau[side][usable]
            if limit.verdict == "torque_infeasible":
                k, c = limit.blowup_exponent, limit.blowup_coefficient
                slopes = np.diff(np.log(peak)) / np.diff(np.log(d))
                assert slopes[-1] == pytest.approx(-k, abs=0.05), (name, event.t, side, slopes)
                assert peak[-1] == pytest.approx(c * d[-1] ** -k, rel=0.01), (name, event.t, side, peak, d)
            else:
                assert limit.verdict == "torque_consistent"
                assert np.max(peak) <= 1.05 * peak[0] + 1e-9 and np.ptp(peak[-3:]) <= 0.01 * peak[0] + 1e-9, (
                    name,
                    event.t,
                    side,
                    peak,
                )


def test_the_papers_five_bar_verdicts():
    """Coincident elbows (fig2): infeasible, |tau| ~ C |t - t*|^-3 (det D_x f of order 4,
    numerator of order 1); collinear rods (fig3): consistent; the aligned rods with the
    elbows at the origin (fig5, m = 1.12 m): consistent."""
    _, fig2 = _reference("fig2")
    dual = [e for e in _dk(fig2) if e.kind.value == "dual_self_motion"]
    assert dual and all(e.torque_verdict == "torque_infeasible" for e in dual)
    assert all(
        (e.dynamics.limit.det_order, e.dynamics.limit.numerator_order, e.dynamics.limit.blowup_exponent) == (4, 1, 3)
        for e in dual
    )
    _, fig3 = _reference("fig3")
    masked = [e for e in _dk(fig3) if e.kind.value == "dk_masked"]
    assert masked and all(e.torque_verdict == "torque_consistent" for e in masked)
    scenario, fig5 = _reference("fig5")
    aligned = [e for e in _dk(fig5) if e.kind.value == "dk_masked"]
    elbows = [np.asarray(scenario.mechanism.elbows(np.asarray(e.theta_a))) for e in aligned]
    at_origin = [e for e, b in zip(aligned, elbows) if np.max(np.linalg.norm(b, axis=1)) <= 1e-6]
    assert at_origin and all(e.torque_verdict == "torque_consistent" for e in at_origin)
