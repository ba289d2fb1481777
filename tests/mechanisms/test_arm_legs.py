"""The arm-and-rod leg type and the robots built on it: the five-bar, the 3-RRR, the Delta and the HEXA.

Each robot (asymmetric geometries, to catch swapped legs and rows) is an :class:`ArmRobot` of
``ARM_ROD`` legs. Its elbows are checked against the arm's geometry written out with NumPy
(B_i = A_i + l_i (cos theta_i w_i + sin theta_i t_i), |P_i - B_i| = m_i at the inverse
kinematics), its drawing ends at the platform attachments, its bad dynamic parameters name
the field, and the leg type's ``build`` zeroes the platform joints at its reference pose. The
robots' own conventions (working modes, passive joints, D_x f) are checked in
test_five_bar.py, test_three_rrr.py, test_delta.py and test_hexa.py, the generic checks in
test_every_mechanism.py.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest

from scpm.mechanisms import Delta, FiveBar, Hexa, ThreeRRR
from scpm.mechanisms.legs import ARM_ROD, PLANAR_POSE, ArmRobot
from scpm.mechanisms.three_rrr import equilateral_triangle
from scpm.paths import LinePath, PoseLinePath


# -- the robots: asymmetric, with a path inside their reach -------------------------------------
def _five_bar():
    return FiveBar.create(a=(1.0, 0.8), l=(1.1, 0.9), m=(1.2, 1.0)), LinePath.create([0.0, 1.0], [1.0, 0.2]), (-0.4, 0.4)


def _three_rrr():
    base = equilateral_triangle(2.0) + np.array([[0.05, -0.03], [-0.04, 0.02], [0.03, 0.06]])
    plate = equilateral_triangle(1.0) + np.array([[0.02, 0.01], [-0.03, 0.02], [0.01, -0.04]])
    mech = ThreeRRR.from_points(base, plate, (0.75, 0.7, 0.65), (0.7, 0.8, 0.72))
    return mech, LinePath.create([0.05, -0.02, -0.5], [0.3, 0.2, 1.0]), (0.0, 0.6)


def _delta():
    mech = Delta.from_legs(
        np.radians([3.0, 118.0, 245.0]), (0.21, 0.19, 0.2), (0.05, 0.06, 0.045), (0.36, 0.33, 0.35), (0.82, 0.78, 0.8)
    )
    return mech, LinePath.create([0.03, -0.02, -0.8], [0.3, -0.2, 1.0]), (0.0, 0.2)


def _hexa():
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
    return mech, path, (0.0, 0.4)


ROBOTS = {"five_bar": _five_bar, "three_rrr": _three_rrr, "delta": _delta, "hexa": _hexa}


@jax.jit
def _at(mech, path, s, working_mode):
    """x, theta_a (the inverse kinematics) and the elbows at a batch of path parameters."""

    def one(u, mode):
        x = path.point(u)
        theta = mech.inverse_kinematics(x, mode)
        return x, theta, mech.elbows(theta), mech.platform_points(x)

    return jax.vmap(one)(s, working_mode)


@pytest.fixture(scope="module", params=sorted(ROBOTS))
def robot(request):
    """(name, robot, x, theta_a, elbows, platform points) at 24 states in mixed working modes."""
    name = request.param
    mech, path, s_range = ROBOTS[name]()
    rng = np.random.default_rng(20240517)
    modes = np.where(rng.uniform(size=(24, mech.n)) < 0.5, 1.0, -1.0)
    values = _at(mech, path, jnp.asarray(rng.uniform(*s_range, 24)), jnp.asarray(modes))
    return (name, mech, *(np.asarray(v) for v in values))


def test_the_classic_robots_are_arm_robots(robot):
    name, mech, *_ = robot
    assert isinstance(mech, ArmRobot) and mech.leg is ARM_ROD and mech.kind == name
    assert mech.k == ARM_ROD.joints(mech.output) and mech.n_p == mech.n * (mech.k - 1)
    assert mech.actuator_units == ("rad",) * mech.n and mech.effort_units == ("N m",) * mech.n
    assert mech.passive_units == ("rad",) * mech.n_p
    mech.validate()


def test_elbows_are_the_arm_tips_and_the_rods_have_their_lengths(robot):
    _, mech, x, theta, elbows, points = robot
    assert np.all(np.asarray(jax.vmap(mech.reach_margin)(jnp.asarray(x))) > 0), "choose states inside the reach"
    base, outward, tangent = (np.asarray(v) for v in (mech.legs.base, mech.legs.outward, mech.legs.tangent))
    arm = np.cos(theta)[..., None] * outward + np.sin(theta)[..., None] * tangent
    npt.assert_allclose(elbows, base + np.asarray(mech.l)[:, None] * arm, rtol=0, atol=1e-14)
    npt.assert_allclose(np.linalg.norm(points - elbows, axis=-1), np.broadcast_to(mech.m, theta.shape), rtol=0, atol=1e-12)
    # t_i = u_i x w_i is the direction a positive theta_i moves the tip: w_i turned by +90 degrees about u_i
    npt.assert_allclose(np.sum(outward * tangent, axis=-1), 0.0, atol=1e-15)


def test_polylines_end_at_the_platform_points(robot):
    _, mech, x, theta, elbows, points = robot
    lines = mech.link_polylines(x[0], theta[0])
    legs = lines[2:] if mech.kind != "delta" else lines[2::2]  # the Delta draws each arm, then its parallelogram
    assert len(legs) == mech.n
    for i, leg in enumerate(legs):
        npt.assert_allclose(leg[0], np.asarray(mech.base)[i], atol=1e-15)
        npt.assert_allclose(leg[1], elbows[0, i], atol=1e-14)
        if mech.kind != "delta":
            npt.assert_allclose(leg[-1], points[0, i], atol=1e-12)


BAD_DYNAMICS = {
    "five_bar": ({"output_mass": -1.0}, "output_mass"),
    "three_rrr": ({"link_mass_position": 1.5}, "link_mass_position"),
    "delta": ({"rod_masses": (0.2, -0.2, 0.2)}, "rod_masses"),
    "hexa": ({"platform_inertia": (1.0, 2.0)}, "platform_inertia"),
}


def test_bad_dynamic_parameters_name_the_field(robot):
    name, mech, *_ = robot
    kwargs, field = BAD_DYNAMICS[name]
    with pytest.raises(ValueError, match=f"^{field}:"):
        mech.dynamic_parameters(**kwargs)


# -- the leg type's own building -------------------------------------------------------------------
def test_build_zeroes_the_platform_joints_at_the_reference_pose():
    # a 3-RRR with its arms' zero directions turned, built from legs alone
    mech = _three_rrr()[0]
    outward = np.column_stack([np.cos([0.3, 2.0, -1.9]), np.sin([0.3, 2.0, -1.9])])
    x_ref = np.array([0.02, -0.01, 0.1])
    legs = ARM_ROD.build(PLANAR_POSE, np.asarray(mech.base), outward, np.asarray(mech.plate), mech.l, mech.m, x_ref)
    robot = dataclasses.replace(mech, legs=legs)
    robot.validate()

    @jax.jit  # one program, not one per eager operation
    def at_reference(robot, x):
        theta = robot.inverse_kinematics(x, jnp.ones(3))
        return robot.working_mode(x, theta), robot.passive_joints(x, theta).reshape(3, 2), robot.constraint(x, theta)

    mode, passive, closure = (np.asarray(v) for v in at_reference(robot, jnp.asarray(x_ref)))
    npt.assert_array_equal(mode, 1)
    npt.assert_allclose(passive[:, 1], 0.0, atol=1e-12)
    npt.assert_allclose(closure, 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="^m:"):
        ARM_ROD.build(PLANAR_POSE, np.asarray(mech.base), outward, np.asarray(mech.plate), mech.l, 0.05, x_ref)
