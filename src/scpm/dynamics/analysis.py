"""Torques along an SC trajectory, and a torque verdict at every DK singularity.

``trajectory_dynamics`` evaluates the reduced solution (17)-(20) at every sample, with
joint velocities and accelerations either exact (automatic differentiation of the SC
flow, the default) or, as in the paper's section 5, by numerical differentiation of the
sampled positions.

``torque_verdicts`` decides, for each DK event, whether the motion through it needs
finite torque, from the exact limit of (19)-(20) at the singular instant
(:mod:`scpm.dynamics.singular_limit`): the orders of the zeros of det D_x f and of the
numerator D_theta f adj(D_x f)^T (d_x - h) along the flow.
"""

from __future__ import annotations

import dataclasses
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

from scpm._arrays import CHUNKS, chunk_layout, device_array
from scpm._cache import cached_jit
from scpm.dynamics.kinematics import _state_and_blocks, chain_state, joint_coordinates, numerical_chain_state
from scpm.dynamics.reduced import _reduced_from_blocks, mechanical_energy, reduced_dynamics
from scpm.dynamics.singular_limit import (
    PROJECTIONS,
    SingularLimit,
    TorqueVerdict,
    expansion_offsets,
    singular_limits,
    time_radius,
)
from scpm.mechanisms.base import Mechanism, trig_once
from scpm.mechanisms.inertia import DynamicParameters
from scpm.paths import Path
from scpm.sc.dense import steps_from
from scpm.sc.integrator import SimulationResult, velocity
from scpm.sc.timelaw import TimeLaw
from scpm.sc.trajectory import Trajectory


@dataclasses.dataclass(frozen=True)
class EventDynamics:
    """The torque at one DK event: (20)'s consistency there and the limit through it.

    Attributes
    ----------
    consistency_residual : float
        t^T (d_x - h) at the event, with t the unit kernel of D_x f [N m-like units of
        the output's generalized force].
    kernel : ndarray, shape (n,)
        t, unit, D_x f t = 0 (in the output chart).
    cond_dk : float
        cond(D_x f) at the event.
    limit : SingularLimit
        The verdict and the law |tau| ~ C |t - t*|^-k (:mod:`scpm.dynamics.singular_limit`).
    """

    consistency_residual: float
    kernel: np.ndarray
    cond_dk: float
    limit: SingularLimit

    @property
    def verdict(self) -> TorqueVerdict:
        return self.limit.verdict

    def to_dict(self) -> dict:
        """Plain JSON types: ``consistency_residual``, ``kernel``, ``cond_dk`` and the limit's fields."""
        return {
            "consistency_residual": self.consistency_residual,
            "kernel": self.kernel.tolist(),
            "cond_dk": self.cond_dk,
            **self.limit.to_dict(),
        }


def inverse_dynamics(mech: Mechanism, params: DynamicParameters, path: Path, law: TimeLaw, q):
    """Torques and multipliers at one SC state q, shape (n+1,), with exact derivatives.

    Returns the dict of :func:`scpm.dynamics.reduced.reduced_dynamics` plus
    ``dtheta_p`` and ``ddtheta_p`` (n_p,) [rad/s, rad/s^2].
    """
    return _inverse_dynamics(mech, params, path, law, q, per_state=False)


def _inverse_dynamics(mech, params, path, law, q, *, per_state: bool) -> dict:
    """:func:`inverse_dynamics`; ``per_state`` as in :func:`scpm.dynamics.reduced._reduced_from_blocks`."""
    # The closure blocks of (12) serve (17)-(20) too: one Jacobian per sub-chain and state.
    state, blocks = _state_and_blocks(mech, path, law, q)
    states = (state[k] for k in ("x", "dx", "ddx", "phi", "dphi", "ddphi"))
    out = _reduced_from_blocks(mech, params, blocks, *states, per_state=per_state)
    out["dtheta_p"] = state["dphi"][:, 1:].ravel()
    out["ddtheta_p"] = state["ddphi"][:, 1:].ravel()
    return out


