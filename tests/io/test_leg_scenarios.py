"""The bundled scenarios of the leg-length robots: they load, run, meet the DK singularity of the
literature with the expected event kind and force verdict, at other steps and in both directions.

The 3-RPR runs in the default tier (its programs compile in seconds); the Gough-Stewart's SC and
dynamics programs compile for a minute or two on a small machine, so its runs are slow-tier, as
the robot's own SC test in tests/mechanisms/test_gough_stewart.py.

Sweeps take every mechanism kind a scenario takes: each bundled robot and a robot file build the
same run, and a sweep of a five-bar described by its legs gives the built-in five-bar's rows.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario
from scpm.sc.timelaw import SpeedLaw


@pytest.fixture(scope="module")
def rpr():
    return load_scenario(bundled_scenario("three_rpr"))


def dk_events(result):
    return [e for e in result.events if e.source.value in ("dk", "dk+ik")]


def _reversed(scenario):
    law = scenario.law
    return dataclasses.replace(
        scenario, law=SpeedLaw.create(float(law.speed), np.asarray(law.max_joint_speed), b_max=float(law.b_max), direction=-1.0)
    )


# Other steps compile programs of other lengths (17-32 s each): the slow tier.
@pytest.mark.parametrize("step", [pytest.param(0.005, marks=pytest.mark.slow), 0.01, pytest.param(0.02, marks=pytest.mark.slow)])
@pytest.mark.parametrize("direction", [1, -1])
def test_three_rpr_meets_the_concurrent_legs_with_infinite_force(rpr, step, direction):
    """The leg lines meet at phi = -90 degrees (or +90 the other way round): dk_masked, crossing, the
    platform's weight along the kernel: torque_infeasible with |tau| ~ C / |t - t*|, at every step."""
    scenario = dataclasses.replace(rpr if direction > 0 else _reversed(rpr), step=step)
    result = run_scenario(scenario)
    assert result.success and np.max(result["residual"]) <= 1e-10
    (event,) = dk_events(result)
    assert (event.kind.value, event.contact.value, event.torque_verdict.value) == ("dk_masked", "crossing", "torque_infeasible")
    assert event.s == pytest.approx(-direction * np.pi / 2, abs=1e-8)
    limit = event.dynamics.limit
    assert (limit.det_order, limit.numerator_order, limit.blowup_exponent) == (1, 0, 1)
    if direction > 0:
        assert limit.blowup_coefficient == pytest.approx(1.39, rel=0.01)  # [N s]
        assert limit.t_singular == pytest.approx(1.5749, abs=1e-3)
    # the sampled forces: regular away from the crossing, |tau| >~ C / (step / 2) at the nearest sample
    t, tau = result.t, np.abs(result["tau"]).max(axis=1)
    assert np.median(tau) < 40.0 and tau[np.argmin(np.abs(t - event.t))] > 3.0 * np.median(tau)


def test_three_rpr_about_its_centre_without_gravity_is_force_consistent(rpr):
    """The same rotation about the platform's centre, gravity off: the legs stand still at the singularity
    (a dual self-motion) and the forces stay bounded through it."""
    from scpm.paths import LinePath
    from scpm.sc.start import start_state

    about_centre = LinePath.create([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])
    scenario = dataclasses.replace(
        rpr,
        path=about_centre,
        q0=start_state(rpr.mechanism, about_centre, 0.0),  # the bundled start is on the other path
        dynamics=rpr.mechanism.dynamic_parameters(gravity=(0.0, 0.0)),
    )
    result = run_scenario(scenario)
    (event,) = dk_events(result)
    assert (event.kind.value, event.torque_verdict.value) == ("dual_self_motion", "torque_consistent")
    assert np.abs(result["tau"]).max() < 1.0


def run_scpm(*args):
    return subprocess.run([sys.executable, "-m", "scpm", *map(str, args)], capture_output=True, text=True, timeout=900)


