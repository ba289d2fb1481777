"""The generic suite: every registered mechanism runs the same checks of its SC motion and dynamics.

Parametrized over ``scpm.mechanisms.MECHANISMS``, so a newly registered kind is picked
up at once and must add its entry to ``CASES`` (a bundled scenario, or its class
defaults with a path, a time law and a start). For each kind, on a short corrected RK4
run from the case's start (``N_STEPS`` steps) and ``N_STATES`` of its samples:

- the closure h(q) = 0 at inverse-kinematics solutions, and along the run;
- D_q h against central differences, D_theta f diagonal, D_x f against central
  differences in the mechanism's chart;
- D_q h n = 0 and n equal to the signed maximal minors (``null_vector_minors``);
- the energy balance d/dt (T + V) = sum tau_i theta_ai' (torques and gravity) and the
  independent constrained formulation equal to the reduced one, at regular states.

Each check is one compiled call over the states (``generic.py``); the kinematic and
dynamic quantities are computed once per kind and shared by the tests that read them.
The 1e5-step residual run and the many-state dynamics are ``slow``. Run with ``-s`` to
see the measured figures.
"""

from __future__ import annotations

import dataclasses
import inspect
from collections.abc import Callable

import numpy as np
import numpy.testing as npt
import pytest
from generic import (
    check_augmented_jacobian_and_null_vector,
    check_constrained_formulation,
    check_energy_balance,
    check_output_jacobian,
    corrected_run,
    dynamic_quantities,
    kinematic_quantities,
    long_run_residual,
    spread,
)

import scpm
from scpm.errors import ScpmError
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.mechanisms import MECHANISMS, Delta, FiveBar, Hexa, Mechanism, ThreeRRR
from scpm.mechanisms.inertia import DynamicParameters
from scpm.mechanisms.three_rrr import equilateral_triangle
from scpm.paths import LinePath, Path, PoseLinePath
from scpm.sc.start import start_state
from scpm.sc.timelaw import TimeLaw

N_STEPS = 200  # of the default tier's run
N_STATES = 8  # per check (and as many off the closure for the kinematics): one compiled call per kind
SLOW_STEPS = 100_000
SLOW_STATES = 64


@dataclasses.dataclass(frozen=True)
class Case:
    """A mechanism with a path, a time law, a start on the closure and dynamic parameters."""

    mech: Mechanism
    path: Path
    law: TimeLaw
    q0: np.ndarray
    params: DynamicParameters
    step: float = 0.01
    regular_cond: float = 1e2  # cond(D_x f) below which a state counts as regular for the dynamics


def scenario_case(name: str, **options) -> Case:
    """The bundled scenario's mechanism, path, law, start, dynamics and step."""
    scenario = load_scenario(bundled_scenario(name))
    assert scenario.dynamics is not None, f"{name}: the generic suite needs a [dynamics] table"
    return Case(scenario.mechanism, scenario.path, scenario.law, scenario.q0, scenario.dynamics, scenario.step, **options)


def default_case(kind: str, path: Path, law: TimeLaw, *, s: float = 0.0, working_mode=None, dynamics=None, **options) -> Case:
    """The class defaults (``create()``, ``dynamic_parameters(**dynamics)``) on ``path`` from g(s)."""
    mech = MECHANISMS[kind].create()
    q0 = start_state(mech, path, s, working_mode=np.ones(mech.n) if working_mode is None else working_mode)
    return Case(mech, path, law, q0, mech.dynamic_parameters(**(dynamics or {})), **options)


SPEED = scpm.SpeedLaw.create(speed=1.0, max_joint_speed=3.0)
NATURAL = scpm.NaturalMotion.create(1.0)

