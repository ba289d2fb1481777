"""The Gough-Stewart platform built from legs: kinematics in the twist chart, Jacobians, Fichter's
singularity, statics and dynamics.

Reference geometry is written independently with numpy from the module docstring:
P_i = p + R c_i, rho_i = |P_i - A_i|, the leg lines' Pluecker coordinates (u_i, A_i x u_i).

Default tier: kinematics, Jacobians and the singularity, all small programs. The SC run
through the singularity, the long run and the dynamics compile the robot's whole SC and
dynamics programs (minutes on a small machine, as for the HEXA) and are marked slow.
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
from scpm.mechanisms.gough_stewart import DEFAULT_BASE, DEFAULT_PLATFORM, GoughStewart, reference_pose, semi_regular_layout
from scpm.paths import PoseLinePath
from scpm.sc.integrator import integrate
from scpm.sc.nullspace import output_jacobian
from scpm.se3 import pose_difference

ROTATION = PoseLinePath.create([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0])  # s = psi [rad]
TILTED = PoseLinePath.create([0.02, -0.01, 1.05], [0.05, -0.03, 0.1], [0.1, 0.05, 0.2], [0.3, -0.2, 0.6])
TURNING = PoseLinePath.create([0.02, -0.01, 1.05], [0.05, -0.03, 0.1], [0.0, 0.0, 0.0], [0.3, -0.2, 0.6])
SPEED = scpm.SpeedLaw.create(speed=1.0, max_joint_speed=3.0)


@pytest.fixture(scope="module")
def default():
    return GoughStewart.create()


@pytest.fixture(scope="module")
def asym():
    """Every attachment moved (no symmetry left), stroke limits."""
    rng = np.random.default_rng(5)
    return GoughStewart.create(
        DEFAULT_BASE + rng.normal(scale=0.04, size=(6, 3)) * [1, 1, 0.25],
        DEFAULT_PLATFORM + rng.normal(scale=0.02, size=(6, 3)),
        stroke=[0.8, 1.8],
    )


def start(mech, path, s):
    x = path.point(jnp.asarray(s))
    return np.concatenate([[s], np.asarray(mech.inverse_kinematics(x, jnp.ones(6)))])


def np_platform(mech, x):
    x = np.asarray(x)
    return x[None, :3] + np.asarray(mech.legs.plate) @ x[3:].reshape(3, 3).T


def pose(p, w):
    """[p, exp(hat(w)).ravel()] by Rodrigues' formula in NumPy (eager JAX calls would each dispatch)."""
    w = np.asarray(w, dtype=float)
    t = np.linalg.norm(w)
    k = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
    a, b = (1.0, 0.5) if t < 1e-12 else (np.sin(t) / t, (1.0 - np.cos(t)) / t**2)
    return np.concatenate([np.asarray(p, dtype=float), (np.eye(3) + a * k + b * k @ k).ravel()])


def random_poses(rng, count):
    out = []
    for _ in range(count):
        w = rng.normal(size=3)
        out.append(pose([*rng.uniform(-0.1, 0.1, 2), rng.uniform(0.85, 1.2)], w / np.linalg.norm(w) * rng.uniform(0.0, 0.3)))
    return np.array(out)


def pluecker(mech, x):
    """The legs' unit lines (u_i, A_i x u_i), moments about the base origin, shape (6, 6); independent of D_x f."""
    base = np.asarray(mech.legs.base)
    d = np_platform(mech, x) - base
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    return np.column_stack([u, np.cross(base, u)])


_DET_DX_F = jax.jit(
    jax.vmap(lambda mech, x: jnp.linalg.det(output_jacobian(mech, x, mech.inverse_kinematics(x, jnp.ones(6)))), (None, 0))
)


_CYLINDER_AXES = jax.jit(
    jax.vmap(lambda mech, phi: jnp.stack([mech.link_frames(i, phi[i])[1][1][:, 0] for i in range(6)]), (None, 0))
)


