"""The planar 3-RPR built from legs: kinematics, Jacobians, the DK singularity of concurrent legs, dynamics.

Reference geometry is written independently with numpy from the module docstring:
P_i = (x, y) + R(phi) c_i, rho_i = |P_i - A_i|, and the leg lines through A_i and P_i.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest
from generic import (
    batched_chains,
    batched_constraint,
    batched_dk,
    batched_ik,
    batched_reach,
    batched_working_mode,
    check_augmented_jacobian_and_null_vector,
    check_constrained_formulation,
    check_energy_balance,
    check_output_jacobian,
    long_run_residual,
    spread,
)

import scpm
from scpm.dynamics.kinematics import joint_coordinates
from scpm.dynamics.reduced import reduced_dynamics
from scpm.mechanisms import MECHANISMS
from scpm.mechanisms.three_rpr import DEFAULT_BASE, DEFAULT_PLATFORM, ThreeRPR, reference_pose
from scpm.paths import LinePath
from scpm.sc.integrator import integrate
from scpm.sc.nullspace import output_jacobian

ROTATION = LinePath.create([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])  # s = phi [rad]
ROTATION_OFF_CENTRE = LinePath.create([0.12, -0.07, 0.0], [0.0, 0.0, 1.0])
ROTATION_ASYM = LinePath.create([0.05, -0.03, 0.2], [0.0, 0.0, 1.0])
TILTED = LinePath.create([0.05, -0.03, 0.2], [0.3, 0.2, 0.6])
SPEED = scpm.SpeedLaw.create(speed=1.0, max_joint_speed=3.0)


@pytest.fixture(scope="module")
def default():
    return ThreeRPR.create()


@pytest.fixture(scope="module")
def asym():
    """Every attachment moved, triangles not similar, stroke limits: catches swapped legs and rows."""
    rng = np.random.default_rng(11)
    return ThreeRPR.create(
        DEFAULT_BASE + rng.normal(scale=0.05, size=(3, 2)),
        DEFAULT_PLATFORM + rng.normal(scale=0.03, size=(3, 2)),
        stroke=[[0.4, 1.6], [0.5, 1.5], [0.45, 1.55]],
    )


def start(mech, path, s):
    x = path.point(jnp.asarray(s))
    return np.concatenate([[s], np.asarray(mech.inverse_kinematics(x, jnp.ones(3)))])


def np_rot(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def np_platform(mech, x):
    return np.asarray(x[:2]) + np.asarray(mech.legs.plate) @ np_rot(x[2]).T


def random_poses(rng, count, spread_xy=0.2):
    return np.column_stack([rng.uniform(-spread_xy, spread_xy, (count, 2)), rng.uniform(-1.2, 1.2, count)])


def concurrency(mech, x):
    """det of the three leg lines' homogeneous coefficients l_i = (A_i, 1) x (P_i, 1): zero exactly when
    the lines meet in one point or are parallel; independent of D_x f."""
    base, plate = np.asarray(mech.legs.base), np_platform(mech, x)
    lines = np.cross(np.column_stack([base, np.ones(3)]), np.column_stack([plate, np.ones(3)]))
    return np.linalg.det(lines / np.linalg.norm(lines, axis=1, keepdims=True))


_DET_DX_F = jax.jit(
    jax.vmap(lambda mech, x: jnp.linalg.det(output_jacobian(mech, x, mech.inverse_kinematics(x, jnp.ones(3)))), (None, 0))
)


# -- kinematics ----------------------------------------------------------------------------------
def test_registered_reference_pose_and_units(default):
    assert MECHANISMS["three_rpr"] is ThreeRPR
    assert default.actuator_units == ("m",) * 3 and default.effort_units == ("N",) * 3
    x = jnp.asarray(reference_pose(DEFAULT_BASE))
    theta = default.inverse_kinematics(x, jnp.ones(3))
    npt.assert_allclose(np.asarray(theta), np.sqrt(1.0 + 0.09), rtol=1e-14)  # c_i is perpendicular to A_i
    npt.assert_allclose(np.asarray(default.passive_joints(x, theta)), 0.0, atol=1e-15)


def test_inverse_kinematics_reach_and_working_mode(default, asym, rng):
    for mech in (default, asym):
        xs = random_poses(rng, 50)
        thetas = np.asarray(batched_ik(mech, jnp.asarray(xs), jnp.ones((50, 3))))
        npt.assert_allclose(
            thetas, [np.linalg.norm(np_platform(mech, x) - np.asarray(mech.legs.base), axis=1) for x in xs], rtol=1e-14
        )
        assert np.max(np.abs(np.asarray(batched_constraint(mech, jnp.asarray(xs), jnp.asarray(thetas))))) < 1e-13
        npt.assert_array_equal(np.asarray(batched_working_mode(mech, jnp.asarray(xs), jnp.asarray(thetas))), 1)
    # Stroke limits: the margin is min(rho - rho_min, rho_max - rho) [m].
    xs = random_poses(rng, 200, spread_xy=0.8)
    rho = np.asarray(batched_ik(asym, jnp.asarray(xs), jnp.ones((200, 3))))
    stroke = np.asarray(asym.legs.stroke)
    margin = np.asarray(batched_reach(asym, jnp.asarray(xs)))
    npt.assert_allclose(margin, np.minimum(rho - stroke[:, 0], stroke[:, 1] - rho), atol=1e-14)
    assert np.any(margin < 0) and np.any(margin > 0)
    rho = np.asarray(batched_ik(default, jnp.asarray(xs), jnp.ones((200, 3))))
    npt.assert_allclose(np.asarray(batched_reach(default, jnp.asarray(xs))), rho, rtol=1e-14)  # no limits: rho


def test_passive_joints_sub_chains_and_direct_kinematics(default, asym, rng):
    for mech in (default, asym):
        xs = random_poses(rng, 30)
        thetas = np.asarray(batched_ik(mech, jnp.asarray(xs), jnp.ones((30, 3))))
        phi, residual, outputs, d_phi = (np.asarray(v) for v in batched_chains(mech, jnp.asarray(xs), jnp.asarray(thetas)))
        assert phi.shape == (30, 3, 3)
        assert np.max(np.abs(residual)) < 1e-13
        gap = outputs - xs[:, None, :]
        gap[..., 2] = np.angle(np.exp(1j * gap[..., 2]))
        assert np.max(np.abs(gap)) < 1e-13
        # Base revolute: the leg's direction; platform revolute: phi minus it (both against the reference).
        direction = np.array([np_platform(mech, x) - np.asarray(mech.legs.base) for x in xs])
        frame = np.asarray(mech.legs.frame)
        npt.assert_allclose(
            np.exp(1j * (phi[..., 1] + frame)), np.exp(1j * np.arctan2(direction[..., 1], direction[..., 0])), atol=1e-13
        )
        # (14): f_i free of the passive joints; planar J_pp = [[-rho, 0], [1, 1]].
        npt.assert_array_equal(d_phi[:, :, 0, 1:], 0.0)
        expected = np.zeros((30, 3, 2, 2))
        expected[..., 0, 0], expected[..., 1, :] = -thetas, 1.0
        npt.assert_allclose(d_phi[:, :, 1:, 1:], expected, atol=1e-13)
        guesses = xs + rng.normal(scale=0.02, size=xs.shape)
        found, res = (np.asarray(v) for v in batched_dk(mech, jnp.asarray(thetas), jnp.asarray(guesses)))
        assert np.max(res) < 1e-13 and np.max(np.abs(found - xs)) < 1e-12


def test_prismatic_joint_translates_the_piston(default):
    """link_frames: rho moves the piston's origin along the cylinder axis and turns nothing."""
    phi = jnp.array([1.1, 0.3, -0.2])
    (origins, angles), (d_origins, d_angles) = jax.jvp(lambda u: default.link_frames(0, u), (phi,), (jnp.array([1.0, 0.0, 0.0]),))
    axis = np.array([np.cos(angles[0]), np.sin(angles[0])])
    npt.assert_allclose(np.asarray(d_origins), [[0.0, 0.0], axis, axis], atol=1e-15)
    npt.assert_array_equal(np.asarray(d_angles), 0.0)
    npt.assert_allclose(np.asarray(origins[1]), np.asarray(default.legs.base[0]) + 1.1 * axis, rtol=1e-15)


