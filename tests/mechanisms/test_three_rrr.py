"""The planar 3-RRR (paper section 5.2): kinematics, D_x f in closed form, the SC motion and torques of Figure 8.

Reference quantities are computed independently with numpy from the geometry stated in
the module docstring: P_i = c + R(phi) p_i, B_i = A_i + l_i (cos, sin)(theta_i),
|P_i - B_i| = m_i.

Run with ``-s`` to see the events found on the Figure 8 path.
"""

from __future__ import annotations

import dataclasses
import itertools
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest
from generic import (
    batched_chains,
    batched_constraint,
    batched_ik,
    batched_reach,
    batched_working_mode,
    check_output_jacobian,
)

import scpm
from scpm import ThreeRRR
from scpm.dynamics.analysis import with_dynamics
from scpm.errors import ScpmError
from scpm.io.scenario import parse_scenario
from scpm.mechanisms.three_rrr import equilateral_triangle
from scpm.pipeline import ScenarioError
from scpm.sc.start import start_state

WORKING_MODES = [np.array(wm, dtype=float) for wm in itertools.product((1.0, -1.0), repeat=3)]
WM_IDS = ["wm" + "".join(f"{int(w):+d}" for w in wm) for wm in WORKING_MODES]

PHI0 = -np.pi / 3  # Figure 8 start: plate at -60 deg, centre at the origin


# -- mechanisms -------------------------------------------------------------------------
@pytest.fixture(scope="module")
def paper():
    """The paper's manipulator: equilateral plates of side 2 m and 1 m, l_i = m_i = 0.7 m."""
    return ThreeRRR.create()


def _asymmetric():
    """Every leg different, plates not equilateral: catches swapped legs and rows."""
    base = equilateral_triangle(2.0) + np.array([[0.05, -0.03], [-0.04, 0.02], [0.03, 0.06]])
    plate = equilateral_triangle(1.0) + np.array([[0.02, 0.01], [-0.03, 0.02], [0.01, -0.04]])
    return ThreeRRR.from_points(base, plate, (0.75, 0.7, 0.65), (0.7, 0.8, 0.72))


@pytest.fixture(scope="module")
def asym():
    return _asymmetric()


@pytest.fixture(params=["paper", "asym"])
def mech(request):
    return request.getfixturevalue(request.param)


# -- independent numpy geometry ---------------------------------------------------------
def np_rot(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def np_platform(mech, x):
    return np.asarray(x[:2])[None, :] + np.asarray(mech.plate) @ np_rot(x[2]).T


def np_elbows(mech, theta):
    return np.asarray(mech.base) + np.asarray(mech.l)[:, None] * np.stack([np.cos(theta), np.sin(theta)], axis=-1)


def np_leg_distances(mech, x):
    return np.linalg.norm(np_platform(mech, x) - np.asarray(mech.base), axis=-1)


def random_reachable_poses(mech, rng, count, margin=0.05):
    l, m = np.asarray(mech.l), np.asarray(mech.m)
    poses = []
    while len(poses) < count:
        x = np.concatenate([rng.uniform(-0.5, 0.5, 2), rng.uniform(-1.8, 1.8, 1)])
        r = np_leg_distances(mech, x)
        if np.all(r > np.abs(l - m) + margin) and np.all(r < l + m - margin):
            poses.append(x)
    return np.array(poses)


def wrap(angle):
    return np.angle(np.exp(1j * np.asarray(angle)))


def cross(u, v):
    return u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]


# -- compiled once for both mechanisms (a ThreeRRR is a pytree of arrays) ----------------
_PASSIVE = jax.jit(jax.vmap(lambda mech, x, th: mech.passive_joints(x, th), in_axes=(None, 0, 0)))


def _chains(mech, xs, thetas):
    return (np.asarray(v) for v in batched_chains(mech, jnp.asarray(xs), jnp.asarray(thetas)))


def ik(mech, xs, wm):
    xs = np.atleast_2d(xs)
    return np.asarray(batched_ik(mech, jnp.asarray(xs), jnp.asarray(np.broadcast_to(wm, xs.shape))))


