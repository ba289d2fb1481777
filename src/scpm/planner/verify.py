"""Independent checks of a planned motion with the closed-loop forward dynamics.

(a) ``forward_check``: the planned torques, fed into the forward dynamics in all joint
coordinates (``scpm.dynamics.forward``), give back the planned accelerations at every
state. (b) ``replay_check``: the forward dynamics integrated open loop with the planned
torque schedule, from a planned state before a crossing to one after it, stays on the
planned motion. ``verify_plan`` runs both at every planned crossing of a
:class:`~scpm.planner.results.PlanResult`.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from scpm._arrays import device_array, in_chunks
from scpm._cache import cached_jit
from scpm.dynamics.analysis import trajectory_dynamics
from scpm.dynamics.forward import closures, forward_dynamics_batch, replay
from scpm.dynamics.kinematics import chain_state
from scpm.planner.results import PlanResult
from scpm.sc.dense import DenseOutput


@cached_jit
def _joint_states(mech, path, law, q):
    """z, dz, ddz (N, n + n k) with the chart at each state's own pose (xi = 0), and the poses x (N, n)."""

    def one(q):
        st = chain_state(mech, path, law, q)
        zero = jnp.zeros(mech.n, dtype=q.dtype)
        return (
            st["x"],
            jnp.concatenate([zero, st["phi"].ravel()]),
            jnp.concatenate([st["dx"], st["dphi"].ravel()]),
            jnp.concatenate([st["ddx"], st["ddphi"].ravel()]),
        )

    return jax.vmap(one)(q)


def forward_check(mech, params, path, law, q, tau) -> dict[str, np.ndarray]:
    """Forward dynamics under the planned torques against the planned accelerations.

    Parameters
    ----------
    q : ndarray, shape (N, n+1)
        Planned states [s, theta_a].
    tau : ndarray, shape (N, n)
        Planned actuator efforts there [N m for a revolute actuator, N for a prismatic one].

    Returns
    -------
    dict of ndarray, shape (N,)
        ``error`` = max |z''_forward - z''_planned| / scale per state (relative, all
        coordinates: output, active and passive joints), where the scale is the larger of
        max |z''_planned| and max |z''_unforced|, the accelerations with no actuator
        effort (gravity and the velocity terms alone): at a slow, nearly static state the
        planned accelerations are next to zero while the efforts hold loads of the size
        of z''_unforced, whose round-off is what an error in z''_forward measures;
        ``constraint_rank_ratio`` = sigma_min / sigma_max of the constraint Jacobian.
    """
    x, z, dz, ddz = in_chunks(lambda part: _joint_states(mech, path, law, part), np.asarray(q, dtype=float))
    tau = np.asarray(tau, dtype=float)
    out = in_chunks(lambda *parts: forward_dynamics_batch(mech, params, *parts), x, z, dz, tau)
    unforced = in_chunks(lambda *parts: forward_dynamics_batch(mech, params, *parts), x, z, dz, np.zeros_like(tau))["ddz"]
    ddz_forward = out["ddz"]
    scale = np.maximum(np.maximum(np.max(np.abs(ddz), axis=1), np.max(np.abs(unforced), axis=1)), np.finfo(float).tiny)
    return {
        "error": np.max(np.abs(ddz_forward - ddz), axis=1) / scale,
        "constraint_rank_ratio": np.asarray(out["constraint_rank_ratio"]),
    }


def replay_check(mech, params, path, law, result, t_crossing: float, *, half_width: float = 0.05, step: float = 1e-4) -> dict:
    """Open-loop replay of the forward dynamics across a crossing with the planned torques.

    Starts from the planned state at t_crossing - half_width and integrates to
    t_crossing + half_width with RK4 (``step``), the torques of the planned law taken at
    every half step on the planned trajectory; no constraint stabilisation.

    Returns
    -------
    dict
        ``t`` (M,), ``deviation`` (M,) = max |phi_replay - phi_planned| over all joints
        (:func:`joint_deviation`: rad for the angles, m for the lengths),
        ``output_deviation`` (M,) [m, or path units], ``closure`` (M,) = max |Phi| of the
        replay. The replay runs in the mechanism's chart at the start pose x_ref and
        its output is ``mech.retract(x_ref, xi)``. ``output_deviation`` is
        |x_replay - x_planned| over the output coordinates where they are the chart's
        own (planar mechanisms, the Delta: x has n numbers, in path units: m, and rad
        for the 3-RRR's plate angle); for a pose [p, R] (the HEXA) it compares the
        platform positions p only [m].
    """
    n_steps = int(round(2 * half_width / step))
    start = max(result.t[0], t_crossing - half_width)
    times = start + 0.5 * step * np.arange(2 * n_steps + 1)
    dense = DenseOutput(mech, path, law, result.t, result.q, 1, 1e-12)
    q = dense.describe(times)["q"]
    tau = trajectory_dynamics(mech, params, path, law, q)["tau"]
    x, z, dz, _ = in_chunks(lambda part: _joint_states(mech, path, law, part), q)
    x_ref = x[0]
    zs, _ = replay(
        mech, params, device_array(x_ref), device_array(z[0]), device_array(dz[0]), device_array(tau), device_array(step)
    )
    zs = np.asarray(zs)
    planned = z[::2]
    x_replay, closure = in_chunks(lambda part: _replay_outputs(mech, x_ref, part), zs)
    return {
        "t": times[::2],
        "deviation": joint_deviation(mech, zs[:, mech.n :], planned[:, mech.n :]),
        "output_deviation": np.linalg.norm(output_coordinates(mech, x_replay) - output_coordinates(mech, x[::2]), axis=1),
        "closure": np.max(np.abs(closure), axis=1),
    }