# -- kinematics ----------------------------------------------------------------------------------
def test_registered_reference_pose_and_units(default):
    assert MECHANISMS["gough_stewart"] is GoughStewart
    assert default.actuator_units == ("m",) * 6 and default.effort_units == ("N",) * 6
    x = jnp.asarray(reference_pose(DEFAULT_BASE))
    theta = default.inverse_kinematics(x, jnp.ones(6))
    # |A_i - c_i| in the plane: 1 + 0.25 - 2 * 0.5 * cos(30 deg), height 1 m.
    npt.assert_allclose(np.asarray(theta), np.sqrt(1.25 - np.sqrt(3.0) / 2 + 1.0), rtol=1e-14)
    npt.assert_allclose(np.asarray(default.passive_joints(x, theta)), 0.0, atol=1e-15)
    base, plate = semi_regular_layout()
    npt.assert_allclose(np.degrees(np.arctan2(base[:, 1], base[:, 0])), [-15, 15, 105, 135, -135, -105], atol=1e-12)
    npt.assert_allclose(np.degrees(np.arctan2(plate[:, 1], plate[:, 0])), [-45, 45, 75, 165, -165, -75], atol=1e-12)


def test_inverse_kinematics_reach_and_working_mode(default, asym, rng):
    for mech in (default, asym):
        xs = random_poses(rng, 40)
        thetas = np.asarray(batched_ik(mech, jnp.asarray(xs), jnp.ones((40, 6))))
        npt.assert_allclose(
            thetas, [np.linalg.norm(np_platform(mech, x) - np.asarray(mech.legs.base), axis=1) for x in xs], rtol=1e-14
        )
        assert np.max(np.abs(np.asarray(batched_constraint(mech, jnp.asarray(xs), jnp.asarray(thetas))))) < 1e-13
        npt.assert_array_equal(np.asarray(batched_working_mode(mech, jnp.asarray(xs), jnp.asarray(thetas))), 1)
    xs = np.array([pose([0.0, 0.0, z], [0.0, 0.0, 0.0]) for z in np.linspace(0.3, 2.0, 60)])
    rho = np.asarray(batched_ik(asym, jnp.asarray(xs), jnp.ones((60, 6))))
    margin = np.asarray(batched_reach(asym, jnp.asarray(xs)))
    npt.assert_allclose(margin, np.minimum(rho - 0.8, 1.8 - rho), atol=1e-14)
    assert np.any(margin < 0) and np.any(margin > 0)


def test_passive_joints_sub_chains_and_direct_kinematics(default, asym, rng):
    for mech in (default, asym):
        xs = random_poses(rng, 20)
        thetas = np.asarray(batched_ik(mech, jnp.asarray(xs), jnp.ones((20, 6))))
        phi, residual, outputs, d_phi = (np.asarray(v) for v in batched_chains(mech, jnp.asarray(xs), jnp.asarray(thetas)))
        assert phi.shape == (20, 6, 6)
        assert np.max(np.abs(residual)) < 1e-13
        npt.assert_allclose(outputs, np.broadcast_to(xs[:, None, :], outputs.shape), atol=1e-13)
        # (14): f_i free of passive joints; J_pp block triangular (the U rows free of the S angles), regular.
        npt.assert_array_equal(d_phi[:, :, 0, 1:], 0.0)
        npt.assert_array_equal(d_phi[:, :, 1:3, 3:], 0.0)
        assert np.max(np.linalg.cond(d_phi[:, :, 1:, 1:])) < 1e2
        # The universal joint points the cylinder (x axis of the chain's second link) along P_i - A_i.
        d = np.array([np_platform(mech, x) - np.asarray(mech.legs.base) for x in xs])
        npt.assert_allclose(
            np.asarray(_CYLINDER_AXES(mech, jnp.asarray(phi))), d / np.linalg.norm(d, axis=2, keepdims=True), atol=1e-14
        )
        guesses = np.array([np.asarray(mech.retract(jnp.asarray(x), jnp.asarray(rng.normal(scale=0.03, size=6)))) for x in xs])
        found, res = (np.asarray(v) for v in batched_dk(mech, jnp.asarray(thetas), jnp.asarray(guesses)))
        assert np.max(res) < 1e-13
        assert max(np.abs(pose_difference(f, x)).max() for f, x in zip(found, xs)) < 1e-11


