"""Dynamics under the SC parameterization, each quantity checked by an independent route."""

import dataclasses
import tomllib
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import scpm
from scpm.dynamics.analysis import energy_balance, trajectory_dynamics, with_dynamics
from scpm.dynamics.kinematics import chain_state, joint_coordinates
from scpm.io.scenario import bundled_scenario, load_scenario, parse_scenario
from scpm.mechanisms.base import cos_sin, trig_once
from scpm.pipeline import ScenarioError, run_scenario
from scpm.sc.integrator import velocity
from scpm.sc.start import start_state


@pytest.fixture(scope="module")
def fig2():
    """The paper's first example with its masses (the bundled demo)."""
    scenario = load_scenario(bundled_scenario("demo"))
    return scenario, run_scenario(scenario)


def _rigid_with_gravity(mech):
    return mech.dynamic_parameters(
        output_mass=0.7,
        elbow_masses=(0.05, 0.02),
        gravity=(0.0, -9.81),
        arm_masses=(0.3, 0.2),
        arm_inertias=(0.02, 0.01),
        rod_masses=(0.1, 0.15),
        rod_inertias=(0.01, 0.003),
    )


@pytest.fixture(scope="module")
def asym_run():
    """An asymmetric five-bar on a tilted line, natural motion, with rigid links and gravity."""
    mech = scpm.FiveBar.create(a=(1.0, 0.8), l=(1.1, 0.9), m=(1.2, 1.0))
    path = scpm.LinePath.create([0.0, 1.2], [1.0, 0.3])
    law = scpm.NaturalMotion.create(0.5)
    q0 = start_state(mech, path, 0.0, working_mode=[1, -1])
    return mech, path, law, scpm.simulate(mech, path, law, q0, duration=4.0)


def _regular(out, limit=1e2):
    return out["cond_dk"] < limit


def _states(mech, path, law, q):
    return jax.jit(jax.vmap(lambda u: chain_state(mech, path, law, u)))(jnp.asarray(q))


def _energy_rate_and_power(mech, params, path, law, q):
    rate, power = jax.jit(jax.vmap(partial(energy_balance, mech, params, path, law)))(jnp.asarray(q))
    return np.asarray(rate), np.asarray(power)


def test_torques_do_not_depend_on_the_chunk_layout(fig2):
    # 5000 states run as one chunk of 4096 and one of 1024 (padded); the same states
    # one by one in other layouts (a 1024-chunk, padded) give the same numbers.
    scenario, result = fig2
    q = np.resize(result.q, (5000, result.q.shape[1]))
    args = (scenario.mechanism, scenario.dynamics, scenario.path, scenario.law)
    whole = trajectory_dynamics(*args, q)
    for rows in (slice(0, 700), slice(4090, 4100), slice(4990, 5000)):
        part = trajectory_dynamics(*args, q[rows])
        for name in ("tau", "w_a", "cond_dk", "dtheta_p"):
            np.testing.assert_allclose(part[name], whole[name][rows], rtol=1e-13, atol=0, err_msg=name)
    assert whole["tau"].shape == (5000, 2)


def test_trig_once_changes_the_program_not_the_values():
    # Inside trig_once (the torque loop's trace) cos_sin divides its pair by a runtime 1,
    # so XLA keeps one copy of each sin and cos; the values and derivatives are the same
    # bits, and the choice ends with the context, also when it is left by an exception.
    angles = jnp.linspace(-4.0, 4.0, 9)

    def pair_and_rates(u):
        return jax.jvp(lambda a: jnp.stack(cos_sin(a)), (u,), (jnp.ones_like(u),))

    def divides():  # traced afresh: jit keeps one trace per function
        return "divide" in jax.jit(lambda u: pair_and_rates(u)).lower(angles).as_text()

    plain = pair_and_rates(angles)
    assert not divides()
    with trig_once():
        assert divides()
        once = pair_and_rates(angles)
    with pytest.raises(RuntimeError), trig_once():
        raise RuntimeError
    assert not divides()
    for a, b in zip(plain, once):
        assert np.array_equal(np.asarray(a), np.asarray(b))


def test_distributed_output_mass_gives_the_same_torque(asym_run):
    mech, path, law, result = asym_run
    params = _rigid_with_gravity(mech)
    own = dataclasses.replace(params, distribute_output=False)
    a = trajectory_dynamics(mech, params, path, law, result.q)
    b = trajectory_dynamics(mech, own, path, law, result.q)
    regular = _regular(a)
    scale = np.max(np.abs(a["tau"][regular]))
    np.testing.assert_allclose(a["tau"][regular], b["tau"][regular], rtol=0, atol=1e-11 * scale)
    # the multipliers differ: the output body has its own equation in one of them
    assert np.max(np.abs(a["w_a"][regular] - b["w_a"][regular])) > 1e-6 * np.max(np.abs(a["w_a"][regular]))


def test_passive_rates_from_12_equal_derivative_of_geometry(asym_run):
    mech, path, law, result = asym_run

    def geometric(u):
        return joint_coordinates(mech, path.point(u[0]), u[1:])

    def both(u):
        dq = velocity(mech, path, law, u)
        _, d_geo = jax.jvp(geometric, (u,), (dq,))
        return d_geo, chain_state(mech, path, law, u)["dphi"]

    d_geo, d_12 = (np.asarray(v) for v in jax.jit(jax.vmap(both))(jnp.asarray(result.q)))
    np.testing.assert_allclose(d_12, d_geo, rtol=1e-10, atol=1e-10 * np.abs(d_geo).max())