# -- inverse kinematics ------------------------------------------------------------------
@pytest.mark.parametrize("wm", WORKING_MODES, ids=WM_IDS)
def test_inverse_kinematics_satisfies_constraint_and_working_mode(mech, rng, wm):
    xs = random_reachable_poses(mech, rng, 100)
    thetas = ik(mech, xs, wm)
    f = np.asarray(batched_constraint(mech, jnp.asarray(xs), jnp.asarray(thetas)))
    assert np.max(np.abs(f)) < 1e-12
    modes = np.asarray(batched_working_mode(mech, jnp.asarray(xs), jnp.asarray(thetas)))
    npt.assert_array_equal(modes, np.broadcast_to(wm, modes.shape))
    m = np.asarray(mech.m)
    base = np.asarray(mech.base)
    for x, theta in zip(xs, thetas):
        platform, elbows = np_platform(mech, x), np_elbows(mech, theta)
        # The rods have their lengths ...
        npt.assert_allclose(np.linalg.norm(platform - elbows, axis=-1), m, rtol=0, atol=1e-12)
        # ... and the documented convention: +1 <=> elbow counter-clockwise of A_i -> P_i.
        npt.assert_array_equal(np.sign(cross(platform - base, elbows - base)), wm)


def test_two_working_modes_give_distinct_solutions(mech, rng):
    xs = random_reachable_poses(mech, rng, 50)
    up, down = ik(mech, xs, np.ones(3)), ik(mech, xs, -np.ones(3))
    assert np.min(np.abs(wrap(up - down))) > 1e-3


def test_reach_margin_sign(mech, rng):
    l, m = np.asarray(mech.l), np.asarray(mech.m)
    xs = np.column_stack([rng.uniform(-1.5, 1.5, (3000, 2)), rng.uniform(-np.pi, np.pi, 3000)])
    margins = np.asarray(batched_reach(mech, jnp.asarray(xs)))
    r = np.stack([np_leg_distances(mech, x) for x in xs])
    inside = (r > np.abs(l - m) + 1e-6) & (r < l + m - 1e-6)
    outside = (r < np.abs(l - m) - 1e-6) | (r > l + m + 1e-6)
    assert inside.sum() > 100 and outside.sum() > 100
    assert np.all(margins[inside] > 0)
    assert np.all(margins[outside] < 0)
    # Far away every leg is out of reach.
    assert np.all(np.asarray(batched_reach(mech, jnp.array([[5.0, -3.0, 0.4]]))) < 0)


def test_paper_reach_along_the_rotation_about_the_centre(paper):
    # Centre at the origin: |P_i - A_i|^2 = R_b^2 + R_p^2 - 2 R_b R_p cos(phi), R = side / sqrt(3).
    r_b, r_p = 2.0 / np.sqrt(3.0), 1.0 / np.sqrt(3.0)
    limit = np.arccos((r_b**2 + r_p**2 - 1.4**2) / (2 * r_b * r_p))
    xs = np.array([[0.0, 0.0, limit - 1e-6], [0.0, 0.0, limit + 1e-6], [0.0, 0.0, -limit - 1e-6]])
    margins = np.asarray(batched_reach(paper, jnp.asarray(xs)))
    assert np.all(margins[0] > 0) and np.all(margins[1:] < 0)


# -- passive joints, sub-chains and drawing ---------------------------------------------
def test_passive_joints_follow_the_documented_convention(mech, rng):
    xs = random_reachable_poses(mech, rng, 100)
    modes = np.array([WORKING_MODES[i % 8] for i in range(len(xs))])
    thetas = ik(mech, xs, modes)
    theta_ps = np.asarray(_PASSIVE(mech, jnp.asarray(xs), jnp.asarray(thetas)))
    assert theta_ps.shape == (len(xs), ThreeRRR.n_p)
    assert np.all(theta_ps > -np.pi) and np.all(theta_ps <= np.pi)
    for x, theta, theta_p in zip(xs, thetas, theta_ps.reshape(-1, 3, 2)):
        platform, elbows = np_platform(mech, x), np_elbows(mech, theta)
        rod = platform - elbows
        to_centre = x[None, :2] - platform
        npt.assert_allclose(wrap(theta_p[:, 0] - (np.arctan2(rod[:, 1], rod[:, 0]) - theta)), 0.0, atol=1e-12)
        link = np.arctan2(to_centre[:, 1], to_centre[:, 0])
        npt.assert_allclose(wrap(theta_p[:, 1] - (link - np.arctan2(rod[:, 1], rod[:, 0]))), 0.0, atol=1e-12)
        # The serial chain A_i -> B_i -> P_i -> centre, links l_i, m_i, |p_i|.
        psi1, psi2 = theta + theta_p[:, 0], theta + theta_p[:, 0] + theta_p[:, 1]
        rebuilt = elbows + np.asarray(mech.m)[:, None] * np.stack([np.cos(psi1), np.sin(psi1)], axis=-1)
        npt.assert_allclose(rebuilt, platform, atol=1e-12)
        centre = rebuilt + np.linalg.norm(np.asarray(mech.plate), axis=1)[:, None] * np.stack([np.cos(psi2), np.sin(psi2)], -1)
        npt.assert_allclose(centre, np.broadcast_to(x[:2], (3, 2)), atol=1e-12)