CASES: dict[str, Callable[[], Case]] = {
    "five_bar": lambda: scenario_case("fig2"),
    "three_rrr": lambda: scenario_case("fig8"),
    "delta": lambda: scenario_case("delta_vertical"),
    "hexa": lambda: scenario_case("hexa_rotation", regular_cond=1e3),
    # The legs' strokes bound no motion, so a path with a translation would carry them off to
    # arbitrary lengths over the slow tier's long run; the bundled scenarios turn the platform about
    # a fixed point (the 3-RPR, in a vertical plane, through the DK singularity at a quarter turn,
    # whose states the dynamics skip) and about the vertical (the Gough-Stewart), which stays bounded.
    "three_rpr": lambda: scenario_case("three_rpr"),
    "gough_stewart": lambda: scenario_case("gough_stewart", regular_cond=1e3),
    # The 3-PRR turns about its centre through the dual self-motion of concurrent rods, the
    # linear Delta moves its effector away from tower 1 to an IK singularity and back; the
    # rods' reach bounds both motions (the output reverses at the legs' IK singularities), as
    # the slow tier's long run needs.
    "three_prr": lambda: scenario_case("three_prr"),
    "linear_delta": lambda: scenario_case("linear_delta"),
}
"""Per registered kind: how to build its case. Prefer a bundled scenario."""

LONG_RUN_CASES: dict[str, Callable[[], Case]] = {
    # linear_delta.toml's line, continued past its 2.6 s window, reaches a stationary point at
    # t = 3.25 s: rods 2 and 3 horizontal at once (the line is the layout's symmetry axis), where
    # D_q h loses rank and a corrected run's residual stays at 2.6e-9 (the exact flow never
    # leaves the point; a run stops there). The long runs take a tilted line, which the rods'
    # reach bounds as well, with the same programs.
    "linear_delta": lambda: default_case(
        "linear_delta",
        LinePath.create([0.01, -0.02, 0.05], [0.3, 0.2, 0.5]),
        scpm.SpeedLaw.create(speed=0.2, max_joint_speed=1.0),
    ),
}
"""Per kind whose case's path meets a stationary point within the slow tier's long runs: the case they take."""


def _five_bar_asym() -> Case:
    mech = FiveBar.create(a=(1.0, 0.8), l=(1.1, 0.9), m=(1.2, 1.0))
    path = LinePath.create([0.0, 1.0], [1.0, 0.0])
    params = mech.dynamic_parameters(
        output_mass=1.3,
        elbow_masses=(0.02, 0.015),
        arm_masses=(0.3, 0.2),
        arm_inertias=(0.01, 0.02),
        rod_masses=(0.1, 0.15),
        rod_inertias=(0.003, 0.001),
        gravity=(0.0, -9.81),
        distribute_output=False,
    )
    return Case(mech, path, NATURAL, start_state(mech, path, 0.0, working_mode=[1, -1]), params)


def _three_rrr_asym() -> Case:
    base = equilateral_triangle(2.0) + np.array([[0.05, -0.03], [-0.04, 0.02], [0.03, 0.06]])
    plate = equilateral_triangle(1.0) + np.array([[0.02, 0.01], [-0.03, 0.02], [0.01, -0.04]])
    mech = ThreeRRR.from_points(base, plate, (0.75, 0.7, 0.65), (0.7, 0.8, 0.72))
    path = LinePath.create([0.05, -0.02, -0.5], [0.3, 0.2, 1.0])
    params = mech.dynamic_parameters(
        plate_mass=7.0,
        plate_inertia=0.8,
        arm_masses=(3.0, 2.0, 4.0),
        rod_masses=(1.0, 1.5, 0.5),
        link_mass_position=0.3,
        arm_inertias=(0.1, 0.2, 0.05),
        rod_inertias=(0.02, 0.0, 0.07),
        gravity=(0.0, -9.81),
    )
    return Case(mech, path, NATURAL, start_state(mech, path, 0.0, working_mode=[1, -1, 1]), params)