def joint_deviation(mech, phi: np.ndarray, phi_reference: np.ndarray) -> np.ndarray:
    """max over the joints of |phi - phi_reference| per row, shape (M,).

    phi, phi_reference : (M, n k), the joint coordinates sub-chain by sub-chain (as
    ``z[n:]`` of the forward dynamics). Angles [rad] are compared modulo 2 pi, lengths
    [m] (``Mechanism.angular_joints``) as they are: the maximum mixes the two units.
    """
    gap = np.asarray(phi, dtype=float) - np.asarray(phi_reference, dtype=float)
    angular = np.asarray(mech.angular_joints, dtype=bool).ravel()
    return np.max(np.abs(np.where(angular, np.angle(np.exp(1j * gap)), gap)), axis=1)


@dataclasses.dataclass(frozen=True)
class CrossingCheck:
    """Both independent checks at one planned crossing, as plain floats.

    Attributes
    ----------
    t_crossing : float
        The planned crossing [s].
    forward_max_relative_error : float
        Largest ``error`` of :func:`forward_check` over the planned samples and the
        1e-4 s grid around this crossing (relative).
    constraint_rank_ratio_min : float
        Smallest sigma_min / sigma_max of the constraint Jacobian there.
    replay_max_joint_deviation, replay_max_output_deviation, replay_max_closure_residual : float
        Largest ``deviation`` [rad; m for a length joint], ``output_deviation`` and ``closure`` of
        :func:`replay_check` across the crossing.
    replay_window : (float, float)
        First and last time of the replay [s].
    """

    t_crossing: float
    forward_max_relative_error: float
    constraint_rank_ratio_min: float
    replay_max_joint_deviation: float
    replay_max_output_deviation: float
    replay_max_closure_residual: float
    replay_window: tuple[float, float]

    def to_dict(self) -> dict:
        """The fields by name, in JSON types."""
        return {**dataclasses.asdict(self), "replay_window": list(self.replay_window)}


def verify_plan(mech, params, path, result: PlanResult) -> list[CrossingCheck]:
    """Both independent checks of a feasible plan, one :class:`CrossingCheck` per planned crossing.

    The forward check runs at every planned sample and on the crossing's 1e-4 s grid
    (``result.fine``), the replay over +-0.05 s around the crossing.

    Parameters
    ----------
    mech, params, path
        The mechanism, dynamic parameters and output path the plan was made for.
    result : PlanResult
        A feasible plan (``result.planned`` and ``result.law`` set).
    """
    planned, law = result.planned, result.law
    if planned is None or law is None:
        raise ValueError(f"result: expected a feasible plan, got one that is not ({result.reason})")
    checks = []
    for fine in result.fine:
        states = np.concatenate([planned.q, fine["q_planned"]])
        torques = np.concatenate([planned["tau"], fine["tau_planned"]])
        forward = forward_check(mech, params, path, law, states, torques)
        replayed = replay_check(mech, params, path, law, planned, fine["crossing_planned"])
        checks.append(
            CrossingCheck(
                t_crossing=fine["crossing_planned"],
                forward_max_relative_error=float(forward["error"].max()),
                constraint_rank_ratio_min=float(forward["constraint_rank_ratio"].min()),
                replay_max_joint_deviation=float(replayed["deviation"].max()),
                replay_max_output_deviation=float(replayed["output_deviation"].max()),
                replay_max_closure_residual=float(replayed["closure"].max()),
                replay_window=(float(replayed["t"][0]), float(replayed["t"][-1])),
            )
        )
    return checks


def output_coordinates(mech, x: np.ndarray) -> np.ndarray:
    """The output coordinates (N, n) where the chart is Euclidean; a pose's position (N, 3)."""
    if x.shape[1] == mech.n:
        return x
    # a pose representation with more numbers than the chart (flat [p, R]): its origin
    return np.asarray(jax.jit(jax.vmap(lambda pose: mech.output_frame(pose)[0]))(device_array(x)))


@cached_jit
def _replay_outputs(mech, x_ref, z):
    """The replay's poses retract(x_ref, xi) (N, n) and its closures Phi (N, ...) at z (N, n + n k)."""
    x = jax.vmap(partial(mech.retract, x_ref))(z[:, : mech.n])
    return x, jax.vmap(partial(closures, mech, x_ref))(z)