def test_sub_chain_closure_vanishes_and_output_reproduces_the_pose(mech, rng):
    xs = random_reachable_poses(mech, rng, 60)
    modes = np.array([WORKING_MODES[(5 * i) % 8] for i in range(len(xs))])
    thetas = ik(mech, xs, modes)
    phi, residual, outputs, _ = _chains(mech, xs, thetas)
    assert phi.shape == (len(xs), 3, 3)
    npt.assert_array_equal(phi[:, :, 0], thetas)
    assert np.max(np.abs(residual)) < 1e-14
    npt.assert_allclose(outputs[..., :2], np.broadcast_to(xs[:, None, :2], (len(xs), 3, 2)), atol=1e-14)
    npt.assert_allclose(wrap(outputs[..., 2] - xs[:, None, 2]), 0.0, atol=1e-14)


def test_sub_chain_closure_first_row_is_constraint_row(mech, rng):
    xs = np.column_stack([rng.uniform(-1, 1, (40, 2)), rng.uniform(-np.pi, np.pi, 40)])
    thetas = rng.uniform(-np.pi, np.pi, (40, 3))
    phis = rng.uniform(-np.pi, np.pi, (40, 3, 3))
    phis[:, :, 0] = thetas
    f = np.asarray(batched_constraint(mech, jnp.asarray(xs), jnp.asarray(thetas)))
    rows = jax.jit(
        jax.vmap(lambda mech, x, p: jnp.stack([mech.sub_chain_closure(i, x, p[i]) for i in range(3)]), in_axes=(None, 0, 0))
    )(mech, jnp.asarray(xs), jnp.asarray(phis))
    rows = np.asarray(rows)
    npt.assert_allclose(rows[:, :, 0], f, rtol=1e-13, atol=1e-14)
    assert np.max(np.abs(rows[:, :, 1:])) > 0.1, "off the closure the passive rows do not vanish"


def test_passive_block_of_the_closure_is_regular(mech, rng):
    xs = random_reachable_poses(mech, rng, 20)
    thetas = ik(mech, xs, np.ones(3))
    *_, d_phi = _chains(mech, xs, thetas)
    m = np.asarray(mech.m)
    # (14): no passive joint in f_i; J_pp = [[-m_i, 0], [1, 1]], det -m_i != 0.
    npt.assert_array_equal(d_phi[:, :, 0, 1:], 0.0)
    expected = np.stack([np.array([[-mi, 0.0], [1.0, 1.0]]) for mi in m])
    npt.assert_allclose(d_phi[:, :, 1:, 1:], np.broadcast_to(expected, (len(xs), 3, 2, 2)), atol=1e-12)


def test_link_polylines(mech, rng):
    x = random_reachable_poses(mech, rng, 1)[0]
    theta = ik(mech, x, np.array([1.0, -1.0, 1.0]))[0]
    lines = mech.link_polylines(x, theta)
    assert len(lines) == 5 and all(isinstance(line, np.ndarray) for line in lines)
    base, plate = lines[0], lines[1]
    npt.assert_allclose(base, np.asarray(mech.base)[[0, 1, 2, 0]], atol=1e-15)
    npt.assert_allclose(plate, np_platform(mech, x)[[0, 1, 2, 0]], atol=1e-14)
    for i, leg in enumerate(lines[2:]):
        assert leg.shape == (3, 2)
        npt.assert_allclose(leg[0], np.asarray(mech.base)[i], atol=1e-15)
        npt.assert_allclose(np.linalg.norm(leg[1] - leg[0]), float(mech.l[i]), rtol=1e-13)
        npt.assert_allclose(np.linalg.norm(leg[2] - leg[1]), float(mech.m[i]), rtol=1e-12)
        npt.assert_allclose(leg[2], plate[i], atol=1e-14)


