"""A Pinocchio model of a planar scpm mechanism, and its inverse dynamics at scpm's joint states.

An independent route to the actuator torques: the legs are open serial 2R chains in one
Pinocchio model (branches from the base, revolute joints about z), the closure enters
as Lagrange multipliers, and nothing of scpm's reduced equations (17)-(20) is used.
With d = M(q) q'' + c(q, q') + g(q) from Pinocchio's ``rnea`` for the open tree and C
the Jacobian of the closure (the legs' tips meeting their points on the output body),

    d = S tau + C^T lambda,

a square solve per state (S selects the actuated joints, the arms). The output body is
either

- its own body on prismatic x and y joints (and a revolute joint for a plate), with
  the closure tip_i = anchor_i (2 rows per leg): the physical mechanism; or
- distributed (five-bar only, the paper's eq. (16)): 1/n of the output mass at each
  rod's tip and the closure tip_0 = tip_i, i > 0. On the closure both give the same
  torque.

Bodies, gravity and geometry come from scpm's ``DynamicParameters`` and mechanism; body
offsets are in scpm's link frames (x axis along the link), which the builder checks
against Pinocchio's joint placements. Joint states (q, q', q'') come from scpm's
``chain_state``: the arm and rod angles of each leg, then the output pose.

Covers the five-bar and the 3-RRR. Pinocchio (PyPI package ``pin``) is not a dependency
of scpm; ``benchmarks/torques.py`` and ``tests/dynamics/test_pinocchio.py`` import this
module only where ``import pinocchio`` works.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pinocchio as pin

from scpm.dynamics.kinematics import chain_state
from scpm.mechanisms import FiveBar, Mechanism, ThreeRRR
from scpm.mechanisms.inertia import DynamicParameters

STATE_KEYS = ("x", "dx", "ddx", "phi", "dphi", "ddphi")
"""The arrays of scpm's ``chain_state``, in ``reduced_dynamics``' argument order."""

_FRAME = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
"""Frame Jacobians, velocities and accelerations of points, in world axes."""


@dataclasses.dataclass(frozen=True)
class PlanarModel:
    """A planar mechanism as a Pinocchio model with its closure.

    Attributes
    ----------
    model : pinocchio.Model
        Joints ordered leg by leg (arm, rod), then the output's (x, y[, phi]).
    tips : tuple of int
        Frame ids of the rods' tips (P_i, or the five-bar's output point), one per leg.
    anchors : tuple of int
        Frame ids of the legs' attachment points on the output body; empty when the
        output is distributed.
    base, plate : ndarray, shape (n, 2)
        Base joints A_i [m] and attachment points in the output frame [m] (zeros for a point output).
    l, m : ndarray, shape (n,)
        Arm and rod lengths [m].
    select : ndarray, shape (nv, n)
        The actuated joints' columns of the identity: d = select tau + C^T lambda.
    """

    model: pin.Model
    tips: tuple[int, ...]
    anchors: tuple[int, ...]
    base: np.ndarray
    plate: np.ndarray
    l: np.ndarray
    m: np.ndarray
    select: np.ndarray

    @property
    def n(self) -> int:
        return len(self.tips)

    @property
    def distributed(self) -> bool:
        return not self.anchors

    @property
    def output_dofs(self) -> int:
        """Output joints in the model: 0 (distributed), 2 (point) or 3 (plate)."""
        return self.model.nv - 2 * self.n


def _legs(mech: Mechanism) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """(base (n, 2), plate (n, 2), l (n,), m (n,), output coordinates) of a planar mechanism."""
    if isinstance(mech, FiveBar):
        base = np.asarray(mech.base_points())
        return base, np.zeros_like(base), np.asarray(mech.l), np.asarray(mech.m), 2
    if isinstance(mech, ThreeRRR):
        return np.asarray(mech.base), np.asarray(mech.plate), np.asarray(mech.l), np.asarray(mech.m), 3
    raise ValueError(f"the Pinocchio model covers the five-bar and the 3-RRR, not {mech.kind!r}")


def _planar_inertia(mass, offset, inertia) -> pin.Inertia:
    lever = np.array([float(offset[0]), float(offset[1]), 0.0])
    return pin.Inertia(float(mass), lever, np.diag([0.0, 0.0, float(inertia)]))


def build_model(mech: Mechanism, params: DynamicParameters, *, distributed: bool | None = None) -> PlanarModel:
    """The Pinocchio model of ``mech`` with the bodies of ``params``.

    Parameters
    ----------
    distributed : bool, optional
        Distribute the output body over the rods' tips (a point output only). Default:
        as ``params.distribute_output`` for the five-bar; the 3-RRR's plate is always
        a body of its own.
    """
    if not params.planar:
        raise ValueError("the Pinocchio model covers planar mechanisms")
    base, plate, l, m, dofs = _legs(mech)
    if distributed is None:
        distributed = params.distribute_output and dofs == 2
    if distributed and dofs != 2:
        raise ValueError("a distributed output needs a point output (the five-bar)")
    chains, output = params.chains, params.output
    mass, offset, inertia = (np.asarray(v) for v in (chains.mass, chains.offset, chains.inertia))
    out_mass, out_offset, out_inertia = (np.asarray(v) for v in (output.mass, output.offset, output.inertia))
    if dofs == 2 and (float(out_inertia) != 0.0 or np.any(out_offset != 0.0)):
        raise ValueError("a point output takes a point body (no inertia, no offset)")

    model = pin.Model()
    tips, rods = [], []
    for i in range(mech.n):
        arm = model.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([*base[i], 0.0])), f"arm{i + 1}")
        rod = model.addJoint(arm, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([l[i], 0.0, 0.0])), f"rod{i + 1}")
        for b, link in enumerate(chains.link):
            if mass[i, b] == 0.0 and inertia[i, b] == 0.0:
                continue
            if link > 1:
                raise ValueError("the Pinocchio model takes bodies on the arms and rods only")
            model.appendBodyToJoint(
                (arm, rod)[link], _planar_inertia(mass[i, b], offset[i, b], inertia[i, b]), pin.SE3.Identity()
            )
        tip = pin.SE3(np.eye(3), np.array([m[i], 0.0, 0.0]))
        if distributed:
            model.appendBodyToJoint(
                rod, pin.Inertia(float(out_mass) / mech.n, tip.translation, np.zeros((3, 3))), pin.SE3.Identity()
            )
        tips.append(model.addFrame(pin.Frame(f"tip{i + 1}", rod, tip, pin.FrameType.OP_FRAME)))
        rods.append(rod)

    anchors = []
    if not distributed:
        joint = model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "output_x")
        joint = model.addJoint(joint, pin.JointModelPY(), pin.SE3.Identity(), "output_y")
        if dofs == 3:
            joint = model.addJoint(joint, pin.JointModelRZ(), pin.SE3.Identity(), "output_phi")
        model.appendBodyToJoint(
            joint, _planar_inertia(out_mass, out_offset, out_inertia if dofs == 3 else 0.0), pin.SE3.Identity()
        )
        for i in range(mech.n):
            place = pin.SE3(np.eye(3), np.array([*plate[i], 0.0]))
            anchors.append(model.addFrame(pin.Frame(f"anchor{i + 1}", joint, place, pin.FrameType.OP_FRAME)))

    g = np.asarray(params.gravity)
    model.gravity = pin.Motion(np.array([g[0], g[1], 0.0]), np.zeros(3))
    select = np.zeros((model.nv, mech.n))
    select[2 * np.arange(mech.n), np.arange(mech.n)] = 1.0  # the arms
    planar = PlanarModel(model, tuple(tips), tuple(anchors), base, plate, l, m, select)
    _check_link_frames(mech, planar, rods)
    return planar


def _check_link_frames(mech: Mechanism, planar: PlanarModel, rods: list[int]) -> None:
    """scpm's arm and rod frames (the frames of the body offsets) are Pinocchio's joint frames."""
    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, planar.model.nq)
    data = planar.model.createData()
    pin.forwardKinematics(planar.model, data, q)
    for i, rod in enumerate(rods):
        origins, angles = (np.asarray(v) for v in mech.link_frames(i, np.array([q[2 * i], q[2 * i + 1], 0.0][: mech.k])))
        for joint, origin, angle in ((rod - 1, origins[0], angles[0]), (rod, origins[1], angles[1])):
            placement = data.oMi[joint]
            expected = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
            if not (
                np.allclose(placement.translation[:2], origin, atol=1e-12)
                and np.allclose(placement.rotation[:2, :2], expected, atol=1e-12)
            ):
                raise ValueError(f"leg {i + 1}: scpm's link frames differ from the Pinocchio model's joint frames")


# -- joint states ------------------------------------------------------------------------
_chain_states = jax.jit(jax.vmap(chain_state, in_axes=(None, None, None, 0)))
"""Compiled once per kind of mechanism, path and time law: they are arguments, not constants."""


def chain_states(mech: Mechanism, path, law, q: np.ndarray) -> dict[str, np.ndarray]:
    """scpm's ``chain_state`` at every row of q (N, n+1), as NumPy arrays (STATE_KEYS)."""
    states = _chain_states(mech, path, law, np.asarray(q))
    return {k: np.asarray(states[k]) for k in STATE_KEYS}