def _delta_asym() -> Case:
    mech = Delta.from_legs(
        np.radians([3.0, 118.0, 245.0]), (0.21, 0.19, 0.2), (0.05, 0.06, 0.045), (0.36, 0.33, 0.35), (0.82, 0.78, 0.8)
    )
    path = LinePath.create([0.03, -0.02, -0.8], [0.3, -0.2, 1.0])
    params = mech.dynamic_parameters(
        platform_mass=1.3,
        arm_masses=(0.5, 0.3, 0.45),
        arm_inertias=(0.006, 0.003, 0.005),
        rod_masses=(0.15, 0.25, 0.2),
        rod_inertias=(0.01, 0.02, 0.005),
        gravity=(0.3, -0.2, -9.81),
        distribute_output=True,
    )
    return Case(mech, path, NATURAL, start_state(mech, path, 0.0, working_mode=[1, -1, 1]), params)


def _hexa_asym() -> Case:
    default = Hexa.create()
    rng = np.random.default_rng(7)
    mech = Hexa.from_legs(
        np.asarray(default.base) + rng.normal(scale=0.01, size=(6, 3)) * [1, 1, 0],
        default.axis,
        default.outward,
        np.asarray(default.plate) + rng.normal(scale=0.005, size=(6, 3)),
        0.2 + rng.uniform(-0.01, 0.01, 6),
        0.45 + rng.uniform(-0.02, 0.02, 6),
    )
    path = PoseLinePath.create([0.02, -0.01, -0.47], [0.05, -0.03, 0.1], [0.1, 0.05, 0.2], [0.3, -0.2, 0.6])
    # The platform a rigid body of its own: its equation in twist coordinates, (16) with inertial terms.
    params = mech.dynamic_parameters(
        platform_mass=1.4,
        platform_inertia=(0.005, 0.006, 0.009),
        arm_masses=(0.3, 0.25, 0.35, 0.3, 0.28, 0.32),
        rod_masses=(0.1, 0.12, 0.08, 0.1, 0.11, 0.09),
        gravity=(0.2, 0.1, -9.81),
        distribute_output=False,
    )
    return Case(mech, path, SPEED, start_state(mech, path, 0.0, working_mode=[1] * 6), params, regular_cond=1e3)


VARIANTS: dict[str, Callable[[], Case]] = {
    "five_bar/asym": _five_bar_asym,
    "three_rrr/asym": _three_rrr_asym,
    "delta/asym": _delta_asym,
    "hexa/asym": _hexa_asym,
}
"""Optional demanding variants, "kind/name": every length different (catches swapped legs
and rows), every link with mass and inertia, gravity, the other treatment of the output
body. Where the static structure matches the kind's case they share its programs."""

SLOW_VARIANTS = {"three_rrr/asym", "delta/asym"}
"""Variants whose programs differ from their kind's case (another body layout or output
treatment), so they compile for a minute or more: the slow tier. five_bar/asym (rigid links,
gravity, an output body of its own) and hexa/asym (the HEXA case's programs) stay default."""

ENTRIES = sorted(MECHANISMS) + [
    pytest.param(name, marks=pytest.mark.slow) if name in SLOW_VARIANTS else name for name in sorted(VARIANTS)
]


def report(kind: str, check: str, value) -> None:
    print(f"\n  {kind:20s} {check:38s} {value}")


def test_every_registered_kind_has_a_case():
    missing = sorted(set(MECHANISMS) - set(CASES))
    assert not missing, f"registered mechanisms without an entry in CASES of {__file__}: {missing}"


@pytest.mark.parametrize("registered", sorted(MECHANISMS))
def test_bad_create_arguments_raise_one_line_scpm_errors_naming_the_argument(registered):
    """Every parameter of every registered kind's ``create``, as NaNs of its default's shape and as an array of
    another shape: an :class:`scpm.errors.ScpmError` (a ``ValueError`` too) whose field is the parameter."""
    cls = MECHANISMS[registered]
    defaults = inspect.signature(cls.create).parameters
    for name in cls.parameter_names:
        default = np.asarray(defaults[name].default, dtype=float)
        for bad in (np.full(default.shape, np.nan), np.ones(default.shape + (2,) if default.ndim else (2, 2))):
            with pytest.raises(ScpmError) as caught:
                cls.create(**{name: bad.tolist()})
            assert isinstance(caught.value, ValueError)
            assert caught.value.field == name and "\n" not in str(caught.value), f"{registered}.{name}: {caught.value}"