def test_prismatic_joint_translates_the_piston(default):
    """link_frames: rho moves the piston and the platform joint's links along the cylinder axis and turns nothing."""
    phi = jnp.array([1.3, 0.2, -0.1, 0.3, 0.1, -0.2])
    (origins, rotations), (d_origins, d_rotations) = jax.jvp(
        lambda u: default.link_frames(2, u), (phi,), (jnp.zeros(6).at[0].set(1.0),)
    )
    axis = np.asarray(rotations[1][:, 0])
    npt.assert_allclose(np.asarray(d_origins), [np.zeros(3)] * 2 + [axis] * 4, atol=1e-15)
    npt.assert_array_equal(np.asarray(d_rotations), 0.0)
    npt.assert_allclose(np.asarray(rotations[2]), np.asarray(rotations[1]), atol=0)  # piston turns with the cylinder
    npt.assert_allclose(np.asarray(origins[2]), np.asarray(default.legs.base[2]) + 1.3 * axis, rtol=1e-15)


def test_link_polylines_are_three_dimensional(default):
    x = pose([0.01, 0.0, 1.1], [0.0, 0.1, 0.2])
    theta = default.inverse_kinematics(jnp.asarray(x), jnp.ones(6))
    lines = default.link_polylines(x, theta)
    assert len(lines) == 8 and all(line.ndim == 2 and line.shape[1] == 3 for line in lines)
    assert lines[0].shape == (7, 3) and lines[1].shape == (7, 3)
    npt.assert_allclose(np.array([leg[1] for leg in lines[2:]]), np_platform(default, x), atol=1e-14)


def test_bad_descriptions_name_the_field(default):
    with pytest.raises(ValueError, match=r"^base_points: expected 6 points \(x, y, z\)"):
        GoughStewart.create(base_points=DEFAULT_BASE[:5])
    with pytest.raises(ValueError, match=r"^platform_points: expected 6 points"):
        GoughStewart.create(platform_points=DEFAULT_PLATFORM[:, :2])
    with pytest.raises(ValueError, match=r"^platform_points: all 6 points coincide"):
        GoughStewart.create(platform_points=np.zeros((6, 3)))
    with pytest.raises(ValueError, match=r"^platform_points: legs 2 and 5 join the same two points"):
        GoughStewart.create(base_points=DEFAULT_BASE[[0, 1, 2, 3, 1, 5]], platform_points=DEFAULT_PLATFORM[[0, 1, 2, 3, 1, 5]])
    with pytest.raises(ValueError, match=r"^platform_points: leg 1 has zero length"):
        GoughStewart.create(
            platform_points=DEFAULT_PLATFORM + np.outer([1, 0, 0, 0, 0, 0], DEFAULT_BASE[0] - DEFAULT_PLATFORM[0] - [0, 0, 1])
        )
    with pytest.raises(ValueError, match=r"^reference_height:"):
        GoughStewart.create(reference_height=-1.0)
    with pytest.raises(ValueError, match=r"^stroke:"):
        GoughStewart.create(stroke=[[0.5, 2.0]] * 5)
    with pytest.raises(ValueError, match=r"^platform_inertia:"):
        default.dynamic_parameters(platform_inertia=(1.0, -1.0, 1.0))
    with pytest.raises(ValueError, match=r"^cylinder_com:"):
        default.dynamic_parameters(cylinder_com=(0.3,) * 5)
    # 6-3: platform joints meeting in pairs are a valid description.
    GoughStewart.create(platform_points=DEFAULT_PLATFORM[[1, 1, 3, 3, 5, 5]]).validate()


# -- Jacobians in the twist chart ------------------------------------------------------------------
def test_augmented_jacobian_and_null_vector(default, asym, rng):
    for mech in (default, asym):
        for _ in range(3):
            check_augmented_jacobian_and_null_vector(
                mech, TILTED, np.concatenate([rng.uniform(-0.5, 0.5, 1), rng.uniform(1.0, 1.5, 6)])
            )


