"""The torque verdict's expansion radius (``scpm.dynamics.singular_limit.expansion_states``) is set by the
joints' rotation and, for a leg length, by its change relative to the legs' size: not by the unit of length;
and a single run's expansion (from the dense output's program) is the batch path's."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest

from scpm import FiveBar, LinePath, SpeedLaw
from scpm.dynamics.analysis import inverse_dynamics
from scpm.dynamics.kinematics import chain_state
from scpm.dynamics.singular_limit import RADIUS, expansion_states, singular_limit
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.mechanisms.three_rpr import DEFAULT_BASE, DEFAULT_PLATFORM, ThreeRPR
from scpm.pipeline import run_scenario
from scpm.sc.start import start_state

TURN = LinePath.create([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])  # s = phi [rad]
LAW = SpeedLaw.create(speed=1.0, max_joint_speed=1e3, b_max=1e9)  # the plate turns at 1 rad/s


@jax.jit
def _expansion(mech, path, law, q):
    offsets, _ = expansion_states(mech, path, law, q)
    return offsets, chain_state(mech, path, law, q)["dphi"]


@pytest.mark.parametrize("s", [0.3, -1.0])
def test_radius_does_not_depend_on_the_unit_of_length(s):
    """The same 3-RPR in metres and 20 times larger (or in decimetres): the same motion of the angles,
    leg lengths and rates 20 times larger, the same expansion in time."""
    offsets = []
    for scale in (1.0, 20.0):
        mech = ThreeRPR.create(scale * DEFAULT_BASE, scale * DEFAULT_PLATFORM)
        q0 = start_state(mech, TURN, s, working_mode=[1, 1, 1])
        found, rates = (np.asarray(v) for v in _expansion(mech, TURN, LAW, jnp.asarray(q0)))
        offsets.append(found)
        if scale > 1.0:
            assert np.max(np.abs(rates[:, 0])) > np.max(np.abs(rates[:, 1:])), "the scaled legs move faster than any angle"
    npt.assert_allclose(offsets[1], offsets[0], rtol=1e-9)
    assert np.max(np.abs(offsets[0])) > 0.0


def test_revolute_robots_keep_the_radius_in_rad():
    five_bar = FiveBar.create(a=(1.0, 1.0), l=(1.0, 1.0), m=(1.0, 1.0))
    path = LinePath.create([0.0, 1.0], [1.0, 0.0])
    q0 = start_state(five_bar, path, -0.4, working_mode=[1, -1])
    offsets, rates = (np.asarray(v) for v in _expansion(five_bar, path, LAW, jnp.asarray(q0)))
    npt.assert_allclose(
        np.max(np.abs(offsets)) / np.max(np.cos(np.pi * (np.arange(21) + 0.5) / 21)), RADIUS / np.max(np.abs(rates))
    )


@jax.jit
def _batch_route(mech, params, path, law, q):
    """The batch path's expansion (scpm.studies.batch): offsets, states and (20)'s terms in one program."""
    offsets, states = expansion_states(mech, path, law, q)
    terms = jax.vmap(lambda u: inverse_dynamics(mech, params, path, law, u))(states)
    return offsets, terms["d_x_f"], terms["rhs"], terms["d_theta_f"]


@pytest.mark.parametrize("name", ["fig8", "three_rpr", "fig5"])
def test_a_single_runs_verdicts_match_the_batch_paths_expansion(name):
    """Independent route: a single run takes its expansion states from the dense output's program
    (one RK4 step and PROJECTIONS projections from the event state) and their terms from the torque
    loop; the batch path from expansion_states and inverse_dynamics in one program. Same verdicts,
    orders and blow-up coefficients, at every DK event of a revolute, a leg-length and a five-bar run."""
    scenario = load_scenario(bundled_scenario(name))
    result = run_scenario(scenario)
    dk = [e for e in result.events if e.source.is_dk]
    assert dk, f"{name}: no DK event to judge"
    for event in dk:
        mine = event.to_dict()
        terms = (np.asarray(v) for v in _batch_route(scenario.mechanism, scenario.dynamics, scenario.path, scenario.law, event.q))
        other = singular_limit(event.t, *terms).to_dict()
        for key in ("torque_verdict", "det_order", "numerator_order", "blowup_exponent"):
            assert mine[key] == other[key], (name, event.t, key)
        assert mine["blowup_coefficient"] == pytest.approx(other["blowup_coefficient"], rel=1e-6, abs=1e-12)
        assert mine["t_singular"] == pytest.approx(other["t_singular"], abs=1e-12)
