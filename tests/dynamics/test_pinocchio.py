"""scpm's torques against Pinocchio's: an independent formulation of the same dynamics.

Pinocchio (PyPI package ``pin``, in the ``test`` extra; the test is skipped without it)
evaluates the legs as open serial chains by its recursive Newton-Euler algorithm and
takes the closure by Lagrange multipliers, d = S tau + C^T lambda
(``benchmarks/pinocchio_model.py``, shared with ``benchmarks/torques.py``); scpm's
route is the reduced solution (17)-(20) with derivatives by automatic differentiation.
Both are evaluated at the samples of real trajectories, the bundled ``demo`` (five-bar)
and ``fig8`` (3-RRR), at the states away from DK singularities (cond(D_x f) < 100),
where (20) is solved without noticeable damping. The joint states are scpm's
(``chain_state``); Pinocchio's forward kinematics checks that they lie on the closure.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import scpm
from scpm.dynamics.analysis import trajectory_dynamics
from scpm.io.scenario import bundled_scenario

pin = pytest.importorskip("pinocchio")

RTOL = 1e-10
"""Largest |tau_scpm - tau_pinocchio| / |tau_pinocchio| per state (norms over the
actuators). Measured: 5e-14 (five-bar), 2e-13 (3-RRR); a 1 % heavier body gives 1e-4
and more."""

REGULAR_COND = 100.0
"""cond(D_x f) below which the torques are compared."""


def _load(name: str):
    """A module of the repository's ``benchmarks`` folder (not a package), by its path."""
    path = Path(__file__).resolve().parents[2] / "benchmarks" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"benchmarks_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


pm = _load("pinocchio_model")


@dataclasses.dataclass(frozen=True)
class Run:
    scenario: scpm.Scenario
    q: np.ndarray  # (N, n+1), the regular samples
    states: dict[str, np.ndarray]  # chain_state at q

    def scpm_torques(self, params) -> np.ndarray:
        sc = self.scenario
        return trajectory_dynamics(sc.mechanism, params, sc.path, sc.law, self.q)["tau"]


def _run(name: str) -> Run:
    sc = scpm.load_scenario(bundled_scenario(name))
    result = scpm.run_scenario(dataclasses.replace(sc, dynamics=None))  # the motion only
    q = np.asarray(result.q)
    cond = trajectory_dynamics(sc.mechanism, sc.dynamics, sc.path, sc.law, q)["cond_dk"]
    q = q[cond < REGULAR_COND]
    return Run(sc, q, pm.chain_states(sc.mechanism, sc.path, sc.law, q))


@pytest.fixture(scope="module")
def demo() -> Run:
    return _run("demo")


@pytest.fixture(scope="module")
def fig8() -> Run:
    return _run("fig8")


def _five_bar_rigid_links(run: Run):
    """Uneven rigid links with inertia, elbow and output masses, gravity in the plane."""
    return run.scenario.mechanism.dynamic_parameters(
        output_mass=0.7,
        elbow_masses=(0.02, 0.05),
        arm_masses=(0.3, 0.4),
        arm_inertias=(0.01, 0.02),
        rod_masses=(0.2, 0.25),
        rod_inertias=(0.005, 0.003),
        gravity=(0.0, -9.81),
    )


def _three_rrr_rigid_links(run: Run):
    return run.scenario.mechanism.dynamic_parameters(
        plate_mass=7.0,
        plate_inertia=0.8,
        arm_masses=(3.0, 2.0, 4.0),
        rod_masses=(1.0, 1.5, 0.5),
        link_mass_position=0.3,
        arm_inertias=(0.1, 0.2, 0.05),
        rod_inertias=(0.02, 0.01, 0.03),
        gravity=(0.0, -9.81),
    )


CASES = {
    # name: (trajectory, parameters, Pinocchio's output body distributed over the tips)
    "five_bar_paper_masses": ("demo", lambda run: run.scenario.dynamics, True),
    "five_bar_paper_masses_own_output_body": ("demo", lambda run: run.scenario.dynamics, False),
    "five_bar_rigid_links_gravity": ("demo", _five_bar_rigid_links, True),
    "three_rrr_paper_masses": ("fig8", lambda run: run.scenario.dynamics, False),
    "three_rrr_rigid_links_gravity": ("fig8", _three_rrr_rigid_links, False),
    # scpm splits the plate between the legs (eq. (16)); Pinocchio keeps it one body.
    # A program of its own (distribute_output is static): slow tier.
    "three_rrr_distributed_plate": (
        "fig8",
        lambda run: dataclasses.replace(run.scenario.dynamics, distribute_output=True),
        False,
    ),
}


def _case(request, name):
    trajectory, make_params, distributed = CASES[name]
    run = request.getfixturevalue(trajectory)
    return run, make_params(run), distributed


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n == "three_rrr_distributed_plate" else n for n in CASES]
)
def test_torques_equal_pinocchio_at_regular_states(request, name):
    run, params, distributed = _case(request, name)
    tau_scpm = run.scpm_torques(params)
    tau_pin = pm.torques(run.scenario.mechanism, params, run.states, distributed=distributed)
    error = pm.relative_error(tau_scpm, tau_pin)
    print(
        f"\n  {name}: {len(error)} states, max |tau| {np.max(np.abs(tau_pin)):.3g} N m, "
        f"max relative difference {error.max():.1e} (median {np.median(error):.1e})"
    )
    assert len(error) >= 100
    assert np.all(np.isfinite(tau_scpm)) and np.all(np.isfinite(tau_pin))
    assert error.max() <= RTOL


@pytest.mark.parametrize("trajectory", ["demo", "fig8"])
def test_joint_states_lie_on_the_closure_in_pinocchio(request, trajectory):
    """Tips and anchors coincide in position, velocity and acceleration (Pinocchio's forward kinematics)."""
    run = request.getfixturevalue(trajectory)
    planar = pm.build_model(run.scenario.mechanism, run.scenario.dynamics, distributed=False)
    q, v, a = pm.joint_arrays(planar, run.states)
    gaps = pm.closure_residuals(planar, planar.model.createData(), q, v, a)
    scales = [1.0, np.max(np.abs(v)), np.max(np.abs(a))]  # m; rad/s, m/s; rad/s^2, m/s^2
    print(f"\n  {trajectory}: closure gaps {gaps.max(axis=0)} (position, velocity, acceleration)")
    for column, scale in enumerate(scales):
        assert gaps[:, column].max() <= 1e-12 * max(scale, 1.0)


@pytest.mark.parametrize(("trajectory", "body"), [("demo", "elbow_masses"), ("fig8", "plate_inertia")])
def test_a_one_percent_heavier_body_is_far_outside_the_tolerance(request, trajectory, body):
    """The comparison can fail: 1 % more on the five-bar's smallest masses (0.01 kg), or on
    the 3-RRR plate's inertia (its centre stays at the origin in fig8, so its mass does
    not act)."""
    run = request.getfixturevalue(trajectory)
    params = run.scenario.dynamics
    if body == "elbow_masses":
        chains = params.chains
        heavier = dataclasses.replace(params, chains=dataclasses.replace(chains, mass=chains.mass.at[:, 0].multiply(1.01)))
    else:
        output = params.output
        heavier = dataclasses.replace(params, output=dataclasses.replace(output, inertia=output.inertia * 1.01))
    tau_pin = pm.torques(run.scenario.mechanism, heavier, run.states)
    error = pm.relative_error(run.scpm_torques(params), tau_pin)
    print(f"\n  {trajectory}, {body} 1 % larger: max relative difference {error.max():.1e}")
    assert error.max() > 1e3 * RTOL