# -- parameter checks -------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "bad"),
    [
        ("base_side", -2.0),
        ("base_side", [0.0]),
        ("base_side", [2.0, 1.0]),
        ("plate_side", np.nan),
        ("plate_side", [np.inf]),
        ("l", (0.7, -0.7, 0.7)),
        ("l", (0.7, 0.7)),
        ("m", (0.7, 0.7, 0.0)),
        ("m", (0.7, np.nan, 0.7)),
        ("m", 0.7),
    ],
)
def test_create_validates_and_names_the_field(field, bad):
    with pytest.raises(ScpmError, match=rf"^{field}:") as caught:
        ThreeRRR.create(**{field: bad})
    assert caught.value.field == field and "\n" not in str(caught.value)


def test_from_points_and_validate_name_the_field():
    tri = equilateral_triangle(1.0)
    with pytest.raises(ValueError, match=r"^base:"):
        ThreeRRR.from_points(tri[:2], tri, (1.0,) * 3, (1.0,) * 3)
    with pytest.raises(ValueError, match=r"^plate:"):
        ThreeRRR.from_points(tri, tri + np.array([[np.nan, 0.0]] * 3), (1.0,) * 3, (1.0,) * 3)
    valid = ThreeRRR.from_points(tri, tri, (1.0,) * 3, (1.0,) * 3)
    direct = dataclasses.replace(valid, legs=dataclasses.replace(valid.legs, arm=jnp.array([1.0, -1.0, 1.0])))
    with pytest.raises(ScpmError, match=r"^l:"):
        direct.validate()
    ThreeRRR.create(base_side=[3.0], plate_side=0.2, l=(1.0, 2.0, 3.0), m=(0.1, 0.2, 0.3)).validate()  # valid


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"plate_mass": -1.0}, "plate_mass:"),
        ({"plate_inertia": [1.0, 2.0]}, "plate_inertia:"),
        ({"arm_masses": (10.0, 10.0)}, "arm_masses:"),
        ({"rod_masses": (10.0, np.nan, 10.0)}, "rod_masses:"),
        ({"rod_inertias": (0.0, -0.1, 0.0)}, "rod_inertias:"),
        ({"link_mass_position": 1.5}, "link_mass_position:"),
        ({"link_mass_position": [0.5, 0.5]}, "link_mass_position:"),
        ({"gravity": (0.0, 0.0, -9.81)}, "gravity:"),
    ],
)
def test_dynamic_parameters_name_the_field(paper, kwargs, field):
    with pytest.raises(ValueError, match=f"^{field}"):
        paper.dynamic_parameters(**kwargs)


def test_default_dynamic_parameters_are_the_papers(paper):
    params = paper.dynamic_parameters()
    assert not params.distribute_output
    assert params.chains.link == (0, 1)
    npt.assert_array_equal(params.chains.mass, 10.0)
    npt.assert_array_equal(params.chains.inertia, 0.0)
    npt.assert_allclose(params.chains.offset[:, 0], [[0.35, 0.0]] * 3)  # mid-arm
    npt.assert_allclose(params.chains.offset[:, 1], [[0.35, 0.0]] * 3)  # mid-rod
    assert float(params.output.mass) == 10.0 and float(params.output.inertia) == 10.0
    npt.assert_array_equal(params.gravity, [0.0, 0.0])
    # Arm and rod masses sit at the given fraction of their own link's length.
    asym = _asymmetric()
    offset = np.asarray(asym.dynamic_parameters(link_mass_position=0.25).chains.offset)
    npt.assert_allclose(offset[:, 0, 0], 0.25 * np.asarray(asym.l), rtol=1e-15)
    npt.assert_allclose(offset[:, 1, 0], 0.25 * np.asarray(asym.m), rtol=1e-15)
    npt.assert_array_equal(offset[:, :, 1], 0.0)