def test_link_polylines(default):
    x = jnp.array([0.05, 0.02, 0.4])
    theta = default.inverse_kinematics(x, jnp.ones(3))
    lines = default.link_polylines(x, theta)
    assert len(lines) == 5 and lines[0].shape == (4, 2) and lines[1].shape == (4, 2)
    npt.assert_allclose(np.array([leg[1] for leg in lines[2:]]), np_platform(default, np.asarray(x)), atol=1e-14)


def test_bad_descriptions_name_the_field(default):
    with pytest.raises(ValueError, match=r"^base_points: expected 3 points"):
        ThreeRPR.create(base_points=DEFAULT_BASE[:2])
    with pytest.raises(ValueError, match=r"^platform_points: expected 3 points"):
        ThreeRPR.create(platform_points=np.zeros((3, 3)))
    with pytest.raises(ValueError, match=r"^platform_points: all 3 points coincide"):
        ThreeRPR.create(platform_points=np.ones((3, 2)))
    with pytest.raises(ValueError, match=r"^base_points: all 3 points coincide"):
        ThreeRPR.create(base_points=np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"^platform_points: legs 1 and 2 join the same two points"):
        ThreeRPR.create(base_points=[[0, 0], [0, 0], [1, 0]], platform_points=[[0.1, 0], [0.1, 0], [0, 0.1]])
    with pytest.raises(ValueError, match=r"^platform_points: leg 3 has zero length"):
        ThreeRPR.create(platform_points=DEFAULT_PLATFORM * [1, 1] + [[0, 0], [0, 0], [0.3, 1.0]])
    with pytest.raises(ValueError, match=r"^base_points: coordinates must be finite"):
        ThreeRPR.create(base_points=DEFAULT_BASE + [[np.nan, 0], [0, 0], [0, 0]])
    with pytest.raises(ValueError, match=r"^stroke:"):
        ThreeRPR.create(stroke=[1.0, 0.5])
    with pytest.raises(ValueError, match=r"^piston_masses:"):
        default.dynamic_parameters(piston_masses=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match=r"^gravity:"):
        default.dynamic_parameters(gravity=(0.0, 0.0, -9.81))
    # A flat list (as the scenario layer passes numbers) is the same robot.
    flat = ThreeRPR.create(DEFAULT_BASE.ravel().tolist(), DEFAULT_PLATFORM.ravel().tolist())
    npt.assert_array_equal(np.asarray(flat.legs.plate), np.asarray(default.legs.plate))
    default.validate()


