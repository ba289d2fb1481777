"""Singularity maps against single-state determinants and the five-bar's geometry."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from scpm import FiveBar, ThreeRRR
from scpm.studies.maps import (
    singularity_map,
    touching_points,
    trajectory_working_modes,
    working_modes,
    zero_crossings,
)

RES = 201


@pytest.fixture(scope="module")
def five_bar_map():
    mech = FiveBar.create(a=(1.0, 1.0), l=(1.0, 1.0), m=(1.0, 1.0))
    xs, ys = np.linspace(-1.1, 1.1, RES), np.linspace(-1.8, 1.8, RES)
    return mech, xs, ys, singularity_map(mech, (xs, ys))


@jax.jit
def _rods(mech, x, mode):
    """Rod vectors x - B_i (k, 2, 2) and elbows (k, 2, 2) at points x (k, 2), from the IK."""
    elbows = jax.vmap(lambda p: mech.elbows(mech.inverse_kinematics(p, mode)))(x)
    return x[:, None, :] - elbows, elbows


def test_grid_values_match_single_states(five_bar_map, rng):
    mech, xs, ys, smap = five_bar_map
    reach = smap["reachable"]
    for j, mode in enumerate(smap.working_modes):
        rows, cols = np.nonzero(reach[j])
        for k in rng.choice(len(rows), 8, replace=False):
            x = np.array([xs[cols[k]], ys[rows[k]]])
            theta = np.asarray(mech.inverse_kinematics(jnp.asarray(x), jnp.asarray(mode)))
            d_x_f = np.asarray(jax.jacfwd(mech.constraint)(jnp.asarray(x), jnp.asarray(theta)))
            # D_theta f by central differences: an independent route to det D_theta f.
            h = 1e-6

            def f(th, x=x):
                return np.asarray(mech.constraint(jnp.asarray(x), jnp.asarray(th)))

            d_theta = [(f(theta + h * e) - f(theta - h * e))[i] / (2 * h) for i, e in enumerate(np.eye(2))]
            assert smap["det_dk"][j, rows[k], cols[k]] == pytest.approx(np.linalg.det(d_x_f), abs=1e-12)
            assert smap["det_ik"][j, rows[k], cols[k]] == pytest.approx(np.prod(d_theta), rel=1e-6, abs=1e-8)
            assert smap["cond_dk"][j, rows[k], cols[k]] == pytest.approx(np.linalg.cond(d_x_f), rel=1e-6)
            assert np.allclose(smap["theta_a"][j, rows[k], cols[k]], theta)


def test_trajectory_working_modes_give_back_the_ik_branch(five_bar_map, rng):
    """The working mode of (x, IK(x, mode)) is that mode, away from the IK locus where branches meet."""
    mech, xs, ys, smap = five_bar_map
    for j, mode in enumerate(smap.working_modes):
        rows, cols = np.nonzero(smap["reachable"][j] & (np.abs(smap["det_ik"][j]) > 1e-3))
        pick = rng.choice(len(rows), 50, replace=False)
        x = np.stack([xs[cols[pick]], ys[rows[pick]]], axis=1)
        modes = trajectory_working_modes(mech, x, smap["theta_a"][j][rows[pick], cols[pick]])
        assert modes.shape == (50, 2)
        np.testing.assert_array_equal(modes, np.broadcast_to(mode, (50, 2)))


def test_unreachable_is_nan_and_matches_reach_margin(five_bar_map):
    mech, xs, ys, smap = five_bar_map
    X, Y = np.meshgrid(xs, ys)
    margin = np.asarray(jax.vmap(mech.reach_margin)(jnp.asarray(np.stack([X.ravel(), Y.ravel()], 1))))
    expected = np.all(margin >= 0, axis=1).reshape(X.shape)
    assert 0.2 < expected.mean() < 0.9
    for j in range(len(smap.working_modes)):
        assert np.array_equal(smap["reachable"][j], expected)
        assert np.all(np.isnan(smap["det_dk"][j][~expected])) and np.all(np.isfinite(smap["det_dk"][j][expected]))
        assert np.all(np.isfinite(smap["cond_dk"][j][expected]))


def test_dk_locus_through_coincident_elbows(five_bar_map):
    """(0, 1): both elbows at the origin in mode (+1, -1), rods collinear in (-1, +1)."""
    mech, xs, ys, smap = five_bar_map
    h = xs[1] - xs[0]
    modes = [tuple(m) for m in smap.working_modes]
    single = singularity_map(mech, (np.array([0.0]), np.array([1.0])))
    for mode in ((1, -1), (-1, 1)):
        assert abs(single["det_dk"][modes.index(mode), 0, 0]) < 1e-12
    # Mode (+1, -1): a curve of coincident elbows where det D_x f touches zero.
    j = modes.index((1, -1))
    touch = touching_points(smap["dk_measure"][j], xs, ys)
    assert np.min(np.linalg.norm(touch - [0.0, 1.0], axis=1)) < h
    _, elbows = _rods(mech, jnp.asarray(touch), jnp.asarray((1, -1)))
    assert len(touch) > 50 and np.all(np.linalg.norm(elbows[:, 0] - elbows[:, 1], axis=1) < 10 * h)
    # Mode (-1, +1): det D_x f changes sign through (0, 1), the rods collinear there.
    j = modes.index((-1, 1))
    crossings = zero_crossings(smap["det_dk"][j], xs, ys)
    assert np.min(np.linalg.norm(crossings - [0.0, 1.0], axis=1)) < h


@pytest.mark.parametrize("mode_index", range(4))
def test_sign_change_locus_is_collinear_rods(five_bar_map, mode_index):
    mech, xs, ys, smap = five_bar_map
    h = xs[1] - xs[0]
    mode = smap.working_modes[mode_index]
    crossings = zero_crossings(smap["det_dk"][mode_index], xs, ys)
    assert len(crossings) > 50
    rods, _ = (np.asarray(v) for v in _rods(mech, jnp.asarray(crossings), jnp.asarray(mode)))
    sine = np.abs(rods[:, 0, 0] * rods[:, 1, 1] - rods[:, 0, 1] * rods[:, 1, 0]) / np.prod(np.linalg.norm(rods, axis=2), axis=1)
    assert np.all(sine < 5 * h)


def test_three_rrr_volume_against_single_states(rng):
    mech = ThreeRRR.create()
    xs, ys, phis = np.linspace(-0.5, 0.5, 21), np.linspace(-0.5, 0.5, 21), np.array([0.0, 0.1])
    volume = singularity_map(mech, (xs, ys, phis), free=(0, 1, 2), modes=working_modes(3)[:2])
    assert volume["det_dk"].shape == (2, 2, 21, 21)
    found = np.nonzero(volume["reachable"])
    assert len(found[0]) > 20
    for k in rng.choice(len(found[0]), 5, replace=False):
        j, p, r, c = (int(v[k]) for v in found)
        x = jnp.asarray([xs[c], ys[r], phis[p]])
        theta = mech.inverse_kinematics(x, jnp.asarray(volume.working_modes[j]))
        d_x_f = np.asarray(jax.jacfwd(mech.constraint)(x, theta))
        assert volume["det_dk"][j, p, r, c] == pytest.approx(np.linalg.det(d_x_f), rel=1e-9, abs=1e-12)
        assert volume["cond_dk"][j, p, r, c] == pytest.approx(np.linalg.cond(d_x_f), rel=1e-6)


# -- a robot of actuated leg lengths -------------------------------------------------------
def test_leg_length_robot_extent_and_its_one_working_mode():
    """The window comes from the legs' lengths (the stroke, or the base's size without one), not from
    arm lengths the robot does not have; a leg has one inverse-kinematics branch, so one panel."""
    from scpm.mechanisms.three_rpr import ThreeRPR
    from scpm.studies.maps import default_extent, reachable_extent

    free = ThreeRPR.create()
    xmin, xmax, ymin, ymax = default_extent(free)
    base = np.asarray(free.legs.base)
    assert xmin < base[:, 0].min() - 1.0 and xmax > base[:, 0].max() + 1.0
    assert ymin < base[:, 1].min() - 1.0 and ymax > base[:, 1].max() + 1.0
    limited = ThreeRPR.create(stroke=[0.5, 1.6])
    extent = default_extent(limited)
    assert extent[1] - extent[0] < xmax - xmin
    xs, ys = np.linspace(extent[0], extent[1], 41), np.linspace(extent[2], extent[3], 41)
    smap = singularity_map(limited, (xs, ys), fixed=np.array([0.0, 0.0, np.pi / 2]))
    assert smap.working_modes.tolist() == [[1, 1, 1]]
    reach = smap["reachable"][0]
    assert reach.any() and not reach[0].any() and not reach[-1].any()  # the stroke bounds the workspace inside the window
    # the homothetic orientation: singular at every reachable position
    assert np.nanmax(np.abs(smap["dk_measure"][0])) < 1e-12
    lo, hi = reachable_extent(limited, resolution=60)[:2]
    assert extent[0] <= lo < hi <= extent[1]


# -- the default window: every reachable output position inside ----------------------------------
def _extent_robots():
    """Robots of every leg type, their lengths all different; the bound of their reach from the geometry,
    written out with numpy: |x - A_i| <= l_i + m_i + |c_i| (arms), the slider's travel plus the rod plus |c_i|."""
    from scpm.mechanisms import Delta, LinearDelta, ThreePRR, ThreeRPR
    from scpm.mechanisms.legs.described import ArmLeg, describe
    from scpm.mechanisms.three_rrr import equilateral_triangle

    def sliders(stroke, **parameters):  # ThreePRR.create has no stroke: the slider legs' own limits
        mech = ThreePRR.create(**parameters)
        return dataclasses.replace(mech, legs=dataclasses.replace(mech.legs, stroke=jnp.asarray(np.tile(stroke, (3, 1)))))

    base = equilateral_triangle(2.0) + np.array([[0.05, -0.03], [-0.04, 0.02], [0.03, 0.06]])
    plate = equilateral_triangle(1.0) + np.array([[0.02, 0.01], [-0.03, 0.02], [0.01, -0.04]])
    return {
        "five_bar": FiveBar.create(a=(1.0, 0.8), l=(1.1, 0.9), m=(1.2, 1.0)),
        "three_rrr": ThreeRRR.from_points(base, plate, (0.75, 0.7, 0.65), (0.7, 0.8, 0.72)),
        "delta": Delta.from_legs(
            np.radians([3.0, 118.0, 245.0]), (0.21, 0.19, 0.2), (0.05, 0.06, 0.045), (0.36, 0.33, 0.35), (0.82, 0.78, 0.8)
        ),
        "three_rpr": ThreeRPR.create(stroke=[0.4, 1.3]),
        "three_prr": sliders([0.2, 1.5]),  # along the base's sides from A_i (x_ref: 0.41 and 1.32 m)
        "three_prr/long rods": sliders([1.6, 2.1], m=1.0),  # reach beyond the strokes: the rods' (x_ref: 1.85 m)
        "legs/arm": describe("planar_pose", [ArmLeg(base=b, platform=c, arm=0.7, rod=0.75) for b, c in zip(base, plate)]),
        "linear_delta": LinearDelta.create(),
    }