def test_output_jacobian_rows_are_the_leg_lines(asym, rng):
    xs = random_poses(rng, 8)
    for x in xs[:4]:
        theta = rng.uniform(1.0, 1.5, 6)
        jac = check_output_jacobian(asym, x, theta)
        d = np_platform(asym, x) - np.asarray(asym.legs.base)
        lever = np.asarray(asym.legs.plate) @ x[3:].reshape(3, 3).T
        npt.assert_allclose(jac, 2.0 * np.column_stack([d, np.cross(lever, d)]), rtol=1e-12, atol=1e-13)
    # On the closure det D_x f = 2^6 prod rho_i det(Pluecker lines): the moment's reference point is a
    # unimodular column operation.
    dets = np.asarray(_DET_DX_F(asym, jnp.asarray(xs)))
    rho = np.asarray(batched_ik(asym, jnp.asarray(xs), jnp.ones((8, 6))))
    lines = np.array([np.linalg.det(pluecker(asym, x)) for x in xs])
    npt.assert_allclose(dets, 64.0 * np.prod(rho, axis=1) * lines, rtol=1e-11)


# -- Fichter's singularity ---------------------------------------------------------------------------
def _bisect(fn, lo, hi, iterations=60):
    f_lo = fn(lo)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if np.sign(fn(mid)) == np.sign(f_lo):
            lo, f_lo = mid, fn(mid)
        else:
            hi = mid
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("height", [0.7, 1.0, 1.4])
def test_fichter_singularity_at_a_quarter_turn(default, height):
    """det D_x f and the Pluecker lines' determinant vanish and change sign at psi = +-90 degrees at every height,
    and nowhere else between -150 and 150 degrees; the kernel is a screw about the vertical axis."""
    psi = np.linspace(-2.6, 2.6, 105)
    xs = np.array([pose([0.0, 0.0, height], [0.0, 0.0, a]) for a in psi])
    dets = np.asarray(_DET_DX_F(default, jnp.asarray(xs)))
    changes = psi[:-1][np.sign(dets[:-1]) != np.sign(dets[1:])]
    assert len(changes) == 2, changes
    for sign, lo in zip((-1.0, 1.0), changes):
        root = _bisect(
            lambda a: np.linalg.det(pluecker(default, pose([0.0, 0.0, height], [0.0, 0.0, a]))), lo, lo + psi[1] - psi[0]
        )
        print(f"\n  h = {height} m: Pluecker determinant's root at psi = {np.degrees(root):+.12f} deg")
        npt.assert_allclose(root, sign * np.pi / 2, atol=1e-12)  # the independent route
        x = pose([0.0, 0.0, height], [0.0, 0.0, sign * np.pi / 2])
        around = np.asarray(
            _DET_DX_F(default, jnp.asarray(np.array([pose([0, 0, height], [0, 0, sign * np.pi / 2 + e]) for e in (-1e-6, 1e-6)])))
        )
        assert around[0] * around[1] < 0
        jac = np.asarray(output_jacobian(default, jnp.asarray(x), default.inverse_kinematics(jnp.asarray(x), jnp.ones(6))))
        singular_values = np.linalg.svd(jac, compute_uv=False)
        assert singular_values[-1] < 1e-13 * singular_values[0]
        kernel = np.linalg.svd(jac)[2][-1]
        npt.assert_allclose(kernel[[0, 1, 3, 4]], 0.0, atol=1e-12)  # v_z and w_z only
        # h v_z + w R_b R_p sin(beta_p + psi - beta_b) = 0, with sin(+-90 + 60 - 15 - 15) for leg 1.
        npt.assert_allclose(kernel[2] / kernel[5], -0.5 * np.sin(sign * np.pi / 2 + np.radians(30.0)) / height, rtol=1e-10)


# -- slow: the SC run through the singularity, long runs, dynamics ------------------------------------
@pytest.mark.slow
def test_sc_rotation_meets_fichter_singularity(default):
    result = scpm.simulate(default, ROTATION, SPEED, start(default, ROTATION, 0.0), duration=2.5)
    assert result.success and np.max(result["residual"]) <= 1e-10
    dk = [e for e in result.events if e.source in ("dk", "dk+ik")]
    assert len(dk) == 1, [(e.kind.value, e.t, e.s) for e in result.events]
    event = dk[0]
    assert event.contact == "crossing" and abs(event.dk_measure) < 1e-12
    npt.assert_allclose(abs(event.s), np.pi / 2, atol=1e-9)
    print(f"\n  Gough-Stewart rotation about z: {event.kind.value} at t = {event.t:.6f} s, s = {event.s:.9f} rad")