SCENARIO = f"""
[mechanism]
kind = "three_rrr"
base_side = 2.0
plate_side = 1.0
l = [0.7, 0.7, 0.7]
m = [0.7, 0.7, 0.7]
[path]
kind = "line"
point = [0.0, 0.0, {PHI0!r}]
direction = [0.0, 0.0, 1.0]
[start]
s = 0.0
working_mode = [1, 1, 1]
[motion]
law = "natural"
b = 1.0
duration = 5.0
[dynamics]
plate_mass = 10.0
plate_inertia = 10.0
arm_masses = [10.0, 10.0, 10.0]
rod_masses = [10.0, 10.0, 10.0]
link_mass_position = 0.5
gravity = [0.0, 0.0]
"""


def test_scenario_builds_the_papers_manipulator(paper):
    scenario = parse_scenario(tomllib.loads(SCENARIO))
    assert isinstance(scenario.mechanism, ThreeRRR)
    npt.assert_array_equal(scenario.mechanism.base, paper.base)
    npt.assert_array_equal(scenario.mechanism.plate, paper.plate)
    npt.assert_allclose(scenario.q0, start_state(paper, scenario.path, 0.0, working_mode=[1, 1, 1]))
    assert float(scenario.dynamics.output.inertia) == 10.0
    for old, new, field in [
        ("l = [0.7, 0.7, 0.7]", "l = [0.7, -0.7, 0.7]", "mechanism.l:"),
        ("plate_side = 1.0", "plate_side = [1.0, 2.0]", "mechanism.plate_side:"),
        ("link_mass_position = 0.5", "link_mass_position = 2.0", "dynamics.link_mass_position:"),
    ]:
        with pytest.raises(ScenarioError, match=f"^{field}"):
            parse_scenario(tomllib.loads(SCENARIO.replace(old, new)))


# -- D_x f in closed form (the generic suite checks it against central differences) -------
def test_output_jacobian_in_closed_form(mech, rng):
    xs = np.column_stack([rng.uniform(-1, 1, (32, 2)), rng.uniform(-np.pi, np.pi, 32)])
    thetas = rng.uniform(-np.pi, np.pi, (32, 3))
    jac = check_output_jacobian(mech, xs, thetas)
    for x, theta, d_x_f in zip(xs, thetas, jac):
        # Row i of D_x f is 2 [rod_i, (R(phi + pi/2) p_i) . rod_i], rod_i = P_i - B_i.
        rod = np_platform(mech, x) - np_elbows(mech, theta)
        lever = np.asarray(mech.plate) @ np_rot(x[2] + np.pi / 2).T
        npt.assert_allclose(d_x_f, 2.0 * np.column_stack([rod, np.sum(lever * rod, axis=1)]), rtol=1e-13, atol=1e-13)


# -- the SC motion of Figure 8 -----------------------------------------------------------
FIG8_PATH = scpm.LinePath.create([0.0, 0.0, PHI0], [0.0, 0.0, 1.0])  # phi = PHI0 + s, centre fixed
LAW = scpm.NaturalMotion.create(1.0)


def _dual_angle():
    """phi at which every rod line passes through the plate centre (the symmetric DK singularity).

    Then B_i lies on the ray from the centre through P_i at |OB| = R_p + m, and the angle
    A_i O B_i follows from the triangle (R_b, l, R_p + m); working mode +1 puts B_i
    counter-clockwise of A_i -> P_i, i.e. P_i clockwise of A_i: phi < 0.
    """
    r_b, r_p, l, m = 2.0 / np.sqrt(3.0), 1.0 / np.sqrt(3.0), 0.7, 0.7
    ob = r_p + m
    return -np.arccos((r_b**2 + ob**2 - l**2) / (2 * r_b * ob))


@pytest.fixture(scope="module")
def fig8(paper):
    q0 = start_state(paper, FIG8_PATH, 0.0, working_mode=[1, 1, 1])
    return scpm.simulate(paper, FIG8_PATH, LAW, q0, duration=10.0, step=0.01)