@pytest.fixture(scope="module", params=ENTRIES)
def kind(request) -> str:
    """A registered kind, or "kind/variant"."""
    return request.param


@pytest.fixture(scope="module")
def case(kind) -> Case:
    registered = kind.split("/")[0]
    if kind not in CASES and kind not in VARIANTS:
        pytest.fail(f"{kind}: registered in scpm.mechanisms.MECHANISMS but has no entry in CASES of {__file__}")
    built = (CASES | VARIANTS)[kind]()
    assert isinstance(built.mech, MECHANISMS[registered]), f"{kind}: the case builds a {type(built.mech).__name__}"
    return built


@pytest.fixture(scope="module")
def run(case):
    """(samples, residual at each) of N_STEPS corrected RK4 steps from the case's start."""
    return corrected_run(case.mech, case.path, case.law, case.q0, n_steps=N_STEPS, step=case.step)


@pytest.fixture(scope="module")
def states(run):
    """N_STATES samples spread over the run (the start included), on the closure."""
    qs, _ = run
    return qs[spread(np.arange(len(qs)), N_STATES)]


@pytest.fixture(scope="module")
def off_closure(states):
    """The states with s and theta_a moved at random by about 0.05: D_q h and n hold off the closure too."""
    return states + np.random.default_rng(20240517).normal(scale=0.05, size=states.shape)


@pytest.fixture(scope="module")
def kinematics(case, states, off_closure):
    """kinematic_quantities at the states and then their off-closure copies: one compiled call."""
    return kinematic_quantities(case.mech, case.path, np.concatenate([states, off_closure]))


@pytest.fixture(scope="module")
def regular_states(case, kinematics, states):
    """N_STATES states of the run where D_x f is well conditioned (repeats where fewer)."""
    jac = check_output_jacobian(case.mech, kinematics["x"][:N_STATES], states[:, 1:])
    regular = np.nonzero(np.linalg.cond(jac) < case.regular_cond)[0]
    assert len(regular) >= N_STATES // 2, f"only {len(regular)} of {N_STATES} states regular: choose another case"
    return states[spread(regular, N_STATES)]


@pytest.fixture(scope="module")
def dynamics(case, regular_states):
    return dynamic_quantities(case.mech, case.params, case.path, case.law, regular_states)


# -- kinematics ------------------------------------------------------------------------------
def test_run_moves(kind, run):
    qs, _ = run
    assert len(qs) == N_STEPS + 1, f"{kind}: the run stopped after {len(qs) - 1} steps"
    assert np.ptp(qs[:, 0]) > 1e-3, f"{kind}: the path parameter does not move"


def test_closure_at_inverse_kinematics_solutions(kind, case, states, kinematics):
    worst = np.max(np.abs(kinematics["ik_residual"][:N_STATES]))
    report(kind, "max |h| at IK solutions", f"{worst:.1e}")
    if worst >= 1e-12:  # seen once in CI (three_rrr, 2.5), not reproduced: say which input or call differed
        again = kinematic_quantities(case.mech, case.path, states)
        rebuilt = (CASES | VARIANTS)[kind]()
        raise AssertionError(
            f"{kind}: max |h| at IK solutions {worst:.3g}; the same call again {np.abs(again['ik_residual']).max():.3g}; "
            f"q0 {case.q0.tolist()} (rebuilt {np.asarray(rebuilt.q0).tolist()}); states[:2] {states[:2].tolist()}; "
            f"x[:2] {kinematics['x'][:2].tolist()}; residual at the states {np.abs(kinematics['residual'][:N_STATES]).max():.3g}"
        )


def test_closure_residual_along_a_corrected_run(kind, run):
    worst = float(run[1].max())
    report(kind, f"max |h| over {N_STEPS} corrected steps", f"{worst:.1e}")
    assert worst <= 1e-10


