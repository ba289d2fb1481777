"""The planner's forward-dynamics check judges slow motions as it judges fast ones."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from scpm.dynamics.analysis import trajectory_dynamics
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario
from scpm.planner.verify import forward_check


@pytest.fixture(scope="module")
def loaded_delta():
    """The bundled Delta on its vertical line, gravity on, and 13 of its states."""
    scenario = load_scenario(bundled_scenario("delta_vertical"))
    result = run_scenario(dataclasses.replace(scenario, dynamics=None))
    return scenario, result.q[::50]


@pytest.mark.parametrize("rate", [1.0, 1e-2, 1e-4])
def test_exact_efforts_pass_at_any_speed_and_wrong_ones_fail(loaded_delta, rate):
    # Slowed by `rate`, the accelerations fall as rate^2 while the efforts still hold the
    # platform against gravity: an error relative to the planned accelerations alone grew
    # as rate^-2 (6e-5 at 1e-4), though the efforts were exact to round-off.
    scenario, q = loaded_delta
    mech, params, path = scenario.mechanism, scenario.dynamics, scenario.path
    law = dataclasses.replace(scenario.law, b0=np.asarray(rate))
    tau = trajectory_dynamics(mech, params, path, law, q)["tau"]
    assert forward_check(mech, params, path, law, q, tau)["error"].max() < 1e-10
    # efforts off by 1 % of the largest one are caught, at every speed
    wrong = tau + 0.01 * np.max(np.abs(tau)) * np.sign(tau)
    assert forward_check(mech, params, path, law, q, wrong)["error"].min() > 1e-4
