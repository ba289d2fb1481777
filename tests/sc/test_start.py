"""Start states: an explicit angle matches modulo 2 pi, an explicit length as it is; the sweep's batched
starts follow the same rule; a leg-length robot needs no working mode."""

from __future__ import annotations

import itertools

import numpy as np
import numpy.testing as npt
import pytest

from scpm import FiveBar, LinePath
from scpm.mechanisms.three_rpr import ThreeRPR
from scpm.sc.events import EventOptions
from scpm.sc.start import ANGLE_MATCH, StartStateError, start_state
from scpm.sc.timelaw import NaturalMotion
from scpm.studies.batch import Structure
from scpm.studies.sweep_rows import SweepRun, start_states

TURN = LinePath.create([0.05, -0.02, 0.3], [0.0, 0.0, 1.0])  # s = phi [rad]


@pytest.fixture(scope="module")
def rpr():
    return ThreeRPR.create()


def test_a_length_is_no_angle(rpr):
    """Leg lengths 2 pi longer than the solution are not the solution (they were, wrapped modulo 2 pi)."""
    rho = start_state(rpr, TURN, 0.1, working_mode=[1, 1, 1])[1:]
    with pytest.raises(StartStateError, match=r"length 7\.\d+ m of sub-chain 1 is no inverse-kinematics solution") as info:
        start_state(rpr, TURN, 0.1, theta_a=rho + 2.0 * np.pi)
    assert info.value.argument == "theta_a" and "\n" not in str(info.value)
    with pytest.raises(StartStateError, match="sub-chain 2"):
        start_state(rpr, TURN, 0.1, theta_a=rho + [0.0, -2.0 * np.pi, 0.0])
    # Within the tolerance, the start is the solution itself: on the closure to round-off.
    q0 = start_state(rpr, TURN, 0.1, theta_a=rho + 0.5 * ANGLE_MATCH)
    npt.assert_array_equal(q0[1:], rho)
    with pytest.raises(StartStateError, match="sub-chain 3"):
        start_state(rpr, TURN, 0.1, theta_a=rho + [0.0, 0.0, 2.0 * ANGLE_MATCH])


def test_an_angle_still_matches_modulo_a_turn():
    five_bar = FiveBar.create(a=(1.0, 1.0), l=(1.0, 1.0), m=(1.0, 1.0))
    path = LinePath.create([0.0, 1.0], [1.0, 0.0])
    theta = start_state(five_bar, path, -0.7, working_mode=[1, -1])[1:]
    q0 = start_state(five_bar, path, -0.7, theta_a=theta + [2.0 * np.pi, -2.0 * np.pi])
    npt.assert_allclose(q0[1:], theta + [2.0 * np.pi, -2.0 * np.pi], rtol=0, atol=1e-14)  # the caller's turn is kept
    with pytest.raises(StartStateError, match=r"^angle .* rad of sub-chain 1"):
        start_state(five_bar, path, -0.7, theta_a=theta + [0.01, 0.0])
    # Two branches: the start needs one of them.
    with pytest.raises(StartStateError, match="give exactly one of theta_a and working_mode"):
        start_state(five_bar, path, -0.7)


def test_a_leg_length_robot_needs_no_working_mode(rpr):
    """One positive solution rho_i = |P_i - A_i|: both branches agree, so neither argument is needed."""
    npt.assert_array_equal(start_state(rpr, TURN, 0.4), start_state(rpr, TURN, 0.4, working_mode=[1, -1, 1]))


def test_sweep_starts_follow_the_same_rule(rpr):
    structure = Structure(
        n_steps=1, correction_iterations=1, stop_at_stationary=True, event_options=EventOptions(), with_dynamics=False
    )
    rho = start_state(rpr, TURN, 0.2)[1:]
    common = dict(mechanism=rpr, path=TURN, law=NaturalMotion.create(1.0), dynamics=None, s=0.2, step=0.01, structure=structure)
    runs = [
        SweepRun(**common, theta_a=rho + 2.0 * np.pi),
        SweepRun(**common, theta_a=rho + 1e-4),
        SweepRun(**common),
    ]
    q0, errors = start_states(runs)
    assert isinstance(errors[0], StartStateError) and "length" in str(errors[0])
    assert errors[1] is None and errors[2] is None
    npt.assert_array_equal(q0[1, 1:], rho)
    npt.assert_array_equal(q0[2, 1:], rho)


def test_sweep_starts_sharing_a_rule_start_at_once_as_one_by_one():
    # the runs of a sweep mostly share theta_a or working_mode: started as a group, each start
    # is what it is alone, and one that fails (out of reach, no such angle) fails alone
    mech, path = FiveBar.create(a=(1.0, 1.0), l=(1.0, 1.0), m=(1.0, 1.0)), LinePath.create([0.0, 1.0], [1.0, 0.0])
    structure = Structure(
        n_steps=1, correction_iterations=1, stop_at_stationary=True, event_options=EventOptions(), with_dynamics=False
    )
    common = dict(mechanism=mech, path=path, law=NaturalMotion.create(1.0), dynamics=None, step=0.01, structure=structure)
    rng = np.random.default_rng(5)
    good = rng.uniform(-0.69, 0.69, 12)
    some_out = good.copy()
    some_out[[3, 8]] = [-1.5, 1.4]  # out of reach of a sub-chain
    theta = start_state(mech, path, 0.1, working_mode=[1, -1])[1:]
    rules = ({"working_mode": np.array([1, -1])}, {"working_mode": np.array([-1, 1])}, {"theta_a": theta + 2.0 * np.pi})
    for rule, starts in itertools.product(rules, (good, some_out)):
        runs = [SweepRun(**common, s=float(s), **rule) for s in starts]
        q0, errors = start_states(runs)
        for run, start, error in zip(runs, q0, errors):
            try:
                alone = start_state(mech, path, run.s, theta_a=run.theta_a, working_mode=run.working_mode)
            except StartStateError as exc:
                assert error is not None and str(error) == str(exc) and not start.any()
                continue
            assert error is None
            npt.assert_array_equal(start, alone)
        failed = sum(e is not None for e in errors)
        if "theta_a" in rule:
            assert failed >= 10
        else:
            assert failed == (2 if starts is some_out else 0)