@jax.jit
def _reachable(mech, x):
    return jnp.all(jax.vmap(mech.reach_margin)(x) >= 0.0, axis=1)


@pytest.mark.parametrize("name", list(_extent_robots()))
def test_default_extent_holds_every_reachable_position(name, rng):
    """200 000 random poses in a box a fifth beyond the reach of every leg: every reachable one (each leg's reach margin
    >= 0) lies inside the window, and the window is no more than three times the
    reachable positions' spread along each axis (the rods' lengths count: leaving them out, as a window from
    the strokes alone, puts reachable slider and arm robots' positions outside)."""
    from scpm.studies.maps import default_extent

    mech = _extent_robots()[name]
    legs = mech.legs
    base, plate = np.asarray(legs.base), np.asarray(legs.plate)
    length = (np.asarray(legs.arm) if hasattr(legs, "arm") else 0.0) + (np.asarray(legs.rod) if hasattr(legs, "rod") else 0.0)
    stroke = np.asarray(getattr(legs, "stroke", np.zeros((mech.n, 2))))
    stroke = np.where(np.isfinite(stroke), stroke, 0.0)  # the linear Delta's towers: vertical, no reach across
    # every reachable platform origin is within this of every base point (numpy, from the geometry)
    reach = float(np.max(np.abs(stroke)) + np.max(length) + np.max(np.linalg.norm(plate, axis=1)))
    count = 200_000
    x = rng.uniform(-1.0, 1.0, (count, mech.n))
    x[:, :2] = base[:, :2].mean(axis=0) + 1.2 * (np.ptp(base[:, :2], axis=0) / 2 + reach) * x[:, :2]
    if mech.n == 3 and mech.output.rotates:  # (x, y, phi): turned by up to 1 rad
        x[:, 2] = rng.uniform(-1.0, 1.0, count)
    if name == "delta":  # below the base, within the legs' reach
        x[:, 2] = rng.uniform(-1.2, 0.0, count)
    if name == "linear_delta":  # along the towers
        x[:, 2] = rng.uniform(-0.2, 1.0, count)
    inside = x[np.asarray(_reachable(mech, jnp.asarray(x)))][:, :2]
    if len(inside) <= 100:  # seen once in CI (legs/arm, 0 of 200 000), not reproduced: say what the margins were
        margins = np.asarray(jax.vmap(mech.reach_margin)(jnp.asarray(x)))
        raise AssertionError(
            f"{name}: too few reachable samples ({len(inside)}); margins {margins.dtype}, "
            f"{np.isnan(margins).sum()} NaN, range [{np.nanmin(margins):.3g}, {np.nanmax(margins):.3g}], "
            f"unjitted reachable {int(np.sum(np.all(margins >= 0.0, axis=1)))}, x range [{x.min():.3g}, {x.max():.3g}]"
        )
    xmin, xmax, ymin, ymax = default_extent(mech)
    assert np.all((inside[:, 0] >= xmin) & (inside[:, 0] <= xmax) & (inside[:, 1] >= ymin) & (inside[:, 1] <= ymax)), name
    spread = np.ptp(inside, axis=0)
    print(
        f"\n  {name}: window {xmax - xmin:.3f} x {ymax - ymin:.3f} m, reachable samples span {spread[0]:.3f} x {spread[1]:.3f} m"
    )
    assert xmax - xmin <= 3.0 * spread[0] and ymax - ymin <= 3.0 * spread[1]


def test_default_extent_refuses_a_mechanism_not_built_from_legs(five_bar):
    from scpm.errors import ArgumentError
    from scpm.mechanisms.base import Mechanism
    from scpm.studies.maps import default_extent

    class Bare(Mechanism):  # the protocol only, no legs
        pass

    Bare.__abstractmethods__ = frozenset()
    with pytest.raises(ArgumentError, match="^mech: a Bare is not built from legs"):
        default_extent(Bare())
