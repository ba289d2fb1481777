"""Summary rows of sweep runs: a group of runs of one structure as one compiled batch.

The runs of a group share their static structure (:class:`scpm.studies.batch.Structure`
and the pytree layout of their model objects). Their start states come from one
compiled, vmapped inverse-kinematics call, accepted by the rule of
:func:`scpm.sc.start.start_state`; the runs that start are simulated together by
:func:`scpm.studies.batch.simulate_chunk` and :func:`scpm.studies.batch.chunk_events`,
and each is reduced to one row of :data:`COLUMNS`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import jax
import numpy as np

from scpm._arrays import device_array
from scpm._cache import cached_jit
from scpm.dynamics.singular_limit import VERDICTS
from scpm.mechanisms import Mechanism
from scpm.mechanisms.inertia import DynamicParameters
from scpm.paths import Path
from scpm.sc.integrator import Status
from scpm.sc.start import StartStateError, inverse_kinematics_branches, start_angles
from scpm.sc.timelaw import TimeLaw
from scpm.studies.batch import KINDS, Structure, chunk_events, simulate_chunk

COLUMNS = (
    ["run", "status", "error", "n_samples", "t_end"]
    + [f"n_{kind}" for kind in KINDS]
    + [
        "n_events",
        "n_torque_consistent",
        "n_torque_infeasible",
        "n_torque_undetermined",
        "peak_tau",
        "t_peak_tau",
        "peak_tau_unit",
        "min_cond",
        "max_cond",
        "max_residual",
    ]
)
"""Summary columns after the parameter columns; ``status`` is ``completed``,
``stationary_point``, ``non_finite`` or ``error``; ``peak_tau`` = max |tau_i| over the
run (empty without dynamics) in the unit ``peak_tau_unit``: ``N m`` (revolute actuators),
``N`` (prismatic: forces), or both (``N m or N``) for a robot with both; cond = cond(D_x f)
over the samples."""


@dataclasses.dataclass(frozen=True)
class SweepRun:
    """One run of a sweep, set up: its model objects, its start and its step.

    Attributes
    ----------
    mechanism, path, law
        Model objects (pytrees).
    dynamics : DynamicParameters or None
        Masses and inertias; with them the run's torques and verdicts are computed.
    s : float
        Path parameter of the start.
    step : float
        RK4 step [s].
    structure : Structure
        What the run shares with the others of its compiled batch.
    theta_a : ndarray, shape (n,), optional
        Start coordinates [rad or m, per ``mechanism.actuator_units``], or instead
    working_mode : ndarray of +1/-1, shape (n,), optional
        the inverse-kinematics branch per sub-chain (see :func:`scpm.sc.start.start_state`).
    """

    mechanism: Mechanism
    path: Path
    law: TimeLaw
    dynamics: DynamicParameters | None
    s: float
    step: float
    structure: Structure
    theta_a: np.ndarray | None = None
    working_mode: np.ndarray | None = None


def empty_row(run: int) -> dict:
    """A row of :data:`COLUMNS` with every value empty but ``run``."""
    row: dict[str, Any] = {c: "" for c in COLUMNS}
    row["run"] = run
    return row


def error_row(run: int, message: str) -> dict:
    """The row of a run that could not be set up or started."""
    row = empty_row(run)
    row.update(status="error", error=message)
    return row


def _stack(trees: list):
    """Stack pytrees of identical structure leaf by leaf (NumPy), leading axis = run.

    Runs of a sweep share their model objects wherever their tables agree (the run set-up
    builds each once): one object for all is repeated, not stacked leaf by leaf.
    """
    if all(tree is trees[0] for tree in trees):
        return jax.tree_util.tree_map(lambda leaf: np.repeat(np.asarray(leaf)[None], len(trees), axis=0), trees[0])
    return jax.tree_util.tree_map(lambda *leaves: np.stack([np.asarray(v) for v in leaves]), *trees)


@cached_jit
def inverse_kinematics_of_runs(mechanism: Mechanism, path: Path, s):
    """:func:`scpm.sc.start.inverse_kinematics_branches` of B runs in one call.

    ``mechanism`` and ``path`` are stacked pytrees (leading axis = run), ``s`` has shape
    (B,); returns x, the reach margins and both IK branches, shape (B, n) each.
    """
    return jax.vmap(inverse_kinematics_branches)(mechanism, path, s)


def start_states(runs: list[SweepRun]) -> tuple[np.ndarray, list[StartStateError | None]]:
    """q0 = [s, theta_a] of every run, shape (B, n+1), as :func:`scpm.sc.start.start_state` gives it.

    Returns the start states and, per run, None or the :class:`StartStateError` that
    refuses its start (its row of q0 is then zero).
    """
    s = np.array([run.s for run in runs])
    branches = inverse_kinematics_of_runs(
        _stack([run.mechanism for run in runs]), _stack([run.path for run in runs]), device_array(s)
    )
    x, margin, branch_plus, branch_minus = (np.asarray(v) for v in branches)
    q0 = np.zeros((len(runs), branch_plus.shape[1] + 1))
    q0[:, 0] = s
    errors: list[StartStateError | None] = [None] * len(runs)
    # the runs of a sweep mostly share their start's rule (theta_a or working_mode): a group
    # that shares it is started at once, one by one only where one of them fails
    groups: dict[tuple, list[int]] = {}
    for i, run in enumerate(runs):
        rule = tuple(None if v is None else tuple(np.ravel(v).tolist()) for v in (run.theta_a, run.working_mode))
        groups.setdefault((rule, run.mechanism.actuator_units), []).append(i)

    def start(index, run):
        return start_angles(
            x[index],
            margin[index],
            branch_plus[index],
            branch_minus[index],
            s=run.s,
            theta_a=run.theta_a,
            working_mode=run.working_mode,
            units=run.mechanism.actuator_units,
        )

    for members in groups.values():
        try:
            q0[members, 1:] = start(members, runs[members[0]])
            continue
        except StartStateError:
            pass
        for i in members:
            try:
                q0[i, 1:] = start(i, runs[i])
            except StartStateError as exc:
                errors[i] = exc
                q0[i] = 0.0
    return q0, errors


def summary_rows(runs: list[SweepRun], q0: np.ndarray, run_ids: list[int], *, size: int) -> list[dict]:
    """Simulate runs of one structure from their start states ``q0`` (B, n+1) and summarise each.

    The batch is padded to ``size`` runs with copies of the last one, so that every
    group of a sweep compiles to the same shapes. Returns one row of :data:`COLUMNS`
    per run, in order, its ``run`` taken from ``run_ids``.
    """
    return summary_rows_later(runs, q0, run_ids, size=size)()


def summary_rows_later(runs: list[SweepRun], q0: np.ndarray, run_ids: list[int], *, size: int) -> Callable[[], list[dict]]:
    """:func:`summary_rows` in two steps: this call starts the batch's compiled simulation and
    returns at once (JAX dispatches it asynchronously); calling the result waits for it, then
    locates the events and computes the rows. The caller's Python work in between (another
    chunk's events) overlaps the simulation."""
    structure = runs[0].structure
    models, dynamics, step, pending = _simulate_padded(runs, q0, structure, size)

    def rows() -> list[dict]:
        out = {k: np.asarray(v)[: len(runs)] for k, v in pending.items() if k not in ("q", "measures")}
        # the samples stay on the device, where the events' programs screen them and read their windows
        events = chunk_events(models, pending["q"], pending["measures"], out["n_valid"], out["status"], step, structure, dynamics)
        kinds, verdicts = events.kind_counts(len(runs)), events.verdict_counts(len(runs))
        return [
            _summary_row(run, out, i, kinds[i], verdicts[i], step[i], structure.with_dynamics, runs[i].mechanism.effort_units)
            for i, run in enumerate(run_ids)
        ]

    return rows