def test_exact_accelerations_agree_with_numerical_differentiation(asym_run):
    mech, path, law, _ = asym_run
    q0 = start_state(mech, path, 0.0, working_mode=[1, -1])
    errors = []
    for step in (0.01, 0.005):
        result = scpm.simulate(mech, path, law, q0, duration=2.0, step=step)
        exact = trajectory_dynamics(mech, _rigid_with_gravity(mech), path, law, result.q)
        numeric = trajectory_dynamics(mech, _rigid_with_gravity(mech), path, law, result.q, derivatives="numerical", t=result.t)
        inner = slice(2, -2)
        regular = _regular(exact, 1e2)[inner]
        errors.append(np.max(np.abs(exact["ddtheta_p"][inner] - numeric["ddtheta_p"][inner])[regular]))
        assert np.max(np.abs(exact["tau"][inner] - numeric["tau"][inner])[regular]) < 1e-2 * np.max(np.abs(exact["tau"]))
    assert 3.0 < errors[0] / errors[1] < 5.0, "central differences: second order in the step"


def test_torque_peaks_at_the_dual_self_motion(fig2):
    scenario, result = fig2
    tau = np.max(np.abs(result["tau"]), axis=1)
    assert np.all(np.isfinite(result["tau"]))
    peak = int(np.argmax(tau))
    dual = [e for e in result.events if e.kind.value == "dual_self_motion"]
    assert min(abs(result.t[peak] - e.t) for e in dual) <= 0.011
    assert tau[peak] > 1e4
    assert tau[peak] > 1e3 * np.median(tau)
    assert result["ill_conditioned"][peak]
    for e in dual:
        assert e.torque_verdict == "torque_infeasible"
        np.testing.assert_allclose(np.abs(e.dynamics.kernel), [1.0, 0.0], atol=1e-6)


def test_aligned_rods_on_the_vertical_line_are_torque_consistent():
    mech = scpm.FiveBar.create(a=(1.0, 1.0), l=(1.0, 1.0), m=(1.12, 1.12))
    path = scpm.LinePath.create([0.0, 0.0], [0.0, 1.0])
    law = scpm.NaturalMotion.create(1.0)
    q0 = start_state(mech, path, -0.5, working_mode=[-1, 1])
    params = mech.dynamic_parameters()
    result = with_dynamics(scpm.simulate(mech, path, law, q0, duration=5.0), mech, params, path, law)
    aligned = [e for e in result.events if e.kind.value == "dk_masked" and abs(abs(e.x[1]) - 1.12) < 1e-6]
    assert len(aligned) == 1
    event = aligned[0]
    np.testing.assert_allclose(np.cos(event.theta_a), [-1.0, 1.0], atol=1e-6)  # -pi and 0
    assert event.torque_verdict == "torque_consistent"
    # the torque is smooth across it: no spike in the samples around the event
    k = int(round(event.t / 0.01))
    window = result["tau"][k - 10 : k + 11]
    assert np.max(np.abs(np.diff(window, axis=0))) < 0.2 * np.max(np.abs(result["tau"][: 3 * k]))
    assert np.max(np.abs(window)) <= 2.0 * np.max(np.abs(window[[0, -1]]))


def test_dual_self_motion_crossing_is_torque_infeasible():
    mech = scpm.FiveBar.create(a=(1.0, 1.0), l=(1.0, 1.0), m=(1.12, 1.12))
    path = scpm.LinePath.create([0.0, 0.0], [0.0, 1.0])
    law = scpm.NaturalMotion.create(1.0)
    q0 = start_state(mech, path, -0.5, working_mode=[1, -1])
    result = with_dynamics(scpm.simulate(mech, path, law, q0, duration=5.0), mech, mech.dynamic_parameters(), path, law)
    dual = [e for e in result.events if e.kind.value == "dual_self_motion"]
    assert len(dual) == 1 and dual[0].contact == "crossing"
    assert dual[0].torque_verdict == "torque_infeasible"
    assert np.all(np.isfinite(result["tau"]))


DEMO = bundled_scenario("demo").read_text()


@pytest.mark.parametrize(
    ("replace", "field"),
    [
        (("output_mass = 1.0", "output_mass = -1.0"), "dynamics.output_mass:"),
        (("elbow_masses = [0.01, 0.01]", "elbow_masses = [0.01]"), "dynamics.elbow_masses:"),
        (("gravity = [0.0, 0.0]", "gravity = [0.0, 0.0, 1.0]"), "dynamics.gravity:"),
        (("gravity = [0.0, 0.0]", "gravty = [0.0, 0.0]"), "dynamics.gravty:"),
        (("gravity = [0.0, 0.0]", 'gravity = [0.0, 0.0]\nderivatives = "spline"'), "dynamics.derivatives:"),
    ],
)
def test_bad_dynamics_keys_name_the_field(replace, field):
    with pytest.raises(ScenarioError, match=f"^{field}"):
        parse_scenario(tomllib.loads(DEMO.replace(*replace)))