def test_augmented_jacobian_null_vector_and_minors(kind, case, kinematics, states, off_closure):
    # the states of the kinematics fixture: the program it compiled
    errors = check_augmented_jacobian_and_null_vector(case.mech, case.path, np.concatenate([states, off_closure]))
    report(kind, "|D_q h - FD| / |D_q h|", f"{errors['jacobian']:.1e}")
    report(kind, "|D_q h n| / (|D_q h| |n|)", f"{errors['kernel']:.1e}")
    report(kind, "max |n - minors| / |n|", f"{errors['minors']:.1e}")


def test_d_theta_f_is_diagonal(case, kinematics):
    n = case.mech.n
    off = ~np.eye(n, dtype=bool)
    npt.assert_array_equal(kinematics["dense_jacobian"][:, :, 1:][:, off], 0.0)
    npt.assert_allclose(kinematics["fd_jacobian"][:, :, 1:][:, off], 0.0, atol=1e-9)
    # The two-pass D_q h builds the diagonal in; the dense one finds it.
    npt.assert_allclose(
        kinematics["jacobian"], kinematics["dense_jacobian"], rtol=0, atol=1e-13 * np.abs(kinematics["jacobian"]).max()
    )


def test_output_jacobian_against_central_differences(kind, case, kinematics, states):
    jac = check_output_jacobian(case.mech, kinematics["x"][:N_STATES], states[:, 1:])
    report(kind, "cond(D_x f) over the states", f"{np.linalg.cond(jac).min():.1f} .. {np.linalg.cond(jac).max():.3g}")


# -- dynamics --------------------------------------------------------------------------------
def test_energy_balance(kind, case, regular_states, dynamics):
    error = check_energy_balance(case.mech, case.params, case.path, case.law, regular_states)
    report(kind, "max |P - dE/dt| / max |dE/dt|", f"{error:.1e} (scale {np.max(np.abs(dynamics['rate'])):.3g} W)")


def test_reduced_equals_constrained_formulation(kind, case, regular_states):
    error = check_constrained_formulation(
        case.mech, case.params, case.path, case.law, regular_states, regular_cond=case.regular_cond
    )
    report(kind, "max |tau - tau_constrained| / |tau|", f"{error:.1e}")


# -- slow tier -------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def long_case(kind, case) -> Case:
    """The case of the long runs: the kind's, or its entry in LONG_RUN_CASES."""
    return LONG_RUN_CASES[kind]() if kind in LONG_RUN_CASES else case


@pytest.mark.slow
def test_closure_residual_over_1e5_steps(kind, long_case):
    case = long_case
    residual, samples = long_run_residual(case.mech, case.path, case.law, case.q0, n_steps=SLOW_STEPS, step=case.step)
    report(kind, f"max |h| over {SLOW_STEPS} corrected steps", f"{residual:.1e}")
    assert samples == SLOW_STEPS + 1
    assert residual <= 1e-10


@pytest.mark.slow
def test_many_states(kind, long_case):
    """Every check at SLOW_STATES samples of a 2000-step run."""
    case = long_case
    qs, residual = corrected_run(case.mech, case.path, case.law, case.q0, n_steps=2000, step=case.step)
    assert residual.max() <= 1e-10
    states = qs[spread(np.arange(len(qs)), SLOW_STATES)]
    check_augmented_jacobian_and_null_vector(case.mech, case.path, states)
    kin = kinematic_quantities(case.mech, case.path, states)
    assert np.max(np.abs(kin["ik_residual"])) < 1e-12
    jac = check_output_jacobian(case.mech, kin["x"], states[:, 1:])
    regular = states[np.linalg.cond(jac) < case.regular_cond]
    assert len(regular) >= SLOW_STATES // 2
    energy = check_energy_balance(case.mech, case.params, case.path, case.law, regular)
    formulations = check_constrained_formulation(
        case.mech, case.params, case.path, case.law, regular, regular_cond=case.regular_cond
    )
    report(kind, f"{len(regular)} states: energy, formulations", f"{energy:.1e}, {formulations:.1e}")
