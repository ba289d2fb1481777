"""The leg builder: legs evaluated as one vmap equal a per-leg loop, compiled size independent of the
number of legs, the output kinds' joints, the leg type's bodies and stroke limits."""

from __future__ import annotations

import jax
import jax.extend.core
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest

from scpm.mechanisms.gough_stewart import GoughStewart
from scpm.mechanisms.legs import LEG_LENGTH, PLANAR_POSE, SPATIAL_POSE
from scpm.mechanisms.legs.length import check_stroke
from scpm.mechanisms.legs.outputs import rot_x, rot_y, rot_z, xyz_angles
from scpm.mechanisms.three_rpr import ThreeRPR, regular_triangle
from scpm.se3 import exp_so3, pose_vector


def _loop(mech, x, theta):
    """Per-leg Python loop over the leg type's one-leg functions: the reference for the vmapped robot."""
    output, leg = mech.output, mech.leg
    rotation = output.rotation(x)
    rows = {"closure": [], "ik": [], "reach": [], "passive": []}
    for i in range(mech.n):
        arrays = mech.leg_arrays(i)
        point = output.platform_points(x, arrays.plate)
        rows["closure"].append(leg.closure(output, arrays, point, theta[i]))
        rows["ik"].append(leg.inverse_kinematics(output, arrays, point, jnp.ones(())))
        rows["reach"].append(leg.reach_margin(output, arrays, point))
        rows["passive"].append(leg.passive_joints(output, arrays, point, rotation, theta[i]))
    return {key: jnp.stack(value) for key, value in rows.items()}


def _batched(mech, x, theta):
    return {
        "closure": mech.constraint(x, theta),
        "ik": mech.inverse_kinematics(x, jnp.ones(mech.n)),
        "reach": mech.reach_margin(x),
        "passive": mech.passive_joints(x, theta).reshape(mech.n, mech.k - 1),
    }


_POSES = jax.jit(jax.vmap(lambda p, w: pose_vector(p, exp_so3(w))))
_LOOP = jax.jit(jax.vmap(_loop, (None, 0, 0)))
_BATCHED = jax.jit(jax.vmap(_batched, (None, 0, 0)))


@pytest.fixture(scope="module")
def robots():
    return {"three_rpr": ThreeRPR.create(stroke=[0.5, 1.5]), "gough_stewart": GoughStewart.create(stroke=[0.9, 1.6])}


def _poses(kind, rng, count):
    if kind == "three_rpr":
        return np.column_stack([rng.uniform(-0.3, 0.3, (count, 2)), rng.uniform(-np.pi, np.pi, count)])
    position = np.column_stack([rng.uniform(-0.2, 0.2, (count, 2)), rng.uniform(0.8, 1.3, count)])
    return np.asarray(_POSES(jnp.asarray(position), jnp.asarray(rng.normal(scale=0.3, size=(count, 3)))))


@pytest.mark.parametrize("kind", ["three_rpr", "gough_stewart"])
def test_vmap_over_legs_equals_a_loop_over_legs(robots, rng, kind):
    mech = robots[kind]
    xs = _poses(kind, rng, 16)
    # Off the closure on purpose: theta_a within 10 % of the leg lengths.
    theta = np.asarray(jax.vmap(lambda x: mech.inverse_kinematics(x, jnp.ones(mech.n)))(jnp.asarray(xs)))
    theta = theta * rng.uniform(0.9, 1.1, theta.shape)
    batched = _BATCHED(mech, jnp.asarray(xs), jnp.asarray(theta))
    loop = _LOOP(mech, jnp.asarray(xs), jnp.asarray(theta))
    gaps = {}
    for key in ("closure", "ik", "reach", "passive"):
        scale = max(np.abs(np.asarray(loop[key])).max(), 1.0)
        gaps[key] = float(np.abs(np.asarray(batched[key]) - np.asarray(loop[key])).max())
        npt.assert_allclose(np.asarray(batched[key]), np.asarray(loop[key]), rtol=0, atol=1e-12 * scale, err_msg=key)
    print(f"\n  {kind}: vmap over legs - loop over legs, max |difference|: {gaps}")
    assert np.any(np.asarray(batched["reach"]) < 0)  # some poses leave the stroke


def _equations(jaxpr) -> int:
    """Equations of a jaxpr, nested ones included."""
    count = 0
    for eqn in jaxpr.eqns:
        count += 1
        for sub in jax.extend.core.jaxprs_in_params(eqn.params):
            count += _equations(sub)
    return count


def test_compiled_size_does_not_grow_with_the_number_of_legs():
    """The closure and its derivatives are traced once for all legs: a robot of 3 legs and one of 7 give
    programs of the same size (the leg arrays are just longer)."""
    sizes = []
    for count in (3, 7):
        angles = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
        base = np.column_stack([np.cos(angles), np.sin(angles)])
        plate = 0.3 * np.column_stack([np.cos(angles + 1.0), np.sin(angles + 1.0)])
        legs = LEG_LENGTH.build(PLANAR_POSE, base, plate, np.zeros(3), None)
        mech = ThreeRPR(legs=legs)  # the class's n = 3 is not used by the closure
        x, theta = jnp.array([0.01, 0.02, 0.1]), jnp.full(count, 1.1)
        closure = jax.make_jaxpr(mech.constraint)(x, theta)
        jacobian = jax.make_jaxpr(jax.jacfwd(mech.constraint, argnums=(0, 1)))(x, theta)
        passive = jax.make_jaxpr(mech.passive_joints)(x, theta)
        sizes.append((_equations(closure.jaxpr), _equations(jacobian.jaxpr), _equations(passive.jaxpr)))
        assert mech.constraint(x, theta).shape == (count,)
    assert sizes[0] == sizes[1], sizes