def _simulate_padded(runs: list[SweepRun], q0: np.ndarray, structure: Structure, size: int):
    """:func:`simulate_chunk` of the runs padded to ``size``, dispatched: the models, dynamics and
    steps of the real runs only (leading axis = run), and the outputs of all ``size`` (device
    arrays, still being computed)."""
    count = len(runs)
    padded = runs + [runs[-1]] * (size - count)
    q0 = np.concatenate([q0, np.repeat(q0[-1:], size - count, axis=0)])
    models = tuple(_stack([getattr(run, name) for run in padded]) for name in ("mechanism", "path", "law"))
    dynamics = _stack([run.dynamics for run in padded]) if structure.with_dynamics else None
    step = np.array([run.step for run in padded])
    out = simulate_chunk(
        *models,
        dynamics,
        device_array(q0),
        device_array(step),
        n_steps=structure.n_steps,
        correction_iterations=structure.correction_iterations,
        stop_at_stationary=structure.stop_at_stationary,
        batching=structure.batching,
    )
    models = jax.tree_util.tree_map(lambda leaf: leaf[:count], models)
    dynamics = None if dynamics is None else jax.tree_util.tree_map(lambda leaf: leaf[:count], dynamics)
    return models, dynamics, step[:count], out


def _summary_row(
    run: int,
    out: dict,
    i: int,
    kinds: np.ndarray,
    verdicts: np.ndarray,
    step: float,
    with_dynamics: bool,
    effort_units: tuple[str, ...],
) -> dict:
    """Row of run ``i`` of the batch outputs ``out``, with its events' counts per kind (in
    ``KINDS`` order) and per torque verdict (in ``VERDICTS`` order)."""
    row = empty_row(run)
    status = Status(int(out["status"][i]))
    row.update(
        status=status.name.lower(),
        n_samples=int(out["n_valid"][i]),
        t_end=float((out["n_valid"][i] - 1) * step),
        min_cond=float(out["min_cond"][i]),
        max_cond=float(out["max_cond"][i]),
        max_residual=float(out["max_residual"][i]),
    )
    if status == Status.NON_FINITE:
        row["error"] = "the state became non-finite; the summary covers the finite samples"
    row.update({f"n_{kind}": int(count) for kind, count in zip(KINDS, kinds)})
    row["n_events"] = int(kinds.sum())
    if with_dynamics:
        row.update({f"n_{verdict.value}": int(count) for verdict, count in zip(VERDICTS, verdicts)})
        row.update(
            peak_tau=float(out["peak_tau"][i]),
            t_peak_tau=float(out["t_peak_tau"][i]),
            peak_tau_unit=" or ".join(dict.fromkeys(effort_units)),
        )
    return row


__all__ = [
    "COLUMNS",
    "SweepRun",
    "empty_row",
    "error_row",
    "inverse_kinematics_of_runs",
    "start_states",
    "summary_rows",
    "summary_rows_later",
]