def joint_arrays(planar: PlanarModel, states: dict[str, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Pinocchio's (q, v, a), each (N, nv), from scpm's joint states (``chain_state`` arrays, batched).

    The arm and rod angles of each leg (the first two columns of phi), then the output
    pose (x, y[, phi]) unless the output is distributed; for a planar output the chart
    velocity is x'.
    """
    n_states = len(states["phi"])
    out = []
    for pos, joints in (("x", "phi"), ("dx", "dphi"), ("ddx", "ddphi")):
        legs = np.asarray(states[joints])[:, :, :2].reshape(n_states, -1)
        parts = [legs] if planar.distributed else [legs, np.asarray(states[pos])[:, : planar.output_dofs]]
        out.append(np.ascontiguousarray(np.concatenate(parts, axis=1)))
    return tuple(out)


# -- inverse dynamics --------------------------------------------------------------------
def closure_solve(planar: PlanarModel, d: np.ndarray, c: np.ndarray) -> np.ndarray:
    """tau (N, n) from d = S tau + C^T lambda; d (N, nv), C (N, rows, nv)."""
    lhs = np.concatenate([np.broadcast_to(planar.select, (len(d), *planar.select.shape)), np.swapaxes(c, 1, 2)], axis=2)
    return np.linalg.solve(lhs, d[..., None])[:, : planar.n, 0]


def _closure_pairs(planar: PlanarModel) -> list[tuple[int, int]]:
    """Frame pairs (a, b) with p_a = p_b on the closure."""
    if planar.distributed:
        return [(planar.tips[0], tip) for tip in planar.tips[1:]]
    return list(zip(planar.tips, planar.anchors))


def inverse_dynamics_loop(planar: PlanarModel, data, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """tau (N, n), per state from Python: rnea, the joint Jacobians, the frames' Jacobians; then the solves."""
    model, pairs = planar.model, _closure_pairs(planar)
    n_states = len(q)
    d = np.empty((n_states, model.nv))
    c = np.empty((n_states, 2 * len(pairs), model.nv))
    for j in range(n_states):
        d[j] = pin.rnea(model, data, q[j], v[j], a[j])
        pin.computeJointJacobians(model, data, q[j])
        for r, (f_a, f_b) in enumerate(pairs):
            c[j, 2 * r : 2 * r + 2] = (
                pin.getFrameJacobian(model, data, f_a, _FRAME)[:2] - pin.getFrameJacobian(model, data, f_b, _FRAME)[:2]
            )
    return closure_solve(planar, d, c)


def closure_jacobians(planar: PlanarModel, q: np.ndarray) -> np.ndarray:
    """C (N, rows, nv) in closed form: the tips' xy Jacobians and the anchors' on the output."""
    n_states, n = len(q), planar.n
    tip = np.zeros((n, n_states, 2, planar.model.nv))
    for i in range(n):
        t1, t12 = q[:, 2 * i], q[:, 2 * i] + q[:, 2 * i + 1]
        tip[i, :, 0, 2 * i] = -planar.l[i] * np.sin(t1) - planar.m[i] * np.sin(t12)
        tip[i, :, 1, 2 * i] = planar.l[i] * np.cos(t1) + planar.m[i] * np.cos(t12)
        tip[i, :, 0, 2 * i + 1] = -planar.m[i] * np.sin(t12)
        tip[i, :, 1, 2 * i + 1] = planar.m[i] * np.cos(t12)
    if planar.distributed:
        return np.concatenate([tip[0] - tip[i] for i in range(1, n)], axis=1)
    rows = []
    for i in range(n):
        anchor = np.zeros((n_states, 2, planar.model.nv))
        anchor[:, 0, 2 * n], anchor[:, 1, 2 * n + 1] = 1.0, 1.0
        if planar.output_dofs == 3:
            angle = q[:, 2 * n + 2]
            cos, sin = np.cos(angle), np.sin(angle)
            px, py = planar.plate[i]
            anchor[:, 0, 2 * n + 2] = -(sin * px + cos * py)
            anchor[:, 1, 2 * n + 2] = cos * px - sin * py
        rows.append(tip[i] - anchor)
    return np.concatenate(rows, axis=1)


def inverse_dynamics_batched(planar: PlanarModel, pool, qt, vt, at, d_out, q: np.ndarray) -> np.ndarray:
    """tau (N, n): ``rneaInParallel`` (one thread) on (nv, N) Fortran arrays, closed-form C, vectorized solves.

    ``d_out`` (nv, N), Fortran order, receives d; q (N, nv) is qt's transpose.
    """
    pin.rneaInParallel(1, pool, qt, vt, at, d_out)
    return closure_solve(planar, d_out.T, closure_jacobians(planar, q))


def closure_residuals(planar: PlanarModel, data, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Largest |p_a - p_b|, |p_a' - p_b'|, |p_a'' - p_b''| over the closure's frame pairs, per state, (N, 3).

    Pinocchio's forward kinematics of the joint states: scpm's joint states lie on the
    closure to position, velocity and acceleration.
    """
    model, pairs = planar.model, _closure_pairs(planar)
    out = np.zeros((len(q), 3))
    for j in range(len(q)):
        pin.forwardKinematics(model, data, q[j], v[j], a[j])
        pin.updateFramePlacements(model, data)
        for f_a, f_b in pairs:
            gaps = (
                data.oMf[f_a].translation - data.oMf[f_b].translation,
                pin.getFrameVelocity(model, data, f_a, _FRAME).linear - pin.getFrameVelocity(model, data, f_b, _FRAME).linear,
                pin.getFrameClassicalAcceleration(model, data, f_a, _FRAME).linear
                - pin.getFrameClassicalAcceleration(model, data, f_b, _FRAME).linear,
            )
            out[j] = np.maximum(out[j], [np.max(np.abs(gap)) for gap in gaps])
    return out


def torques(
    mech: Mechanism, params: DynamicParameters, states: dict[str, np.ndarray], *, distributed: bool | None = None
) -> np.ndarray:
    """Pinocchio's actuator torques (N, n) at scpm's joint states (batched ``chain_state`` arrays)."""
    planar = build_model(mech, params, distributed=distributed)
    return inverse_dynamics_loop(planar, planar.model.createData(), *joint_arrays(planar, states))


def relative_error(tau: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """|tau - ref| / |ref| per state (norms over the actuators), shape (N,)."""
    return np.linalg.norm(tau - ref, axis=1) / np.maximum(np.linalg.norm(ref, axis=1), np.finfo(float).tiny)