def test_cli_simulates_the_bundled_three_rpr(tmp_path):
    out = tmp_path / "out"
    proc = run_scpm("simulate", bundled_scenario("three_rpr"), "--out", out, "--figure")
    assert proc.returncode == 0, proc.stderr
    header, row = proc.stdout.splitlines()[:2]
    assert header.split()[-1] == "force"  # the verdict column: leg forces, not torques
    assert "dk_masked" in row and "crossing" in row and "torque_infeasible" in row
    events = json.loads((out / "events.json").read_text())
    assert [e["kind"] for e in events] == ["dk_masked"]
    assert events[0]["units"]["effort"] == ["N"] * 3 and events[0]["units"]["theta_a"] == ["m"] * 3
    assert events[0]["units"]["blowup_coefficient"] == "N s^k"
    data = np.load(out / "trajectory.npz")
    units = json.loads(str(data["units"]))
    assert units["theta_a"] == ["m"] * 3 and units["tau"] == ["N"] * 3 and units["x"] == ["m", "m", "rad"]
    assert (out / "trajectory.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def gough_stewart():
    return load_scenario(bundled_scenario("gough_stewart"))


@pytest.mark.slow
@pytest.mark.parametrize(("step", "direction"), [(0.01, 1), (0.02, 1), (0.01, -1)])
def test_gough_stewart_meets_fichter_singularity_with_infinite_force(gough_stewart, step, direction):
    scenario = dataclasses.replace(gough_stewart if direction > 0 else _reversed(gough_stewart), step=step)
    result = run_scenario(scenario)
    assert result.success and np.max(result["residual"]) <= 1e-10
    (event,) = dk_events(result)
    assert (event.kind.value, event.contact.value, event.torque_verdict.value) == ("dk_masked", "crossing", "torque_infeasible")
    assert event.s == pytest.approx(direction * np.pi / 2, abs=1e-8)
    limit = event.dynamics.limit
    assert (limit.det_order, limit.numerator_order, limit.blowup_exponent) == (1, 0, 1)
    if direction > 0:
        assert limit.blowup_coefficient == pytest.approx(114.5, rel=0.01)  # [N s]
        assert limit.t_singular == pytest.approx(2.2230, abs=1e-3)


@pytest.mark.slow
def test_cli_plans_the_three_rpr_through_the_concurrent_legs(tmp_path):
    """plan_three_rpr.toml: infeasible under the user's law, a consistent crossing under the planned one,
    the leg forces within 60 N, the plan checked by the forward dynamics (about 4 minutes on 2 cores)."""
    out = tmp_path / "out"
    proc = run_scpm("plan", bundled_scenario("plan_three_rpr"), "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert "force" in proc.stdout.splitlines()[0] and "of the plan" in proc.stdout
    doc = json.loads((out / "plan.json").read_text())
    assert doc["feasible"] and doc["units"]["effort"] == ["N"] * 3
    (window,) = doc["windows"]
    assert window["kind"] == "dk_masked" and window["crossing_speed"] > 1.0
    assert doc["max_torque_planned"] <= 60.0
    assert doc["checks"][0]["forward_max_relative_error"] <= 1e-5
    assert doc["checks"][0]["replay_max_joint_deviation"] <= 1e-4
    events = json.loads((out / "events.json").read_text())
    assert [(e["kind"], e["torque_verdict"]) for e in events] == [("dk_masked", "torque_consistent")]
    data = np.load(out / "trajectory.npz")
    assert np.abs(data["tau"]).max() <= 60.0
    assert (out / "plan.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# -- the slider-and-rod robots' bundled scenarios -----------------------------------------------------
@pytest.fixture(scope="module")
def three_prr():
    return load_scenario(bundled_scenario("three_prr"))


@pytest.mark.parametrize("step", [0.01, pytest.param(0.02, marks=pytest.mark.slow)])
def test_three_prr_turning_about_its_centre_meets_concurrent_rods_as_a_dual_self_motion(three_prr, step):
    """three_prr.toml: the rod lines meet in the platform's centre at phi* = arccos(d / (r_p + m)) (Bonev,
    Zlatanov and Gosselin 2003), where the kernel is the path's rotation: the sliders stand still
    (dual_self_motion). The swinging rods' velocity terms lie along the kernel: the forces are unbounded, if
    weakly (torque_infeasible, |tau| ~ 0.016 |t - t*|^-1 N); with massless rods the crossing is consistent."""
    from scpm.mechanisms.three_prr import singular_rotation

    scenario = dataclasses.replace(three_prr, step=step)
    result = run_scenario(scenario)
    assert result.success and np.max(result["residual"]) <= 1e-10
    (event,) = dk_events(result)
    assert (event.kind.value, event.contact.value, event.torque_verdict.value) == (
        "dual_self_motion",
        "crossing",
        "torque_infeasible",
    )
    assert event.s == pytest.approx(singular_rotation(), abs=1e-8)
    assert np.max(np.abs(event.dtheta_a)) < 1e-9 * np.max(np.abs(result["dtheta_a"]))
    limit = event.dynamics.limit
    assert (limit.det_order, limit.numerator_order, limit.blowup_exponent) == (1, 0, 1)
    assert limit.blowup_coefficient == pytest.approx(0.0159, rel=0.02)  # [N s]
    assert limit.t_singular == pytest.approx(0.8968, abs=1e-3)
    if step == 0.01:  # the same programs with other leaves: no compilation
        massless = scenario.mechanism.dynamic_parameters(rod_masses=0.0, rod_inertias=0.0, gravity=(0.0, -9.81))
        (event,) = dk_events(run_scenario(dataclasses.replace(scenario, dynamics=massless)))
        assert (event.kind.value, event.torque_verdict.value) == ("dual_self_motion", "torque_consistent")


@pytest.fixture(scope="module")
def linear_delta():
    return load_scenario(bundled_scenario("linear_delta"))


@pytest.mark.parametrize("step", [0.01, pytest.param(0.02, marks=pytest.mark.slow)])
def test_linear_delta_meets_coplanar_rods_with_carriage_one_below(linear_delta, step):
    """linear_delta.toml: rod 1 horizontal at the reach boundary (x = r_b - r_p - m), where the effector reverses
    and carriage 1 passes below it; back through the centre the three rods become parallel to one plane
    (dk_masked), whose normal tilts from the horizontal: the effector's weight across it needs unbounded
    carriage forces (torque_infeasible, |tau| ~ 1.52 |t - t*|^-1 N)."""
    result = run_scenario(dataclasses.replace(linear_delta, step=step))
    assert result.success and np.max(result["residual"]) <= 1e-10
    kinds = [(e.kind.value, e.contact.value) for e in result.events]
    assert kinds == [("trivial_self_motion", "crossing"), ("dk_masked", "crossing")], kinds
    ik, dk = result.events
    np.testing.assert_allclose(ik.x, [0.16 - 0.25, 0.0, 0.3], atol=1e-9)
    np.testing.assert_allclose(dk.x, [0.0290204, 0.0, 0.3], atol=1e-6)
    mech = linear_delta.mechanism
    assert np.asarray(mech.working_mode(dk.x, dk.theta_a)).tolist() == [-1, 1, 1]
    assert dk.torque_verdict.value == "torque_infeasible"
    limit = dk.dynamics.limit
    assert (limit.det_order, limit.numerator_order, limit.blowup_exponent) == (1, 0, 1)
    assert limit.blowup_coefficient == pytest.approx(1.524, rel=0.02)  # [N s]
    assert limit.t_singular == pytest.approx(2.1947, abs=1e-3)
    assert abs(dk.dynamics.kernel[2]) == pytest.approx(np.sin(np.radians(31.6)), abs=0.01)  # the weight across the rods
    assert np.min(result["theta_a"]) > 0.06  # every carriage above the bed


# -- sweeps: every mechanism kind a scenario accepts ---------------------------------------------------
def _legs_three_rpr(data: dict) -> dict:
    """three_rpr.toml's tables with its robot as a robot file: kind = "legs", three length legs."""
    mechanism = data["mechanism"]
    legs = [{"type": "length", "base": b, "platform": c} for b, c in zip(mechanism["base_points"], mechanism["platform_points"])]
    return {**data, "mechanism": {"kind": "legs", "output": "planar_pose", "leg": legs}}


def test_sweep_runs_build_every_mechanism_kind_a_scenario_accepts():
    """A sweep's run is built from its tables by the scenario parser's registry: for one bundled scenario of
    every registered kind, and three_rpr.toml as a robot file (kind = "legs"), the run's robot, path, start
    and dynamic parameters are the scenario's."""
    import tomllib

    import jax

    from scpm.io.scenario import MECHANISM_KINDS, parse_scenario
    from scpm.io.sweep_runs import RunSetup

    files = {}
    for file in sorted(bundled_scenario("demo").parent.glob("*.toml")):
        data = tomllib.loads(file.read_text())
        if "mechanism" in data:
            files.setdefault(data["mechanism"]["kind"], data)
    files["legs"] = _legs_three_rpr(files["three_rpr"])
    assert set(files) == set(MECHANISM_KINDS)
    for kind, data in files.items():
        scenario = parse_scenario(data, name=kind)
        run = RunSetup(data)({})
        assert type(run.mechanism) is type(scenario.mechanism), kind
        assert run.mechanism.kind == kind and run.path.dim == scenario.mechanism.n
        for ours, theirs in ((run.mechanism, scenario.mechanism), (run.dynamics, scenario.dynamics)):
            assert jax.tree.structure(ours) == jax.tree.structure(theirs), kind
            for a, b in zip(jax.tree.leaves(ours), jax.tree.leaves(theirs)):
                np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
        assert run.s == float(scenario.q0[0]), kind


# The five-bar sweep of tests/studies/test_sweep.py (its chunk, step and duration: the same batched programs
# for the five-bar), over the start alone, once with the robot as kind = "five_bar" and once as a robot file.
FIVE_BAR_SWEEP = """
[sweep]
chunk = 4
seed = 5

[scenario]
mechanism = MECHANISM
path = {kind = "line", point = [0.0, 1.0], direction = [1.0, 0.0]}
start = {s = -0.7, working_mode = [1, -1]}
motion = {b = 1.0, duration = 3.0, step = 0.01}
dynamics = DYNAMICS

[[parameter]]
key = "start.s"
values = [-0.75, -0.7, 0.3, 0.6]
"""
FIVE_BAR = '{kind = "five_bar", a = [1.0, 0.8], l = [1.1, 0.9], m = [1.2, 1.0]}'
FIVE_BAR_DYNAMICS = "{output_mass = 1.0, elbow_masses = [0.01, 0.01], gravity = [0.0, 0.0]}"
FIVE_BAR_LEGS = (
    '{kind = "legs", output = "planar_point", leg = ['
    '{type = "arm", base = [1.0, 0.0], platform = [0.0, 0.0], arm = 1.1, rod = 1.2}, '
    '{type = "arm", base = [-0.8, 0.0], platform = [0.0, 0.0], arm = 0.9, rod = 1.0}]}'
)
LEGS_DYNAMICS = "{platform_mass = 1.0, elbow_masses = [0.01, 0.01], gravity = [0.0, 0.0]}"


@pytest.mark.slow  # the robot file's batched programs, with torques, compile for a minute or two on 2 cores
def test_a_sweep_of_a_robot_file_gives_the_built_in_robots_rows(tmp_path):
    """The same five-bar as kind = "five_bar" and as kind = "legs" (two arm legs on a planar point): the same
    rows, run by run (status, events by kind, the torques' peaks)."""
    from scpm.io.sweep_file import load_sweep
    from scpm.io.sweep_output import run_sweep

    rows = {}
    for name, mechanism, dynamics in (("five_bar", FIVE_BAR, FIVE_BAR_DYNAMICS), ("legs", FIVE_BAR_LEGS, LEGS_DYNAMICS)):
        file = tmp_path / f"{name}.toml"
        file.write_text(FIVE_BAR_SWEEP.replace("MECHANISM", mechanism).replace("DYNAMICS", dynamics))
        _, rows[name], _ = run_sweep(load_sweep(file), tmp_path / f"{name}-out", progress=False)
    assert len(rows["legs"]) == len(rows["five_bar"]) == 4
    completed = 0
    for ours, theirs in zip(sorted(rows["legs"], key=lambda r: r["run"]), sorted(rows["five_bar"], key=lambda r: r["run"])):
        assert ours.keys() == theirs.keys()
        for key, value in theirs.items():
            if isinstance(value, float):
                assert ours[key] == pytest.approx(value, rel=1e-12, abs=1e-12, nan_ok=True), key
            else:
                assert ours[key] == value, key
        completed += theirs["status"] == "completed"
    assert completed >= 3  # s = -0.75 may be out of a leg's reach; the others run