# -- Jacobians -----------------------------------------------------------------------------------
def test_augmented_jacobian_and_null_vector(default, asym, rng):
    for mech in (default, asym):
        for _ in range(4):
            check_augmented_jacobian_and_null_vector(
                mech, TILTED, np.concatenate([rng.uniform(-0.5, 0.5, 1), rng.uniform(0.6, 1.4, 3)])
            )


def test_output_jacobian_rows_are_the_leg_lines(asym, rng):
    for x in random_poses(rng, 6):
        theta = rng.uniform(0.6, 1.4, 3)
        jac = check_output_jacobian(asym, x, theta)
        d = np_platform(asym, x) - np.asarray(asym.legs.base)
        lever = np.asarray(asym.legs.plate) @ np_rot(x[2]).T
        moment = lever[:, 0] * d[:, 1] - lever[:, 1] * d[:, 0]
        npt.assert_allclose(jac, 2.0 * np.column_stack([d, moment]), rtol=1e-12, atol=1e-13)


# -- the DK singularity of concurrent legs -------------------------------------------------------------
@pytest.mark.parametrize("path", [ROTATION, ROTATION_OFF_CENTRE], ids=["centred", "off_centre"])
def test_rotation_meets_the_dk_singularity_where_the_legs_are_concurrent(default, path):
    result = scpm.simulate(default, path, SPEED, start(default, path, 0.0), duration=2.5)
    assert result.success and np.max(result["residual"]) <= 1e-10
    dk = [e for e in result.events if e.source in ("dk", "dk+ik")]
    assert len(dk) == 1, [(e.kind.value, e.t, e.s) for e in result.events]
    event = dk[0]
    assert event.contact == "crossing" and abs(event.dk_measure) < 1e-12
    s_star = np.sign(event.s) * np.pi / 2  # the law's direction picks -90 or +90 degrees
    npt.assert_allclose(event.s, s_star, atol=1e-9)  # whatever (x, y)
    # Independently: the leg lines' concurrency determinant and det D_x f both change sign there.
    s = s_star + np.array([-1e-3, 1e-3])
    xs = np.array([np.asarray(path.point(jnp.asarray(v))) for v in s])
    lines = [concurrency(default, x) for x in xs]
    dets = np.asarray(_DET_DX_F(default, jnp.asarray(xs)))
    assert lines[0] * lines[1] < 0 and dets[0] * dets[1] < 0
    assert abs(concurrency(default, np.asarray(path.point(jnp.asarray(event.s))))) < 1e-9
    # The kernel: a rotation about the lines' common point.
    x_sing = np.asarray(path.point(jnp.asarray(s_star)))
    jac = np.asarray(output_jacobian(default, jnp.asarray(x_sing), jnp.asarray(start(default, path, s_star)[1:])))
    null = np.linalg.svd(jac)[2][-1]
    base = np.asarray(default.legs.base)
    normals = (np_platform(default, x_sing) - base) @ np.array([[0.0, 1.0], [-1.0, 0.0]])
    centre = np.linalg.lstsq(normals, np.sum(normals * base, axis=1))[0]  # on every line: n_i . (X - A_i) = 0
    npt.assert_allclose(null[:2] / null[2], np.array([-(x_sing[1] - centre[1]), x_sing[0] - centre[0]]), atol=1e-9)


