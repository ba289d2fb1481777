"""The planar five-bar: kinematics, parameter checks and D_x f in closed form.

Reference quantities are computed independently with numpy from the geometry stated
in the module docstring: A1 = (+a1, 0), A2 = (-a2, 0), B_i = A_i + l_i (cos, sin)(theta_i),
|x - B_i| = m_i.
"""

from __future__ import annotations

import dataclasses
import itertools

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest
from generic import (
    batched_constraint,
    batched_dk,
    batched_ik,
    batched_reach,
    batched_working_mode,
    check_output_jacobian,
)

from scpm import FiveBar
from scpm.errors import ScpmError

MECHANISMS = ["five_bar", "five_bar_asym"]
WORKING_MODES = [np.array(wm, dtype=float) for wm in itertools.product((1.0, -1.0), repeat=2)]


# -- independent numpy geometry ---------------------------------------------------
def np_lengths(mech):
    return np.asarray(mech.a), np.asarray(mech.l), np.asarray(mech.m)


def np_base(mech):
    a, _, _ = np_lengths(mech)
    return np.array([[a[0], 0.0], [-a[1], 0.0]])


def np_elbows(mech, theta):
    _, l, _ = np_lengths(mech)
    theta = np.asarray(theta)
    return np_base(mech) + l[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def np_leg_distances(mech, x):
    return np.linalg.norm(np.asarray(x)[None, :] - np_base(mech), axis=-1)


def random_reachable_points(mech, rng, count, margin=0.05):
    """Points x strictly inside both annuli |l_i - m_i| + margin < |x - A_i| < l_i + m_i - margin."""
    _, l, m = np_lengths(mech)
    points = []
    while len(points) < count:
        x = rng.uniform(-2.5, 2.5, size=2)
        r = np_leg_distances(mech, x)
        if np.all(r > np.abs(l - m) + margin) and np.all(r < l + m - margin):
            points.append(x)
    return np.array(points)


def wrap(angle):
    """Angle wrapped to (-pi, pi]."""
    return np.angle(np.exp(1j * np.asarray(angle)))


# -- compiled once for both mechanisms (a FiveBar is a pytree of length arrays) ------
_PASSIVE = jax.jit(jax.vmap(lambda mech, x, th: mech.passive_joints(x, th), in_axes=(None, 0, 0)))


def ik(mech, xs, wm):
    xs = np.atleast_2d(xs)
    return np.asarray(batched_ik(mech, jnp.asarray(xs), jnp.asarray(np.broadcast_to(wm, xs.shape))))


@pytest.fixture(params=MECHANISMS)
def mech(request):
    return request.getfixturevalue(request.param)


# -- inverse kinematics -------------------------------------------------------------
@pytest.mark.parametrize("wm", WORKING_MODES, ids=lambda w: f"wm{int(w[0]):+d}{int(w[1]):+d}")
def test_inverse_kinematics_satisfies_constraint(mech, rng, wm):
    xs = random_reachable_points(mech, rng, 200)
    thetas = ik(mech, xs, wm)
    f = batched_constraint(mech, jnp.asarray(xs), jnp.asarray(thetas))
    assert np.max(np.abs(np.asarray(f))) < 1e-12
    # Independently: the rods have their lengths.
    _, _, m = np_lengths(mech)
    for x, theta in zip(xs, thetas):
        npt.assert_allclose(np.linalg.norm(x[None, :] - np_elbows(mech, theta), axis=-1), m, rtol=0, atol=1e-12)


@pytest.mark.parametrize("wm", WORKING_MODES, ids=lambda w: f"wm{int(w[0]):+d}{int(w[1]):+d}")
def test_working_mode_of_inverse_kinematics(mech, rng, wm):
    xs = random_reachable_points(mech, rng, 200)
    thetas = ik(mech, xs, wm)
    modes = np.asarray(batched_working_mode(mech, jnp.asarray(xs), jnp.asarray(thetas)))
    npt.assert_array_equal(modes, np.broadcast_to(wm, modes.shape))
    # The documented convention, checked in numpy: +1 <=> elbow counter-clockwise of A_i -> x.
    base = np_base(mech)
    for x, theta in zip(xs, thetas):
        arm = np_elbows(mech, theta) - base
        to_x = x[None, :] - base
        cross = to_x[:, 0] * arm[:, 1] - to_x[:, 1] * arm[:, 0]
        npt.assert_array_equal(np.sign(cross), wm)


def test_two_working_modes_give_distinct_solutions(mech, rng):
    xs = random_reachable_points(mech, rng, 50)
    up = ik(mech, xs, np.ones(2))
    down = ik(mech, xs, -np.ones(2))
    assert np.min(np.abs(wrap(np.asarray(up) - np.asarray(down)))) > 1e-3


# -- direct kinematics ----------------------------------------------------------------
def np_assembly_modes(mech, theta):
    """The two intersections of the rod circles about B_1 and B_2, computed with numpy: (2, 2) [m]."""
    _, _, m = np_lengths(mech)
    b = np_elbows(mech, theta)
    e = b[1] - b[0]
    dist = np.linalg.norm(e)
    along = (m[0] ** 2 - m[1] ** 2 + dist**2) / (2.0 * dist)
    across = np.sqrt(m[0] ** 2 - along**2)
    unit = e / dist
    normal = np.array([-unit[1], unit[0]])
    return np.stack([b[0] + along * unit + across * normal, b[0] + along * unit - across * normal])


@pytest.mark.parametrize("wm", WORKING_MODES, ids=lambda w: f"wm{int(w[0]):+d}{int(w[1]):+d}")
def test_direct_kinematics_finds_the_assembly_mode_of_its_guess(mech, rng, wm):
    xs = random_reachable_points(mech, rng, 100)
    thetas = ik(mech, xs, wm)
    modes = np.stack([np_assembly_modes(mech, th) for th in thetas])  # (100, 2, 2)
    # Away from DK singularities: the two assembly modes well apart (x not on the line B1 B2).
    keep = np.linalg.norm(modes[:, 0] - modes[:, 1], axis=1) > 0.05
    assert keep.sum() > 50
    own = np.argmin(np.linalg.norm(modes - xs[:, None, :], axis=2), axis=1)
    npt.assert_allclose(modes[np.arange(len(xs)), own][keep], xs[keep], atol=1e-9)  # one of them is x
    for which in (0, 1):  # from a guess a few mm off either assembly mode, Newton reaches that one
        guess = modes[:, which] + rng.normal(scale=0.005, size=xs.shape)
        found, residual = (np.asarray(v) for v in batched_dk(mech, jnp.asarray(thetas), jnp.asarray(guess)))
        npt.assert_allclose(found[keep], modes[keep, which], rtol=0, atol=1e-10)
        assert np.max(residual[keep]) < 1e-13


# -- reach ----------------------------------------------------------------------------
def test_reach_margin_sign(mech, rng):
    _, l, m = np_lengths(mech)
    xs = rng.uniform(-3.5, 3.5, size=(2000, 2))
    margins = np.asarray(batched_reach(mech, jnp.asarray(xs)))
    r = np.stack([np_leg_distances(mech, x) for x in xs])
    inside = (r > np.abs(l - m) + 1e-6) & (r < l + m - 1e-6)
    outside = (r < np.abs(l - m) - 1e-6) | (r > l + m + 1e-6)
    assert inside.any() and outside.any()
    assert np.all(margins[inside] > 0)
    assert np.all(margins[outside] < 0)


def test_reach_margin_negative_far_outside_and_inside_hole(five_bar_asym):
    mech = five_bar_asym
    # Far away: beyond l + m of both legs.
    assert np.all(np.asarray(batched_reach(mech, jnp.array([[10.0, 3.0]]))) < 0)
    # Inside the hole of leg 1's annulus: |x - A1| = 0.05 < |l1 - m1| = 0.1.
    margin = np.asarray(batched_reach(mech, jnp.array([[1.0 + 0.05, 0.0]])))[0]
    assert margin[0] < 0
    # Exactly on the outer boundary of leg 2 (r = l2 + m2 = 1.9): zero margin.
    margin = np.asarray(batched_reach(mech, jnp.array([[-0.8, 1.9]])))[0]
    assert margin[1] == pytest.approx(0.0, abs=1e-12)


# -- passive joints -------------------------------------------------------------------
def test_passive_joints_are_rod_minus_arm_angle(mech, rng):
    _, _, m = np_lengths(mech)
    xs = random_reachable_points(mech, rng, 100)
    modes = np.array([WORKING_MODES[i % 4] for i in range(len(xs))])
    thetas = ik(mech, xs, modes)
    theta_ps = np.asarray(_PASSIVE(mech, jnp.asarray(xs), jnp.asarray(thetas)))
    assert theta_ps.shape == (len(xs), FiveBar.n_p)
    assert np.all(theta_ps > -np.pi) and np.all(theta_ps <= np.pi)
    for x, theta, theta_p in zip(xs, thetas, theta_ps):
        rod = x[None, :] - np_elbows(mech, theta)
        expected = wrap(np.arctan2(rod[:, 1], rod[:, 0]) - theta)
        npt.assert_allclose(wrap(theta_p - expected), 0.0, atol=1e-12)
        # Rebuild the output point from the joint chain: T = B_i + m_i (cos, sin)(theta_i + theta_p_i).
        total = theta + theta_p
        rebuilt = np_elbows(mech, theta) + m[:, None] * np.stack([np.cos(total), np.sin(total)], axis=-1)
        npt.assert_allclose(rebuilt, np.stack([x, x]), atol=1e-12)


# -- parameter checks -----------------------------------------------------------------
@pytest.mark.parametrize("field", ["a", "l", "m"])
@pytest.mark.parametrize(
    "bad",
    [(-1.0, 1.0), (1.0, -0.5), (0.0, 1.0), (1.0, 0.0), (np.nan, 1.0), (1.0, np.inf), (1.0, 1.0, 1.0), (1.0,), 1.0],
    ids=["neg0", "neg1", "zero0", "zero1", "nan", "inf", "three", "one", "scalar"],
)
def test_validate_names_the_field(field, bad):
    with pytest.raises(ScpmError, match=rf"^{field}:") as caught:
        FiveBar.create(**{field: bad})
    assert caught.value.field == field and "\n" not in str(caught.value)


def test_validate_direct_construction():
    mech = FiveBar.create()
    bad = dataclasses.replace(mech, legs=dataclasses.replace(mech.legs, arm=jnp.array([1.0, -1.0])))
    with pytest.raises(ScpmError, match=r"^l:"):
        bad.validate()
    valid = FiveBar.create(a=(0.3, 2.0), l=(1e-3, 5.0), m=(7.0, 0.1))
    valid.validate()  # no error
    npt.assert_array_equal(np.asarray(valid.a), [0.3, 2.0])  # the lengths read back as given
    npt.assert_array_equal(np.asarray(valid.l), [1e-3, 5.0])
    npt.assert_array_equal(np.asarray(valid.m), [7.0, 0.1])
    npt.assert_array_equal(np.asarray(valid.base_points()), [[0.3, 0.0], [-2.0, 0.0]])


# -- D_x f in closed form (the generic suite checks it against central differences) -----
def test_output_jacobian_is_twice_the_rods(mech, rng):
    xs, thetas = rng.uniform(-2, 2, (32, 2)), rng.uniform(-np.pi, np.pi, (32, 2))
    jac = check_output_jacobian(mech, xs, thetas)
    # Row i of D_x f is 2 (x - B_i)^T.
    expected = np.stack([2.0 * (x[None, :] - np_elbows(mech, theta)) for x, theta in zip(xs, thetas)])
    npt.assert_allclose(jac, expected, rtol=1e-13, atol=1e-13)


# With l_i = m_i the base joint A_i itself is reachable (every theta_i puts the elbow at
# distance m_i from x = A_i): reach_margin must say so and the IK must stay finite,
# although the law of cosines divides by |x - A_i| = 0 there.
def test_base_joint_is_reachable_when_arm_equals_rod(five_bar):
    x = jnp.array([[1.0, 0.0]])  # A1 of the symmetric five-bar
    assert np.max(np.abs(np.asarray(batched_constraint(five_bar, x, jnp.array([[0.3, 0.0]])))[0, 0])) < 1e-15
    margin = np.asarray(batched_reach(five_bar, x))[0]
    assert margin[0] >= 0
    theta = ik(five_bar, np.asarray(x), np.array([1.0, 1.0]))
    assert np.all(np.isfinite(theta))
    assert abs(float(np.asarray(batched_constraint(five_bar, x, jnp.asarray(theta)))[0, 0])) < 1e-12