def _torque_loop(mech, params, path, law, q, used):
    # One state per iteration of a natively compiled loop: its intermediates stay in
    # registers and cache, where vmap would stream (chunk,)-sized arrays through memory
    # between thousands of small kernels (about 1.3-1.5x slower per state). Its many
    # derivative passes over the same joint angles read each (cos, sin) pair, which XLA
    # would recompute in every fused kernel that reads it (trig_once); and each state's
    # Jacobi sweeps stop once converged (per_state).
    #
    # The mechanism rides in the loop's carry behind an optimization barrier, so that XLA
    # cannot hoist its per-sub-chain reads (leg_arrays' gathers) out of the loop: hoisted,
    # each read becomes a loop operand of its own, the angles built on them (frame + theta)
    # look distinct, and the same (cos, sin) pairs are evaluated once per read (the
    # five-bar: 14 pairs a state, of 3 distinct angles). In the loop the reads are common
    # subexpressions again, and a handful of gathers costs less than the trigonometry.
    #
    # Rows from ``used`` on (a chunk's padding) are skipped: zeros, not torques. A verdict's
    # few states then cost what they are, not a whole chunk. The skipped branch needs the
    # output's shapes, which eval_shape takes from the same jitted function as the loop
    # (one trace serves both).
    with trig_once():
        one = jax.jit(lambda carried, u: _inverse_dynamics(carried, params, path, law, u, per_state=True))
        blank = jax.tree_util.tree_map(lambda a: jnp.zeros(a.shape, a.dtype), jax.eval_shape(one, mech, q[0]))

        def body(carried, row):
            carried = jax.lax.optimization_barrier(carried)
            u, i = row
            return carried, jax.lax.cond(i < used, lambda: one(carried, u), lambda: blank)

        return jax.lax.scan(body, mech, (q, jnp.arange(q.shape[0])))[1]


_torque_loop_program = cached_jit(_torque_loop, quick_when_short=True)


def inverse_dynamics_batch(mech: Mechanism, params: DynamicParameters, path: Path, law: TimeLaw, q) -> dict:
    """:func:`inverse_dynamics` at every state of q, shape (N, n+1), in one compiled call.

    One program per N: :func:`trajectory_dynamics` calls it in chunks of a few fixed
    sizes. Returns device arrays, leading axis N.
    """
    return _torque_loop_program(mech, params, path, law, q, np.asarray(len(q), np.int32))


@jax.jit
def _positions(mech, path, q):
    x = jax.vmap(path.point)(q[:, 0])
    return x, jax.vmap(partial(joint_coordinates, mech))(x, q[:, 1:])


@jax.jit
def _from_states(mech, params, x, dx, ddx, phi, dphi, ddphi):
    out = jax.vmap(partial(reduced_dynamics, mech, params))(x, dx, ddx, phi, dphi, ddphi)
    out["dtheta_p"] = dphi[:, :, 1:].reshape(dphi.shape[0], -1)
    out["ddtheta_p"] = ddphi[:, :, 1:].reshape(ddphi.shape[0], -1)
    return out


def energy_balance(mech: Mechanism, params: DynamicParameters, path: Path, law: TimeLaw, q) -> tuple:
    """(d/dt (T + V), sum_i tau_i theta_ai') at one SC state q [W].

    The rate of the mechanical energy by automatic differentiation along the flow, and
    the actuators' power from the torques of (17)-(20): equal wherever both are right.
    """

    def energy(u):
        state = chain_state(mech, path, law, u)
        return mechanical_energy(mech, params, state["x"], state["dx"], state["phi"], state["dphi"])

    _, rate = jax.jvp(energy, (q,), (velocity(mech, path, law, q),))
    state = chain_state(mech, path, law, q)
    tau = reduced_dynamics(mech, params, **{k: state[k] for k in ("x", "dx", "ddx", "phi", "dphi", "ddphi")})["tau"]
    return rate, jnp.dot(tau, state["dphi"][:, 0])