@pytest.mark.slow
def test_residual_over_1e5_steps(asym):
    """A rotation about a tilted axis: bounded (a leg length has no reach boundary to reflect a line's motion)."""
    residual, samples = long_run_residual(asym, TURNING, SPEED, start(asym, TURNING, 0.0))
    print(f"\n  Gough-Stewart (perturbed), 1e5 corrected RK4 steps: max |f| = {residual:.2e} m^2")
    assert samples == 100_001 and residual <= 1e-10


_STATIC = jax.jit(
    jax.vmap(
        lambda mech, params, x: reduced_dynamics(
            mech,
            params,
            x,
            jnp.zeros(6),
            jnp.zeros(6),
            joint_coordinates(mech, x, mech.inverse_kinematics(x, jnp.ones(6))),
            jnp.zeros((6, 6)),
            jnp.zeros((6, 6)),
        )["tau"],
        (None, None, 0),
    )
)


@pytest.mark.slow
def test_static_load_forces_satisfy_the_statics(asym, rng):
    """At rest with massless legs the leg forces hold the platform's weight: sum_i tau_i (u_i, r_i x u_i) = -(m g, c x m g)."""
    g = np.array([0.5, -0.3, -9.81])
    com = np.array([0.03, -0.02, 0.05])
    params = asym.dynamic_parameters(
        platform_mass=12.0,
        platform_com=com,
        cylinder_masses=0.0,
        piston_masses=0.0,
        cylinder_inertias=0.0,
        piston_inertias=0.0,
        gravity=g,
    )
    xs = random_poses(rng, 6)
    tau = np.asarray(_STATIC(asym, params, jnp.asarray(xs)))
    errors = []
    for x, forces in zip(xs, tau):
        base = np.asarray(asym.legs.base)
        points = np_platform(asym, x)
        u = (points - base) / np.linalg.norm(points - base, axis=1, keepdims=True)
        lines = np.column_stack([u, np.cross(points - x[:3], u)])  # moments about the platform origin
        lever = x[3:].reshape(3, 3) @ com
        expected = np.linalg.solve(lines.T, -np.concatenate([12.0 * g, np.cross(lever, 12.0 * g)]))
        npt.assert_allclose(forces, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max())
        errors.append(np.abs(forces - expected).max() / np.abs(expected).max())
    print(f"\n  Gough-Stewart statics J^T f = w: leg forces to {max(errors):.1e} (relative)")


@pytest.fixture(scope="module")
def model(asym):
    """Unequal legs and bodies, an offset platform centre of mass, tilted gravity, the platform a body of its own."""
    q = np.asarray(integrate(asym, TILTED, SPEED, jnp.asarray(start(asym, TILTED, 0.0)), jnp.asarray(0.01), n_steps=200)[0])
    params = asym.dynamic_parameters(
        platform_mass=11.0,
        platform_inertia=(0.6, 0.7, 1.3),
        platform_com=(0.02, -0.01, 0.03),
        cylinder_masses=(2.0, 2.2, 1.8, 2.1, 1.9, 2.0),
        cylinder_com=(0.3, 0.32, 0.28, 0.3, 0.31, 0.29),
        piston_masses=(1.0, 0.9, 1.1, 1.0, 1.05, 0.95),
        piston_com=(0.3, 0.28, 0.32, 0.3, 0.29, 0.31),
        gravity=(0.2, 0.1, -9.81),
        distribute_output=False,
    )
    return asym, params, q[spread(np.arange(len(q)), 32)]


@pytest.mark.slow
def test_energy_balance(model):
    mech, params, q = model
    error = check_energy_balance(mech, params, TILTED, SPEED, q)
    print(f"\n  Gough-Stewart energy balance: {error:.1e} of the power scale")


@pytest.mark.slow
def test_reduced_solution_equals_constrained_formulation(model):
    mech, params, q = model
    error = check_constrained_formulation(mech, params, TILTED, SPEED, q, regular_cond=1e3)
    print(f"\n  Gough-Stewart reduced vs constrained: {error:.1e}")
