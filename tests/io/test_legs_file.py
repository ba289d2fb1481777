"""The robot file, ``[mechanism] kind = "legs"``: a robot described by its output and its legs is the
built-in robot of the same description (the bundled 3-RPR's run to 1e-12, the 3-PRR's, linear Delta's
and Gough-Stewart's arrays; the five-bar demo's and the 3-RRR fig8's events and torques to 1e-12 as arm legs,
the Delta's and HEXA's arrays), and every bad description is a one-line error naming the field.

The 3-RPR and five-bar runs compile programs of their own (about 20 s each on 2 cores, as many again for the
built-in robots' where no other test has compiled them), the 3-RRR's for longer (the slow tier); the rest
builds robots and parses. Run with ``-s`` to see the measured differences.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import jax
import jax.numpy as jnp
import numpy as np
import numpy.testing as npt
import pytest

from scpm.io.scenario import bundled_scenario, dynamics_from_table, load_scenario, parse_scenario
from scpm.mechanisms import Delta, GoughStewart, Hexa, LinearDelta, ThreePRR, ThreeRPR
from scpm.mechanisms.legs.described import LEG_TYPES, OUTPUTS, ArmLeg, LengthLeg, SliderLeg, describe
from scpm.mechanisms.linear_delta import tower_layout
from scpm.pipeline import ScenarioError, run_scenario
from scpm.se3 import exp_so3, pose_vector

RPR = bundled_scenario("three_rpr").read_text()
RPR_BASE = [[-0.8660254037844386, -0.5], [0.8660254037844386, -0.5], [0.0, 1.0]]
RPR_PLATFORM = [[0.15, -0.25980762113533157], [0.15, 0.25980762113533157], [-0.3, 0.0]]


def value(v) -> str:
    return json.dumps(v)  # a TOML array or string as JSON writes it


def legs_table(output: str, legs: list[dict], **keys) -> str:
    """A ``[mechanism]`` table of kind = "legs" with one ``[[mechanism.leg]]`` table per leg."""
    lines = ["[mechanism]", 'kind = "legs"', f"output = {value(output)}", *(f"{k} = {value(v)}" for k, v in keys.items())]
    for leg in legs:
        lines += ["", "[[mechanism.leg]]", *(f"{k} = {value(v)}" for k, v in leg.items())]
    return "\n".join(lines) + "\n\n"


def with_mechanism(scenario: str, table: str) -> str:
    """``scenario`` with its [mechanism] table replaced (it must come first, before [path])."""
    return table + scenario[scenario.index("[path]") :]


def rpr_legs(**changes) -> list[dict]:
    """The bundled 3-RPR as three length legs; ``changes`` maps leg index (0-based) to keys to set."""
    legs = [{"type": "length", "base": b, "platform": c} for b, c in zip(RPR_BASE, RPR_PLATFORM)]
    for i, keys in changes.items():
        legs[int(i)] = {**legs[int(i)], **keys}
    return legs


RPR_LEGS = with_mechanism(RPR, legs_table("planar_pose", rpr_legs()))


def error(text: str) -> str:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(tomllib.loads(text))
    message = str(info.value)
    assert "\n" not in message
    return message


def assert_same(a, b, path="event"):
    """Equal strings and Nones, numbers and lists of numbers within 1e-12 (absolute, or relative above 1)."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), path
        for key in a:
            assert_same(a[key], b[key], f"{path}.{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), path
        for i, (u, v) in enumerate(zip(a, b)):
            assert_same(u, v, f"{path}[{i}]")
    elif isinstance(a, (int, float)) and not isinstance(a, bool):
        assert abs(a - b) <= 1e-12 * max(1.0, abs(a)), (path, a, b)
    else:
        assert a == b, (path, a, b)


# -- the same robot --------------------------------------------------------------------------------
def test_the_bundled_three_rpr_described_by_its_legs_runs_exactly_alike():
    """three_rpr.toml with its [mechanism] table written as three length legs: the same robot, so the same
    run: every event (kind, time, state, force verdict and its limit) and every array, torques included."""
    reference = load_scenario(bundled_scenario("three_rpr"))
    described = parse_scenario(tomllib.loads(RPR_LEGS), name="three_rpr")
    assert type(described.mechanism).__name__ == "DescribedPlanarPoseLength" and described.mechanism.kind == "legs"
    for leaf, expected in zip(jax.tree_util.tree_leaves(described.mechanism), jax.tree_util.tree_leaves(reference.mechanism)):
        npt.assert_array_equal(np.asarray(leaf), np.asarray(expected))
    for leaf, expected in zip(jax.tree_util.tree_leaves(described.dynamics), jax.tree_util.tree_leaves(reference.dynamics)):
        npt.assert_array_equal(np.asarray(leaf), np.asarray(expected))
    ours, theirs = run_scenario(described), run_scenario(reference)
    assert [e.kind.value for e in ours.events] == ["dk_masked"] and ours.events[0].torque_verdict == "torque_infeasible"
    assert_same([e.to_dict() for e in ours.events], [e.to_dict() for e in theirs.events])
    arrays, expected = ours.trajectory.arrays(), theirs.trajectory.arrays()
    assert arrays.keys() == expected.keys() and "tau" in arrays
    for name, array in arrays.items():
        npt.assert_allclose(array, expected[name], rtol=1e-12, atol=1e-12, err_msg=name)


def _leaves_equal(a, b):
    for leaf, expected in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        npt.assert_allclose(np.asarray(leaf), np.asarray(expected), rtol=0, atol=1e-15)


def test_descriptions_build_the_hand_written_robots():
    """Each built-in leg robot's defaults as a description: the same leg arrays, the same default dynamic
    parameters (the described robot's defaults are theirs), one class per (output, leg type)."""
    prr = ThreePRR.create()
    legs = prr.legs
    described = describe(
        "planar_pose",
        [SliderLeg(base=b, axis=u, platform=c, rod=m) for b, u, c, m in zip(legs.base, legs.axis, legs.plate, legs.rod)],
    )
    _leaves_equal(described, prr)
    _leaves_equal(described.dynamic_parameters(), prr.dynamic_parameters())
    base, axes, plate = tower_layout(0.2, 0.04)
    delta = describe("spatial_point", [SliderLeg(base=b, axis=u, platform=c, rod=0.25) for b, u, c in zip(base, axes, plate)])
    _leaves_equal(delta, LinearDelta.create())
    _leaves_equal(delta.dynamic_parameters(), LinearDelta.create().dynamic_parameters())
    gough = GoughStewart.create()
    stewart = describe("spatial_pose", [LengthLeg(base=b, platform=c) for b, c in zip(gough.legs.base, gough.legs.plate)])
    _leaves_equal(stewart, gough)
    _leaves_equal(stewart.dynamic_parameters(), gough.dynamic_parameters())
    rpr = describe("planar_pose", [LengthLeg(base=b, platform=c) for b, c in zip(RPR_BASE, RPR_PLATFORM)])
    _leaves_equal(rpr.dynamic_parameters(gravity=(0.0, -9.81)), ThreeRPR.create().dynamic_parameters(gravity=(0.0, -9.81)))
    assert type(rpr) is type(
        describe("planar_pose", [LengthLeg(base=b, platform=c) for b, c in zip(RPR_BASE, RPR_PLATFORM[::-1])])
    )
    assert (stewart.n, stewart.k, stewart.n_p, delta.n, delta.k, delta.n_p) == (6, 6, 30, 3, 3, 6)
    assert stewart.actuator_units == ("m",) * 6 and delta.effort_units == ("N",) * 3


# -- arm legs: the five-bar, the 3-RRR, the Delta and the HEXA -----------------------------------------
def arm_legs(robot) -> list[dict]:
    """A leg-built planar robot's legs as ``[[mechanism.leg]]`` tables of type arm, in its own numbers (a
    float's shortest repr reads back as the same float)."""
    legs = robot.legs
    values = (np.asarray(getattr(legs, key)).tolist() for key in ("base", "plate", "arm", "rod"))
    return [{"type": "arm", "base": b, "platform": c, "arm": l, "rod": m} for b, c, l, m in zip(*values)]


def with_dynamics(scenario: str, table: dict) -> str:
    """``scenario`` with its [dynamics] table, the last one, replaced by ``table``."""
    return scenario[: scenario.index("[dynamics]")] + "[dynamics]\n" + "".join(f"{k} = {value(v)}\n" for k, v in table.items())


ARM_SCENARIOS = {
    # the bundled five-bar demo's [dynamics] in the arm legs' keys; distribute_output = true is the
    # planar point's default, as the five-bar's
    "demo": ("planar_point", {"platform_mass": 1.0, "elbow_masses": [0.01, 0.01], "gravity": [0.0, 0.0]}),
    # fig8's: the lumped link masses at mid-length (link_mass_position = 0.5) are the default arm_com, rod_com
    "fig8": (
        "planar_pose",
        {"platform_mass": 10.0, "platform_inertia": 10.0, "arm_masses": [10.0] * 3, "rod_masses": [10.0] * 3},
    ),
}
REGULAR = 1e4  # cond(D_x f) below which the torques are compared to 1e-12 of their scale


@pytest.fixture(
    scope="module",
    # fig8: the 3-RRR's programs compile for about a minute
    params=["demo", pytest.param("fig8", marks=pytest.mark.slow)],
)
def arm_runs(request):
    """(name, bundled scenario, its robot file of arm legs, their runs)."""
    name = request.param
    output, dynamics = ARM_SCENARIOS[name]
    reference = load_scenario(bundled_scenario(name))
    table = legs_table(output, arm_legs(reference.mechanism))
    described = parse_scenario(
        tomllib.loads(with_dynamics(with_mechanism(bundled_scenario(name).read_text(), table), dynamics)), name=name
    )
    return name, reference, described, run_scenario(reference), run_scenario(described)


def test_bundled_arm_robots_described_by_their_legs_give_the_same_events_and_torques(arm_runs):
    """demo.toml (five-bar) and fig8.toml (3-RRR) with their [mechanism] tables written as arm legs and their
    [dynamics] in the arm legs' keys: the same dynamic parameters, events (kinds, sources, contacts, verdicts,
    times within 1e-12 s) and torques (1e-12 of their scale where cond(D_x f) < 1e4)."""
    name, reference, described, theirs, ours = arm_runs
    assert described.mechanism.kind == "legs" and described.mechanism.n == reference.mechanism.n
    assert np.array_equal(described.q0, reference.q0)  # the start's working modes read the same
    assert jax.tree.structure(described.dynamics) == jax.tree.structure(reference.dynamics)
    for leaf, expected in zip(jax.tree.leaves(described.dynamics), jax.tree.leaves(reference.dynamics)):
        npt.assert_allclose(np.asarray(leaf), np.asarray(expected), rtol=0, atol=1e-15)
    assert (ours.status, len(ours.q)) == (theirs.status, len(theirs.q))
    assert [(e.kind, e.source, e.contact, e.torque_verdict) for e in ours.events] == [
        (e.kind, e.source, e.contact, e.torque_verdict) for e in theirs.events
    ]
    assert ours.events, f"{name}: the bundled scenario meets a singularity"
    times = max(abs(a.t - b.t) for a, b in zip(ours.events, theirs.events))
    print(f"\n  {name}: {len(ours.events)} events, max |t difference| {times:.1e} s")
    assert times <= 1e-12
    regular = theirs["cond_dk"] < REGULAR
    assert regular.sum() > len(regular) // 2
    for key in ("tau", "w_a"):
        scale = np.abs(theirs[key][regular]).max()
        gap = float(np.abs(ours[key][regular] - theirs[key][regular]).max())
        print(f"  {name}: max |{key} difference| / scale where cond < {REGULAR:g}: {gap / scale:.1e} (scale {scale:.3g})")
        assert gap <= 1e-12 * scale, key


def test_arm_descriptions_build_the_leg_built_robots():
    """The five-bar, 3-RRR, Delta and HEXA as arm legs: the built-in robots' arrays (the Delta's and
    the HEXA's to round-off: their axes come normalised from u = w x t; the 3-RRR's platform revolutes zeroed at
    the reference pose, not at phi + beta_i - rod angle), and their default dynamic parameters."""
    five_bar = load_scenario(bundled_scenario("demo")).mechanism
    legs = [ArmLeg(**{k: v for k, v in leg.items() if k != "type"}) for leg in arm_legs(five_bar)]
    described = describe("planar_point", legs)
    _leaves_equal(described, five_bar)
    _leaves_equal(described.dynamic_parameters(), five_bar.dynamic_parameters())
    assert described.effort_units == ("N m",) * 2
    three_rrr = load_scenario(bundled_scenario("fig8")).mechanism
    described = describe("planar_pose", [ArmLeg(**{k: v for k, v in leg.items() if k != "type"}) for leg in arm_legs(three_rrr)])
    for key in ("base", "outward", "tangent", "frame", "plate", "arm", "rod"):
        npt.assert_array_equal(np.asarray(getattr(described.legs, key)), np.asarray(getattr(three_rrr.legs, key)))
    _leaves_equal(described.dynamic_parameters(), three_rrr.dynamic_parameters())
    for robot, output in ((Delta.create(), "spatial_point"), (Hexa.create(), "spatial_pose")):
        arrays = robot.legs
        axes = np.cross(np.asarray(arrays.outward), np.asarray(arrays.tangent))  # the frame [w, u, w x u], t = u x w
        described = describe(
            output,
            [
                ArmLeg(base=b, platform=c, arm=l, rod=m, axis=u)
                for b, c, l, m, u in zip(arrays.base, arrays.plate, arrays.arm, arrays.rod, axes)
            ],
        )
        # the default outward u x e_z is theirs; the HEXA's default reference pose (0.45 m below) too
        for leaf, expected in zip(jax.tree.leaves(described), jax.tree.leaves(robot), strict=True):
            npt.assert_allclose(np.asarray(leaf), np.asarray(expected), rtol=0, atol=1e-15)
        _leaves_equal(described.dynamic_parameters(), robot.dynamic_parameters())


@pytest.mark.parametrize("output", list(OUTPUTS))
@pytest.mark.parametrize("leg_type", ["length", "slider", "arm"])
def test_every_output_and_leg_type_closes_at_its_reference_pose(output, leg_type):
    """Legs spread about the base, a platform smaller than it: at the reference pose the closure holds with
    the inverse kinematics' legs, and every passive joint reads zero."""
    kind = OUTPUTS[output]
    n, dim = kind.n, kind.dim
    angles = 2.0 * np.pi * np.arange(n) / n + 0.3
    ring = np.column_stack([np.cos(angles), np.sin(angles), np.zeros(n)])[:, :dim]
    heights = np.zeros((n, dim))
    if dim == 3:
        heights[:, 2] = 0.1 * np.arange(n)  # not all in one plane: a general robot
    base, plate = ring + heights, 0.3 * np.roll(ring, 1, axis=0)
    tangent = np.roll(ring, -1, axis=0) - ring
    if leg_type == "length":
        legs = [LengthLeg(base=b, platform=c) for b, c in zip(base, plate)]
    elif leg_type == "slider":
        rods = 2.5 + 0.1 * np.arange(n)  # two sliders of a planar point share their line: not one constraint twice
        legs = [SliderLeg(base=b, axis=u, platform=c, rod=m) for b, u, c, m in zip(base, tangent, plate, rods)]
    else:
        # hinges along the ring's sides in space; in the plane the arms' zeros along them
        keys = [{"axis": u} if dim == 3 else {"outward": u} for u in tangent]
        legs = [ArmLeg(base=b, platform=c, arm=0.8, rod=1.5, **k) for b, c, k in zip(base, plate, keys)]
    robot = describe(output, legs)
    assert robot.kind == "legs" and robot.n == n and robot.n_p == n * (robot.k - 1)
    # The reference poses of the module docstring, written out: mean(A_i - c_i) for a point, the base centroid
    # with phi = 0 in the plane, 1 m above it with R = I in space.
    # An arm robot's spatial pose hangs the mean rod length below the base centroid.
    centre = np.mean(base, axis=0)
    if not kind.rotates:
        x_ref = np.mean(base - plate, axis=0)
    elif dim == 2:
        x_ref = np.array([*centre, 0.0])
    else:
        x_ref = np.concatenate([centre + [0.0, 0.0, -1.5 if leg_type == "arm" else 1.0], np.eye(3).ravel()])
    theta = robot.inverse_kinematics(jnp.asarray(x_ref), jnp.ones(n))
    npt.assert_allclose(np.asarray(robot.constraint(jnp.asarray(x_ref), theta)), 0.0, atol=1e-13)
    passive = np.asarray(robot.passive_joints(jnp.asarray(x_ref), theta)).reshape(n, robot.k - 1)
    # an arm's direction joint is seen from the arm, which turns with theta: only its platform joint is zero there
    zeroed = passive[:, kind.direction_dof :] if leg_type == "arm" else passive
    npt.assert_allclose(zeroed, 0.0, atol=1e-12)


def test_a_given_reference_pose_zeroes_the_joints_there():
    """reference_pose moves where the passive joints read zero (a spatial pose as [p, rotation vector])."""
    pose = [0.1, -0.05, 0.3]
    robot = describe("planar_pose", [LengthLeg(base=b, platform=c) for b, c in zip(RPR_BASE, RPR_PLATFORM)], reference_pose=pose)
    theta = robot.inverse_kinematics(jnp.asarray(pose), jnp.ones(3))
    npt.assert_allclose(np.asarray(robot.passive_joints(jnp.asarray(pose), theta)), 0.0, atol=1e-13)
    gough = GoughStewart.create()
    tilted = describe(
        "spatial_pose",
        [LengthLeg(base=b, platform=c) for b, c in zip(gough.legs.base, gough.legs.plate)],
        reference_pose=[0.0, 0.0, 1.2, 0.1, 0.0, 0.2],
    )
    x = pose_vector(jnp.asarray([0.0, 0.0, 1.2]), exp_so3(jnp.asarray([0.1, 0.0, 0.2])))
    theta = tilted.inverse_kinematics(x, jnp.ones(6))
    npt.assert_allclose(np.asarray(tilted.passive_joints(x, theta)), 0.0, atol=1e-12)


# -- bad descriptions --------------------------------------------------------------------------------
SLIDER = {"type": "slider", "base": [0.0, 0.0], "axis": [1.0, 0.0], "platform": [0.0, 0.0], "rod": 0.5}
PRR_LEGS = [
    {"type": "slider", "base": b, "axis": u, "platform": c, "rod": 0.5}
    for b, u, c in zip(
        RPR_BASE,
        [[1.0, 0.0], [-0.5, 0.8660254037844386], [-0.5, -0.8660254037844386]],
        [[0.0, -0.3], [0.26, 0.15], [-0.26, 0.15]],
    )
]


def prr(i: int, **keys) -> list[dict]:
    return [{**leg, **keys} if j == i else leg for j, leg in enumerate(PRR_LEGS)]


# A planar 3-RRR on the 3-RPR's points, and the default Delta, as arm legs
RRR_LEGS = [{"type": "arm", "base": b, "platform": c, "arm": 0.7, "rod": 0.7} for b, c in zip(RPR_BASE, RPR_PLATFORM)]
_DELTA = Delta.create().legs
DELTA_LEGS = [
    {"type": "arm", "base": b, "axis": u, "platform": c, "arm": l, "rod": m}
    for b, u, c, l, m in zip(
        *(
            np.asarray(v).tolist()
            for v in (_DELTA.base, np.cross(_DELTA.outward, _DELTA.tangent), _DELTA.plate, _DELTA.arm, _DELTA.rod)
        )
    )
]


def changed(legs: list[dict], i: int, **keys) -> list[dict]:
    """``legs`` with leg i's (0-based) keys set, or removed where the value is None."""
    out = [dict(leg) for leg in legs]
    out[i] = {k: v for k, v in {**out[i], **keys}.items() if v is not None}
    return out


BAD = [
    # the table
    (
        legs_table("planer_pose", rpr_legs()),
        "mechanism.output: unknown output 'planer_pose' (known: planar_point, planar_pose, spatial_point, spatial_pose)",
    ),
    ('[mechanism]\nkind = "legs"\n[[mechanism.leg]]\ntype = "length"\n\n', "mechanism.output: missing key"),
    ('[mechanism]\nkind = "legs"\noutput = "planar_pose"\n\n', "mechanism.leg: missing key"),
    (legs_table("planar_pose", rpr_legs(), m=0.5), "mechanism.m: unknown key (allowed: kind, leg, output, reference_pose)"),
    (
        '[mechanism]\nkind = "legs"\noutput = "planar_pose"\nleg = [1, 2, 3]\n\n',
        "mechanism.leg[1]: must be a table ([[mechanism.leg]], one per leg), got 1",
    ),
    (
        legs_table("planar_pose", rpr_legs()[:2]),
        "mechanism.leg: a planar_pose robot has 3 legs (one per degree of freedom of its output), got 2",
    ),
    (
        legs_table("spatial_pose", rpr_legs()),
        "mechanism.leg: a spatial_pose robot has 6 legs (one per degree of freedom of its output), got 3",
    ),
    (
        legs_table("planar_pose", rpr_legs(), reference_pose=[0.0, 0.0]),
        "mechanism.reference_pose: expected 3 finite numbers (coordinates) for a planar_pose robot, got [0.0, 0.0]",
    ),
    # the legs' types and keys
    (
        legs_table("planar_pose", rpr_legs(**{"1": {"type": "slider", "axis": [1.0, 0.0], "rod": 1.0}})),
        "mechanism.leg[2].type: 'slider', but leg[1] is 'length': all legs of one robot are of one type",
    ),
    (
        legs_table("planar_pose", [{k: v for k, v in leg.items() if k != "type"} for leg in rpr_legs()]),
        "mechanism.leg[1].type: missing key",
    ),
    (
        legs_table("planar_pose", rpr_legs(**{"0": {"axis": [1.0, 0.0]}})),
        "mechanism.leg[1].axis: unknown key (allowed: base, platform, stroke, type)",
    ),
    (
        legs_table("planar_pose", [{k: v for k, v in leg.items() if k != "rod"} for leg in PRR_LEGS]),
        "mechanism.leg[1].rod: missing key (a slider leg needs base, platform, axis, rod)",
    ),
    (legs_table("planar_pose", rpr_legs(**{"2": {"base": "A3"}})), "mechanism.leg[3].base: expected a list of numbers, got 'A3'"),
    # points of the wrong dimension, coincident attachments, a leg of zero length
    (
        legs_table("planar_pose", rpr_legs(**{"1": {"base": [0.87, -0.5, 0.0]}})),
        "mechanism.leg[2].base: expected 2 coordinates (x, y) for a planar_pose robot, got [0.87, -0.5, 0.0]",
    ),
    (
        legs_table("spatial_point", rpr_legs()),
        "mechanism.leg[1].base: expected 3 coordinates (x, y, z) for a spatial_point robot, got [-0.8660254037844386, -0.5]",
    ),
    (
        legs_table("planar_pose", rpr_legs(**{str(i): {"platform": [0.1, 0.0]} for i in range(3)})),
        "mechanism.leg.platform: all 3 points coincide, so every leg's line passes through one point",
    ),
    (
        legs_table("planar_pose", rpr_legs(**{"1": {"base": RPR_BASE[0], "platform": RPR_PLATFORM[0]}})),
        "mechanism.leg.platform: legs 1 and 2 join the same two points (one line twice)",
    ),
    (
        legs_table(
            "planar_pose", rpr_legs(**{"0": {"base": [0.0, 0.0], "platform": [0.0, 0.0]}}), reference_pose=[0.0, 0.0, 0.0]
        ),
        "mechanism.leg.platform: leg 1 has zero length at the reference pose x = [0.0, 0.0, 0.0]",
    ),
    (
        legs_table("planar_pose", rpr_legs(**{"0": {"stroke": [1.0, 0.5]}})),
        "mechanism.leg[1].stroke: expected [rho_min, rho_max] with 0 <= rho_min < rho_max [m], got [1.0, 0.5]",
    ),
    (
        legs_table("planar_point", [{"type": "length", "base": [0.0, 0.0], "platform": [0.0, 0.0]}] * 2),
        "mechanism.leg.platform: legs 1 and 2 have one centre A - c, so they constrain the point alike",
    ),
    # sliders whose position would not enter their closure, rods that cannot reach
    (
        legs_table("planar_pose", prr(1, axis=[0.0, 0.0])),
        "mechanism.leg[2].axis: a zero direction: the slider would not move, so its position would not enter the leg's closure",
    ),
    (
        legs_table("planar_pose", prr(2, rod=0.0)),
        "mechanism.leg[3].rod: must be positive [m], got 0.0 (without a rod the slider's position would not enter the closure to first order)",
    ),
    (legs_table("planar_pose", prr(0, rod=[0.5, 0.5])), "mechanism.leg[1].rod: expected one finite number [m], got [0.5, 0.5]"),
    (
        legs_table("planar_pose", prr(0, rod=0.1)),
        "mechanism.leg.rod: leg 1's rod (0.1 m) cannot reach the reference pose x = [0.0, 0.0, 0.0]: its platform point lies 0.2 m from the slider's axis",
    ),
    (legs_table("planar_pose", [SLIDER] * 3), "mechanism.leg.platform: all 3 points coincide, so no rod can turn the platform"),
    (
        legs_table("planar_pose", prr(0, stroke=[1.0, 0.5])),
        "mechanism.leg[1].stroke: expected [rho_min, rho_max] with rho_min < rho_max [m], got [1.0, 0.5]",
    ),
    (
        legs_table("planar_pose", prr(2, stroke=[0.5])),
        "mechanism.leg[3].stroke: expected [rho_min, rho_max] with rho_min < rho_max [m], got [0.5]",
    ),
    # arms whose angle would not enter their closure, hinges without a direction, rods that cannot reach
    (
        legs_table("planar_pose", changed(RRR_LEGS, 1, arm=0.0)),
        "mechanism.leg[2].arm: must be positive [m], got 0.0 (without an arm its angle would not move the rod, so it would not enter the leg's closure)",
    ),
    (
        legs_table("planar_pose", changed(RRR_LEGS, 0, rod=0.0)),
        "mechanism.leg[1].rod: must be positive [m], got 0.0 (without a rod the arm's angle would not enter the closure to first order)",
    ),
    (
        legs_table("spatial_point", changed(DELTA_LEGS, 2, axis=[0.0, 0.0, 0.0])),
        "mechanism.leg[3].axis: a zero direction: the arm would have no hinge axis to turn about",
    ),
    (
        legs_table("spatial_point", changed(DELTA_LEGS, 0, axis=None)),
        "mechanism.leg[1].axis: missing key (an arm leg of a spatial_point robot needs its hinge axis)",
    ),
    (
        legs_table("planar_pose", changed(RRR_LEGS, 0, axis=[0.0, 0.0, 1.0])),
        "mechanism.leg[1].axis: a planar arm turns about the plane's normal, so it takes no axis",
    ),
    (
        legs_table("spatial_point", changed(DELTA_LEGS, 0, outward=[0.0, 1.0, 1.0])),
        "mechanism.leg[1].outward: must be perpendicular to the hinge axis leg[1].axis (the arm turns across it), got 45 degrees from it",
    ),
    (
        legs_table("spatial_point", changed(DELTA_LEGS, 1, axis=[0.0, 0.0, 2.0])),
        "mechanism.leg[2].outward: missing key (the hinge axis leg[2].axis is vertical, so the default, the horizontal u x e_z, does not exist)",
    ),
    (
        legs_table("planar_pose", changed(RRR_LEGS, 2, outward=[0.0, 0.0])),
        "mechanism.leg[3].outward: a zero direction: the arm's angle would have no zero",
    ),
    (
        legs_table("planar_pose", changed(RRR_LEGS, 0, arm=None)),
        "mechanism.leg[1].arm: missing key (an arm leg needs base, platform, arm, rod)",
    ),
    (
        legs_table("planar_pose", changed(RRR_LEGS, 0, stroke=[0.0, 1.0])),
        "mechanism.leg[1].stroke: unknown key (allowed: arm, axis, base, outward, platform, rod, type)",
    ),
    (
        legs_table("planar_pose", changed(RRR_LEGS, 0, arm=0.1, rod=0.1)),
        "mechanism.leg.rod: leg 1's arm and rod (0.1 m, 0.1 m) cannot reach the reference pose x = [0.0, 0.0, 0.0]; reference_pose sets another",
    ),
    (
        legs_table("planar_pose", changed(RRR_LEGS, 1, base=RPR_BASE[0], platform=RPR_PLATFORM[0])),
        "mechanism.leg.base: legs 1 and 2 are the same arm, rod and platform point (one constraint twice)",
    ),
    (
        legs_table("planar_pose", [{**leg, "platform": [0.1, 0.0]} for leg in RRR_LEGS]),
        "mechanism.leg.platform: all 3 points coincide, so no rod can turn the platform",
    ),
]


@pytest.mark.parametrize(("table", "expected"), BAD, ids=[m.split(":")[0] + f"-{i}" for i, (_, m) in enumerate(BAD)])
def test_bad_descriptions_name_the_field(table, expected):
    assert error(with_mechanism(RPR, table)) == expected


def test_slider_strokes_bound_the_start():
    """three_prr.toml as slider legs: a stroke read from the file lands in the legs' arrays ([-inf, inf] where a
    leg gives none); one that holds neither branch at the start puts it out of reach."""
    scenario = bundled_scenario("three_prr").read_text()
    mech = load_scenario(bundled_scenario("three_prr")).mechanism
    legs = [
        {"type": "slider", "base": b, "axis": u, "platform": c, "rod": 0.5}
        for b, u, c in zip(*(np.asarray(v).tolist() for v in (mech.legs.base, mech.legs.axis, mech.legs.plate)))
    ]
    # at the start (phi = 0) every slider's branches lie at sqrt(3) / 2 -+ sqrt(0.5^2 - 0.2^2) = 0.408 and 1.324 m
    legs[0]["stroke"] = [0.2, 1.5]
    parsed = parse_scenario(tomllib.loads(with_mechanism(scenario, legs_table("planar_pose", legs))))
    npt.assert_array_equal(np.asarray(parsed.mechanism.legs.stroke), [[0.2, 1.5], [-np.inf, np.inf], [-np.inf, np.inf]])
    npt.assert_array_equal(parsed.q0, load_scenario(bundled_scenario("three_prr")).q0)
    legs[1]["stroke"] = [0.6, 1.3]
    message = error(with_mechanism(scenario, legs_table("planar_pose", legs)))
    assert message.startswith("start.s: output point x = [0.0, 0.0, 0.0] is out of reach of sub-chain 2"), message


def test_unknown_leg_types_list_the_known():
    message = error(with_mechanism(RPR, legs_table("planar_pose", rpr_legs(**{"1": {"type": "cable"}}))))
    assert message == f"mechanism.leg[2].type: unknown leg type 'cable' (known: {', '.join(LEG_TYPES)})"
    assert error(RPR.replace('kind = "three_rpr"', 'kind = "leg"')).startswith("mechanism.kind: unknown kind 'leg' (known: ")
    assert "legs" in error(RPR.replace('kind = "three_rpr"', 'kind = "leg"'))


def test_dynamics_of_a_described_robot_name_the_field():
    """[dynamics] takes the keys of the leg type's dynamic parameters; a point output no platform inertia."""
    point = describe(
        "planar_point", [LengthLeg(base=[0.0, 0.0], platform=[0.0, 0.0]), LengthLeg(base=[1.0, 0.0], platform=[0.0, 0.0])]
    )
    with pytest.raises(
        ScenarioError, match=r"^dynamics.platform_inertia: a planar_point platform only translates, so it takes none$"
    ):
        dynamics_from_table({"platform_inertia": 0.1}, point)
    params, _ = dynamics_from_table({"platform_mass": 1.5, "cylinder_masses": [0.5, 0.7]}, point)
    assert float(params.output.mass) == 1.5 and np.asarray(params.output.inertia).shape == ()
    npt.assert_allclose(np.asarray(params.chains.mass)[:, 0], [0.5, 0.7])
    slider = describe("planar_pose", [SliderLeg(**{k: v for k, v in leg.items() if k != "type"}) for leg in PRR_LEGS])
    with pytest.raises(ScenarioError, match=r"^dynamics.cylinder_masses: unknown key \(allowed: .*slider_masses"):
        dynamics_from_table({"cylinder_masses": 1.0}, slider)
    with pytest.raises(ScenarioError, match=r"^dynamics.slider_masses: expected 3 values"):
        dynamics_from_table({"slider_masses": [1.0, 2.0]}, slider)


# -- the command line --------------------------------------------------------------------------------
def run_scpm(*args):
    return subprocess.run([sys.executable, "-m", "scpm", *map(str, args)], capture_output=True, text=True, timeout=900)


def test_cli_reports_a_bad_robot_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(with_mechanism(RPR, legs_table("planar_pose", prr(1, axis=[0.0, 0.0]))))
    proc = run_scpm("simulate", bad, "--out", tmp_path / "out")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith("scpm: error: mechanism.leg[2].axis: a zero direction")
    assert not (tmp_path / "out").exists()


@pytest.mark.slow  # a process of its own: its programs load from the run's cache, or compile (6-25 s)
def test_cli_simulates_a_robot_file(tmp_path):
    good = tmp_path / "legs.toml"
    good.write_text(RPR_LEGS)
    out = tmp_path / "out"
    proc = run_scpm("simulate", good, "--out", out)
    assert proc.returncode == 0, proc.stderr
    events = json.loads((out / "events.json").read_text())
    assert [(e["kind"], e["torque_verdict"]) for e in events] == [("dk_masked", "torque_infeasible")]
    assert events[0]["units"]["effort"] == ["N"] * 3