def test_default_singular_orientations(default, rng):
    """det D_x f = 0 at phi = +-90 degrees for any position, and changes sign there."""
    xy = rng.uniform(-0.2, 0.2, (8, 2))
    for phi in (np.pi / 2, -np.pi / 2):
        for side in (-1e-4, 1e-4, 0.0):
            xs = np.column_stack([xy, np.full(8, phi + side)])
            dets = np.asarray(_DET_DX_F(default, jnp.asarray(xs)))
            lines = np.array([concurrency(default, x) for x in xs])
            if side == 0.0:
                assert np.max(np.abs(dets)) < 1e-12 and np.max(np.abs(lines)) < 1e-12
            else:
                assert np.all(np.sign(dets) == np.sign(dets[0])) and np.all(np.sign(lines) == np.sign(lines[0]))
        before = np.asarray(_DET_DX_F(default, jnp.asarray(np.column_stack([xy, np.full(8, phi - 1e-4)]))))
        after = np.asarray(_DET_DX_F(default, jnp.asarray(np.column_stack([xy, np.full(8, phi + 1e-4)]))))
        assert np.all(before * after < 0)


@pytest.mark.parametrize("which", ["perturbed", "default"])
def test_closure_residual_over_1e5_corrected_rk4_steps(default, asym, which):
    """Rotations about a fixed point: a bounded motion (a leg length has no reach boundary to reflect a
    line's motion) that crosses the singular orientations again and again."""
    mech, path = (asym, ROTATION_ASYM) if which == "perturbed" else (default, ROTATION)
    residual, samples = long_run_residual(mech, path, SPEED, start(mech, path, 0.0))
    print(f"\n  3-RPR ({which}), 1e5 corrected RK4 steps: max |f| = {residual:.2e} m^2")
    assert samples == 100_001 and residual <= 1e-10