# -- the output kinds' joints ----------------------------------------------------------------------------
def _spatial_round_trip(frame, d, link, platform, offset):
    angles = SPATIAL_POSE.direction_angles(frame, d)
    links = SPATIAL_POSE.direction_rotations(frame, angles)
    platform_angles = SPATIAL_POSE.platform_angles(link, platform, offset)
    last = SPATIAL_POSE.platform_rotations(link, platform_angles, offset)[-1]
    return (
        SPATIAL_POSE.axis(links[-1]),
        SPATIAL_POSE.direction_residual(links[-1], d),
        last,
        SPATIAL_POSE.orientation_residual(last, platform),
    )


def test_spatial_joints_round_trip(rng):
    rotations = [np.asarray(exp_so3(jnp.asarray(rng.normal(size=3)))) for _ in range(4)]
    frame, link, platform, offset = (jnp.asarray(r) for r in rotations)
    for _ in range(5):
        d = frame @ jnp.asarray([1.0, *rng.uniform(-0.8, 0.8, 2)])  # within the universal joint's range
        axis, residual, last, mismatch = (np.asarray(v) for v in jax.jit(_spatial_round_trip)(frame, d, link, platform, offset))
        npt.assert_allclose(axis, np.asarray(d) / np.linalg.norm(d), atol=1e-15)
        npt.assert_allclose(residual, 0.0, atol=1e-15)
        npt.assert_allclose(last, np.asarray(platform), atol=1e-14)
        npt.assert_allclose(mismatch, 0.0, atol=1e-15)
    angles = jnp.asarray(rng.uniform(-1.2, 1.2, 3))
    q = rot_x(angles[0]) @ rot_y(angles[1]) @ rot_z(angles[2])
    npt.assert_allclose(np.asarray(jnp.stack(xyz_angles(q))), np.asarray(angles), atol=1e-14)


def test_planar_joints_round_trip(rng):
    for _ in range(5):
        frame, link, platform, offset = rng.uniform(-np.pi, np.pi, 4)
        d = jnp.asarray(rng.normal(size=2))
        angles = PLANAR_POSE.direction_angles(jnp.asarray(frame), d)
        link_angle = PLANAR_POSE.direction_rotations(jnp.asarray(frame), angles)[-1]
        npt.assert_allclose(np.asarray(PLANAR_POSE.axis(link_angle)), np.asarray(d) / np.linalg.norm(d), atol=1e-15)
        npt.assert_allclose(np.asarray(PLANAR_POSE.direction_residual(link_angle, d)), 0.0, atol=1e-15)
        b = PLANAR_POSE.platform_angles(jnp.asarray(link), jnp.asarray(platform), jnp.asarray(offset))
        last = PLANAR_POSE.platform_rotations(jnp.asarray(link), b, jnp.asarray(offset))[-1]
        npt.assert_allclose(np.exp(1j * float(last)), np.exp(1j * platform), atol=1e-15)
        assert -np.pi < float(b[0]) <= np.pi


# -- the leg type's structure ------------------------------------------------------------------------------
def test_leg_length_structure_and_bodies():
    assert LEG_LENGTH.joints(PLANAR_POSE) == ThreeRPR.k == 3 and LEG_LENGTH.joints(SPATIAL_POSE) == GoughStewart.k == 6
    assert ThreeRPR.n_p == 3 * 2 and GoughStewart.n_p == 6 * 5
    params = ThreeRPR.create().dynamic_parameters(cylinder_com=(0.1, 0.2, 0.3), piston_com=0.4)
    chains = params.chains
    assert chains.link == (0, 1)  # the cylinder, then the piston (the link the prismatic joint moves)
    npt.assert_allclose(np.asarray(chains.offset)[:, 0, 0], [0.1, 0.2, 0.3])
    npt.assert_allclose(np.asarray(chains.offset)[:, 1, 0], -0.4)
    spatial = GoughStewart.create().dynamic_parameters(cylinder_inertias=0.05)
    assert spatial.chains.link == (1, 2) and spatial.chains.inertia.shape == (6, 2, 3, 3)
    npt.assert_allclose(np.asarray(spatial.chains.inertia)[0, 0], np.diag([0.0, 0.05, 0.05]))
    assert spatial.output.inertia.shape == (3, 3) and not spatial.distribute_output


def test_stroke_limits():
    npt.assert_array_equal(check_stroke(None, 2), [[0.0, np.inf], [0.0, np.inf]])
    npt.assert_array_equal(check_stroke([0.5, 1.5], 2), [[0.5, 1.5], [0.5, 1.5]])
    npt.assert_array_equal(check_stroke([0.5, 1.5, 0.6, 1.6], 2), [[0.5, 1.5], [0.6, 1.6]])
    for bad in ([1.5, 0.5], [-0.1, 1.0], [[0.5, 1.5]] * 3, [np.nan, 1.0]):
        with pytest.raises(ValueError, match="^stroke:"):
            check_stroke(bad, 2)


def test_flat_points_and_a_turned_platform():
    """Points given flat (as scenario numbers) or as (n, d) arrays build the same robot."""
    plate = regular_triangle(0.3, np.pi / 2)
    a, b = ThreeRPR.create(regular_triangle(1.0), plate), ThreeRPR.create(regular_triangle(1.0).ravel(), plate.ravel())
    for leaf_a, leaf_b in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        npt.assert_array_equal(np.asarray(leaf_a), np.asarray(leaf_b))