def test_fig8_motion_crosses_one_dk_singularity_in_dual_self_motion(paper, fig8):
    result = fig8
    print(f"\n3-RRR, Figure 8 path: phi = {PHI0:.6f} + s, centre at the origin, working modes +1, b = 1")
    for e in result.events:
        print(
            f"  {e.kind.value:20s} source={e.source:5s} {e.contact:9s} t={e.t:.9f} s  x={np.array2string(e.x, precision=9)}"
            f"  dtheta_a={np.array2string(e.dtheta_a, precision=3)}  dphi={e.dx[2]:.6f} rad/s"
        )
    print(f"  status: {result.status.name}, phi from {result['x'][0, 2]:.6f} to {result['x'][-1, 2]:.6f} rad")
    assert result.success and len(result.t) == 1001
    assert np.max(result["residual"]) <= 1e-10
    # The centre stays at the origin and the three legs move alike (symmetric start).
    npt.assert_allclose(result["x"][:, :2], 0.0, atol=1e-12)
    theta = result["theta_a"]
    npt.assert_allclose(wrap(theta[:, 1] - theta[:, 0] - 2 * np.pi / 3), 0.0, atol=1e-9)
    npt.assert_allclose(wrap(theta[:, 2] - theta[:, 0] + 2 * np.pi / 3), 0.0, atol=1e-9)
    # Under natural motion the plate's angular velocity is b det D_theta f.
    npt.assert_allclose(result["dx"][:, 2], result["b"] * result["det_ik"], rtol=1e-12, atol=1e-15)

    dk = [e for e in result.events if e.source in ("dk", "dk+ik")]
    assert len(dk) == 1, [(e.kind.value, e.t) for e in result.events]
    event = dk[0]
    assert event.kind.value == "dual_self_motion" and event.contact == "crossing"
    assert 0.4 < event.t < 0.7
    npt.assert_allclose(event.x, [0.0, 0.0, _dual_angle()], atol=1e-8)
    # Dual self-motion: the plate turns while every active joint stands still.
    assert abs(event.dx[2]) > 0.1
    assert np.linalg.norm(event.dtheta_a) <= 1e-9 * abs(event.dx[2])
    # The samples bracket a sign change of det D_x f.
    k = int(event.t / 0.01)
    assert np.sign(result["det_dk"][k]) != np.sign(result["det_dk"][k + 1])


def test_fig8_mirror_image_gives_the_same_motion(paper, fig8):
    # Reflection x -> -x maps the manipulator onto itself, phi -> -phi and flips working modes.
    path = scpm.LinePath.create([0.0, 0.0, -PHI0], [0.0, 0.0, 1.0])
    mirror = scpm.simulate(paper, path, LAW, start_state(paper, path, 0.0, working_mode=[-1, -1, -1]), duration=10.0)
    npt.assert_allclose(mirror["x"][:, 2], -fig8["x"][:, 2], atol=1e-9)
    assert [e.kind for e in mirror.events] == [e.kind for e in fig8.events]
    npt.assert_allclose([e.t for e in mirror.events], [e.t for e in fig8.events], atol=1e-9)


def test_fig8_torque_is_infeasible_at_the_dual_self_motion(paper, fig8):
    result = with_dynamics(fig8, paper, paper.dynamic_parameters(), FIG8_PATH, LAW)
    (event,) = [e for e in result.events if e.source in ("dk", "dk+ik")]
    print(f"\n  torque verdict at t = {event.t:.6f} s: {event.dynamics}")
    tau = np.max(np.abs(result["tau"]), axis=1)
    print(f"  max |tau| = {tau.max():.4g} N m at t = {result.t[np.argmax(tau)]:.2f} s, median {np.median(tau):.4g} N m")
    assert event.torque_verdict == "torque_infeasible"
    npt.assert_allclose(np.abs(event.dynamics.kernel), [0.0, 0.0, 1.0], atol=1e-9)  # plate rotation
    assert np.all(np.isfinite(result["tau"]))
    assert abs(result.t[np.argmax(tau)] - event.t) <= 0.011
    assert tau.max() > 1e2 * np.median(tau)
    # The torque changes sign across the singular point (paper: "a quick change in the sign").
    k = int(event.t / 0.01)
    assert np.all(np.sign(result["tau"][k]) != np.sign(result["tau"][k + 1]))