# -- dynamics --------------------------------------------------------------------------------------
# The energy balance and the independent formulation each compile the robot's whole SC
# dynamics (40 s of CPU or more on a small machine, as for the 3-RRR): slow tier. The
# default tier checks the reduced solution (17)-(20) at rest against the statics.
_STATIC = jax.jit(
    jax.vmap(
        lambda mech, params, x: reduced_dynamics(
            mech,
            params,
            x,
            jnp.zeros(3),
            jnp.zeros(3),
            joint_coordinates(mech, x, mech.inverse_kinematics(x, jnp.ones(3))),
            jnp.zeros((3, 3)),
            jnp.zeros((3, 3)),
        )["tau"],
        (None, None, 0),
    )
)


def test_static_load_forces_satisfy_the_statics(asym, rng):
    """At rest with massless legs the leg forces f_i hold the platform's weight: sum_i f_i (u_i, r_i x u_i) =
    -(m g, c x m g), u_i the unit leg directions, r_i = R c_i, c the platform's centre of mass."""
    g, com, mass = np.array([0.4, -9.81]), np.array([0.03, -0.02]), 2.5
    params = asym.dynamic_parameters(
        platform_mass=mass,
        platform_com=com,
        cylinder_masses=0.0,
        piston_masses=0.0,
        cylinder_inertias=0.0,
        piston_inertias=0.0,
        gravity=g,
    )
    xs = random_poses(rng, 8)
    forces = np.asarray(_STATIC(asym, params, jnp.asarray(xs)))
    errors = []
    for x, f in zip(xs, forces):
        d = np_platform(asym, x) - np.asarray(asym.legs.base)
        u = d / np.linalg.norm(d, axis=1, keepdims=True)
        lever = np.asarray(asym.legs.plate) @ np_rot(x[2]).T
        lines = np.column_stack([u, lever[:, 0] * u[:, 1] - lever[:, 1] * u[:, 0]])
        c = np_rot(x[2]) @ com
        expected = np.linalg.solve(lines.T, -mass * np.array([g[0], g[1], c[0] * g[1] - c[1] * g[0]]))
        errors.append(np.abs(f - expected).max() / np.abs(expected).max())
    print(f"\n  3-RPR statics J^T f = w: leg forces to {max(errors):.1e} (relative)")
    assert max(errors) < 1e-12


def _model(mech, distribute_output):
    """Unequal legs and bodies, an offset platform centre of mass, gravity in the plane."""
    q = np.asarray(integrate(mech, TILTED, SPEED, jnp.asarray(start(mech, TILTED, 0.0)), jnp.asarray(0.01), n_steps=200)[0])
    params = mech.dynamic_parameters(
        platform_mass=2.5,
        platform_inertia=0.06,
        platform_com=(0.02, -0.01),
        cylinder_masses=(1.0, 1.2, 0.9),
        cylinder_com=(0.25, 0.3, 0.2),
        cylinder_inertias=(0.02, 0.03, 0.015),
        piston_masses=(0.5, 0.4, 0.6),
        piston_com=(0.2, 0.25, 0.3),
        piston_inertias=(0.01, 0.012, 0.008),
        gravity=(0.3, -9.81),
        distribute_output=distribute_output,
    )
    return mech, params, q[spread(np.arange(len(q)), 48)]


@pytest.fixture(scope="module")
def model(asym):
    return _model(asym, False)


@pytest.mark.slow
def test_energy_balance(model):
    mech, params, q = model
    error = check_energy_balance(mech, params, TILTED, SPEED, q)
    print(f"\n  3-RPR energy balance: {error:.1e} of the power scale")


@pytest.mark.slow
def test_reduced_solution_equals_constrained_formulation(model):
    mech, params, q = model
    error = check_constrained_formulation(mech, params, TILTED, SPEED, q)
    print(f"\n  3-RPR reduced vs constrained: {error:.1e}")


@pytest.mark.slow
def test_distributed_platform(asym):
    mech, params, q = _model(asym, True)
    energy = check_energy_balance(mech, params, TILTED, SPEED, q)
    formulations = check_constrained_formulation(mech, params, TILTED, SPEED, q)
    print(f"\n  3-RPR, distributed platform (16): energy balance {energy:.1e}, reduced vs constrained {formulations:.1e}")