def trajectory_dynamics(
    mech: Mechanism,
    params: DynamicParameters,
    path: Path,
    law: TimeLaw,
    q: np.ndarray,
    *,
    derivatives: str = "exact",
    t: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Torques at every sample of a trajectory.

    Parameters
    ----------
    q : ndarray, shape (N, n+1)
        Samples of [s, theta_a].
    derivatives : {"exact", "numerical"}
        "exact": velocities and accelerations of the SC flow by automatic
        differentiation. "numerical": the paper's procedure, central differences of
        the sampled positions (needs ``t``).
    t : ndarray, shape (N,), optional
        Sample times [s], for "numerical".

    Returns
    -------
    dict of ndarray, time-major
        ``tau``, ``w_a`` (N, n), ``cond_dk`` (N,), ``ill_conditioned`` (N,) bool,
        ``consistency`` (N,), ``kernel`` (N, n), ``dtheta_p``, ``ddtheta_p`` (N, n_p), and
        the other outputs of :func:`scpm.dynamics.reduced.reduced_dynamics`.
    """
    if derivatives == "exact":
        return _exact_in_chunks(mech, params, path, law, np.asarray(q))
    elif derivatives == "numerical":
        if t is None or len(t) < 3:
            raise ValueError("derivatives: 'numerical' needs at least 3 samples with their times")
        x, phi = (np.asarray(v) for v in _positions(mech, path, device_array(q)))
        state = numerical_chain_state(
            np.asarray(t), x, phi, chart_velocity=jax.vmap(mech.chart_velocity), angular=mech.angular_joints
        )
        out = _from_states(mech, params, *(device_array(state[k]) for k in ("x", "dx", "ddx", "phi", "dphi", "ddphi")))
    else:
        raise ValueError(f"derivatives: unknown method {derivatives!r} (known: exact, numerical)")
    return {k: np.asarray(v) for k, v in out.items()}


def _exact_in_chunks(mech, params, path, law, q: np.ndarray) -> dict[str, np.ndarray]:
    """:func:`inverse_dynamics_batch` over the chunks of ``chunk_layout(len(q))``, as NumPy arrays of leading size N.

    Each chunk's rows are copied into the result while the next chunk computes, and its
    device buffers are freed before the one after next is allocated, so the chunks reuse
    the same memory. The result's arrays are views into one allocation, which for long
    trajectories is large enough for NumPy to map in huge pages: fresh memory is mapped
    page by page on first touch, and an array of its own per output (16 of them) plus
    every chunk's buffers held until one final concatenation would take a page fault
    per 4 KiB of output on every call, a system-time cost comparable to the torques'
    arithmetic at 1e5 states.
    """
    size = len(q)
    layout = chunk_layout(size)
    if not layout:
        raise ValueError("trajectory_dynamics: no rows")

    def launch(start, chunk):
        used = min(chunk, size - start)
        part = q[start : start + used]
        if used < chunk:
            part = np.concatenate([part, np.repeat(part[-1:], chunk - used, axis=0)])
        return _torque_loop_program(mech, params, path, law, part, np.asarray(used, np.int32)), start, used

    out: dict[str, np.ndarray] = {}
    pending = launch(*layout[0])
    for following in [*layout[1:], None]:
        done, start, used = pending
        pending = None if following is None else launch(*following)  # dispatched: runs while this one is copied
        if not out:
            out = _one_allocation({k: ((size, *v.shape[1:]), v.dtype) for k, v in done.items()})
        for k, v in done.items():
            out[k][start : start + used] = np.asarray(v)[:used]
        del done
    return out


def _one_allocation(shapes: dict) -> dict[str, np.ndarray]:
    """Uninitialized arrays of the given {key: (shape, dtype)}, views into one buffer, each 64-byte aligned."""
    nbytes = {k: int(np.prod(shape)) * np.dtype(dtype).itemsize for k, (shape, dtype) in shapes.items()}
    ends = np.cumsum([-(-b // 64) * 64 for b in nbytes.values()])
    buffer = np.empty(int(ends[-1]) if len(ends) else 0, dtype=np.uint8)
    out = {}
    for (k, (shape, dtype)), end, b in zip(shapes.items(), ends, nbytes.values()):
        start = int(end) - (-(-b // 64) * 64)
        out[k] = buffer[start : start + b].view(dtype).reshape(shape)
    return out


def precompile_dynamics(mech: Mechanism, params: DynamicParameters, path: Path, law: TimeLaw) -> None:
    """Start compiling the programs of :func:`trajectory_dynamics` (its smaller chunk) and
    of :func:`torque_verdicts` in the background, to overlap the simulation that comes
    first (with the program cache enabled; see ``scpm._cache.cached_jit``)."""
    size = mech.n + 1
    _torque_loop_program.precompile(mech, params, path, law, np.zeros((CHUNKS[-1], size)), np.asarray(0, np.int32))


def _offsets(mech, path, at_event, dq, dtheta_p) -> np.ndarray:
    """The expansion offsets [s] of each event state (m, n+1), shape (m, len(RADII), NODES),
    from its joint rates: those of the SC flow ``dq`` (m, n+1) and the passive ones
    ``dtheta_p`` (m, n_p)."""
    m, n, k = len(at_event), mech.n, mech.k
    rates = np.concatenate([dq[:, 1:, None], np.asarray(dtheta_p).reshape(m, n, k - 1)], axis=2)
    angular = mech.angular_joints
    phi = np.zeros((m, n, k))
    phi[:, :, 0] = at_event[:, 1:]
    if not angular[:, 1:].all():  # passive lengths: the joint coordinates themselves
        phi = np.asarray(_positions(mech, path, device_array(at_event))[1]).reshape(m, n, k)
    return np.stack([expansion_offsets(time_radius(r, p, angular, np), np) for r, p in zip(rates, phi)])


def torque_verdicts(
    mech: Mechanism, params: DynamicParameters, path: Path, law: TimeLaw, result: SimulationResult
) -> list[EventDynamics | None]:
    """For each event of ``result``: its :class:`EventDynamics` if it is a DK singularity, else None.

    The verdict depends on the event's state only, not on the samples.
    """
    dk = [i for i, e in enumerate(result.events) if e.source.is_dk]
    verdicts: list[EventDynamics | None] = [None] * len(result.events)
    if not dk:
        return verdicts
    at_event = np.array([result.events[i].q for i in dk])
    # The expansion's states come from the dense output's program (no program of their own):
    # the flow's rates at the events (a zero step, no projection: velocity(q) exactly), then
    # one RK4 step by each offset and PROJECTIONS projections.
    out = trajectory_dynamics(mech, params, path, law, at_event)
    dq = steps_from(mech, path, law, at_event, np.zeros(len(dk)), 0)["dq"]
    offsets = _offsets(mech, path, at_event, dq, out["dtheta_p"])
    per_event = offsets[0].size
    nodes = steps_from(mech, path, law, np.repeat(at_event, per_event, axis=0), offsets.reshape(-1), PROJECTIONS)
    terms = trajectory_dynamics(mech, params, path, law, nodes["q"])
    expansion = {k: terms[k].reshape(len(dk), -1, *terms[k].shape[1:]) for k in ("d_x_f", "rhs", "d_theta_f")}
    limits = singular_limits(
        np.array([result.events[i].t for i in dk]), offsets, expansion["d_x_f"], expansion["rhs"], expansion["d_theta_f"]
    )
    for j, (i, limit) in enumerate(zip(dk, limits)):
        verdicts[i] = EventDynamics(
            consistency_residual=float(out["consistency"][j]),
            kernel=np.array(out["kernel"][j]),  # a copy: a view would keep all of out alive
            cond_dk=float(out["cond_dk"][j]),
            limit=limit,
        )
    return verdicts


def with_dynamics(
    result: SimulationResult,
    mech: Mechanism,
    params: DynamicParameters,
    path: Path,
    law: TimeLaw,
    *,
    derivatives: str = "exact",
) -> SimulationResult:
    """A copy of ``result`` with torques in its arrays and torque verdicts on its DK events."""
    out = trajectory_dynamics(mech, params, path, law, result.q, derivatives=derivatives, t=result.t)
    trajectory = dataclasses.replace(result.trajectory, **{name: np.asarray(out[name]) for name in Trajectory.DYNAMICS})
    verdicts = torque_verdicts(mech, params, path, law, result)
    events = [e if v is None else dataclasses.replace(e, dynamics=v) for e, v in zip(result.events, verdicts)]
    return dataclasses.replace(result, trajectory=trajectory, events=events)
