"""The scenario object and its runners.

:func:`run_scenario` returns a run with all its samples; :func:`stream_scenario` hands
them, torques included, to a consumer block by block (the ``simulate`` command writes
them to its files that way), so that a long run does not hold them all at once.
"""

from __future__ import annotations

import dataclasses
from typing import cast

import numpy as np

from scpm._cache import short_work
from scpm.dynamics.analysis import precompile_dynamics, torque_verdicts, trajectory_dynamics, with_dynamics
from scpm.errors import ScpmError
from scpm.mechanisms import Mechanism
from scpm.mechanisms.inertia import DynamicParameters
from scpm.paths import Path
from scpm.planner import Limits, PlanOptions, PlanResult, plan_time_law
from scpm.sc.events import EventOptions
from scpm.sc.integrator import SimulationResult
from scpm.sc.simulate import (
    BLOCK,
    SampleConsumer,
    StreamedRun,
    automatic_step,
    precompile_simulation,
    simulate,
    simulate_streamed,
)
from scpm.sc.timelaw import TimeLaw
from scpm.sc.trajectory import Trajectory


class ScenarioError(ScpmError, ValueError):
    """Invalid scenario; the message names the field first (``section.key: reason``)."""


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A validated scenario, ready to simulate.

    Attributes
    ----------
    mechanism, path, law
        Model objects (pytrees).
    q0 : ndarray, shape (n+1,)
        Start [s, theta_a] on the closure (see :func:`scpm.sc.start.start_state`).
    duration : float
        Time window [s].
    step : float or "auto"
        RK4 step [s]; "auto": the largest that meets the error tolerance
        (:func:`resolve_step`, :func:`scpm.sc.simulate.automatic_step`).
    correction_iterations : int
        Closure projections per step (0: open loop).
    stop_at_stationary : bool
    event_options : EventOptions
    name : str
        File stem, used in titles.
    dynamics : DynamicParameters, optional
        Masses and inertias; with them a run computes torques and their verdicts.
    derivatives : str
        ``"exact"`` or ``"numerical"`` (see :func:`scpm.dynamics.analysis.trajectory_dynamics`).
    torque_limits : ndarray, shape (n,), optional
        Actuator effort limits (``[limits] effort``), for the planner, each in its
        actuator's unit (``mechanism.effort_units``): N m for a revolute actuator, N for a
        prismatic one.
    joint_speed_limits : ndarray, shape (n,), optional
        Active-joint speed limits [rad/s; m/s for a prismatic actuator], for the planner.
    plan : dict, optional
        Keyword arguments of :class:`scpm.planner.PlanOptions`.
    """

    mechanism: Mechanism
    path: Path
    law: TimeLaw
    q0: np.ndarray
    duration: float
    step: float | str
    correction_iterations: int
    stop_at_stationary: bool
    event_options: EventOptions
    name: str = "scenario"
    dynamics: DynamicParameters | None = None
    derivatives: str = "exact"
    torque_limits: np.ndarray | None = None
    joint_speed_limits: np.ndarray | None = None
    plan: dict | None = None


def resolve_step(scenario: Scenario) -> Scenario:
    """The scenario with ``step = "auto"`` replaced by the step it chooses (trial runs without
    dynamics); unchanged with a step in seconds."""
    if scenario.step != "auto":
        return scenario
    step = automatic_step(
        scenario.mechanism,
        scenario.path,
        scenario.law,
        scenario.q0,
        duration=scenario.duration,
        correction_iterations=scenario.correction_iterations,
        stop_at_stationary=scenario.stop_at_stationary,
        event_options=scenario.event_options,
    )
    return dataclasses.replace(scenario, step=step)


SHORT_RUN = 2048
"""Steps up to which a run's per-sample programs (integration, samples, torques) compile
without LLVM's optimisations (``scpm._cache.short_work``): a first run of 350 HEXA steps
then compiles in about 3 s less, and a warm one computes its samples in a few tens of
milliseconds more. Longer runs, whose samples outweigh compilation, keep the optimised
programs."""


def _short(scenario: Scenario):
    """The program tier of a scenario whose step is resolved: short_work for short runs."""
    return short_work(scenario.duration / float(scenario.step) <= SHORT_RUN)


def run_scenario(scenario: Scenario, *, stop_at_stationary: bool | None = None) -> SimulationResult:
    """Simulate a scenario, with torques if it has dynamics; ``stop_at_stationary`` overrides the scenario's."""
    scenario = resolve_step(scenario)
    with _short(scenario):
        _precompile_dynamics(scenario)
        result = simulate(scenario.mechanism, scenario.path, scenario.law, scenario.q0, **_options(scenario, stop_at_stationary))
        if scenario.dynamics is None:
            return result
        return with_dynamics(
            result,
            scenario.mechanism,
            scenario.dynamics,
            scenario.path,
            scenario.law,
            derivatives=scenario.derivatives,
        )


def stream_scenario(scenario: Scenario, consume: SampleConsumer, *, stop_at_stationary: bool | None = None) -> StreamedRun:
    """:func:`run_scenario`, the samples' arrays (torques included) handed to ``consume``
    block by block (:func:`scpm.sc.simulate.simulate_streamed`) instead of kept.

    The numbers are :func:`run_scenario`'s, bit for bit. With ``derivatives =
    "numerical"`` a sample's torque needs its neighbours' positions, so that run is
    computed whole (as :func:`run_scenario`), then handed over in blocks.
    """
    scenario = resolve_step(scenario)
    with _short(scenario):
        return _stream(scenario, consume, stop_at_stationary)


def _stream(scenario: Scenario, consume: SampleConsumer, stop_at_stationary: bool | None) -> StreamedRun:
    """:func:`stream_scenario` of a scenario whose step is resolved."""
    params = scenario.dynamics
    if params is not None and scenario.derivatives != "exact":
        return _replayed(run_scenario(scenario, stop_at_stationary=stop_at_stationary), consume)
    mech, path, law = scenario.mechanism, scenario.path, scenario.law
    extra = None
    if params is not None:
        _precompile_dynamics(scenario)

        def extra(q: np.ndarray) -> dict[str, np.ndarray]:
            # exact derivatives: each sample's torques from its own state, so per block
            out = trajectory_dynamics(mech, params, path, law, q)
            return {name: np.asarray(out[name]) for name in Trajectory.DYNAMICS}

    run = simulate_streamed(mech, path, law, scenario.q0, consume, extra=extra, **_options(scenario, stop_at_stationary))
    if params is None:
        return run
    events = list(run.events)
    dk = [i for i, event in enumerate(events) if event.source.is_dk]
    for first in range(0, len(dk), VERDICT_GROUP):
        group = dk[first : first + VERDICT_GROUP]
        # torque_verdicts reads a result's events only, which a streamed run has as a result does
        part = dataclasses.replace(run, events=[events[i] for i in group])
        for i, verdict in zip(group, torque_verdicts(mech, params, path, law, cast(SimulationResult, part))):
            if verdict is not None:
                events[i] = dataclasses.replace(events[i], dynamics=verdict)
    return dataclasses.replace(run, events=events)


VERDICT_GROUP = 256
"""DK events whose torque verdicts :func:`stream_scenario` computes at once: a long run has
thousands, and the expansions of all of them at once would outweigh its samples. A
verdict depends on its event's state only, so the groups give the verdicts of one call."""


def _precompile_dynamics(scenario: Scenario) -> None:
    """For a scenario with dynamics, queue its programs in the order of need: the
    simulation's first, then the torques'."""
    if scenario.dynamics is None:
        return
    precompile_simulation(
        scenario.mechanism,
        scenario.path,
        scenario.law,
        scenario.q0,
        step=float(scenario.step),
        correction_iterations=scenario.correction_iterations,
    )
    precompile_dynamics(scenario.mechanism, scenario.dynamics, scenario.path, scenario.law)


def _options(scenario: Scenario, stop_at_stationary: bool | None) -> dict:
    """The keywords of :func:`scpm.sc.simulate.simulate` for a scenario whose step is resolved."""
    return {
        "duration": scenario.duration,
        "step": float(scenario.step),
        "correction_iterations": scenario.correction_iterations,
        "stop_at_stationary": scenario.stop_at_stationary if stop_at_stationary is None else stop_at_stationary,
        "event_options": scenario.event_options,
    }


def _replayed(result: SimulationResult, consume: SampleConsumer) -> StreamedRun:
    """A whole run handed to ``consume`` in blocks of :data:`scpm.sc.simulate.BLOCK`, as
    :func:`stream_scenario` hands a streamed one."""
    arrays = {name: values for name, values in result.arrays.items() if name != "q"}
    total = len(result.t)
    for first in range(0, total, BLOCK):
        consume(first, total, {name: values[first : first + BLOCK] for name, values in arrays.items()})
    return StreamedRun(
        t=result.t,
        q=result.q,
        events=result.events,
        status=result.status,
        message=result.message,
        sol=result.sol,
        accuracy=result.accuracy,
        max_residual=float(np.max(result["residual"])),
    )


def plan_scenario(scenario: Scenario) -> PlanResult:
    """:func:`scpm.planner.plan_time_law` for a scenario with dynamics and torque limits.

    Raises :class:`ScenarioError` when either is missing.
    """
    scenario = resolve_step(scenario)
    if scenario.dynamics is None:
        raise ScenarioError("dynamics: planning needs the masses: add a [dynamics] table")
    if scenario.torque_limits is None:
        units = " or ".join(dict.fromkeys(scenario.mechanism.effort_units))
        raise ScenarioError(f"limits.effort: planning needs effort limits per actuator [{units}]: add limits.effort")
    return plan_time_law(
        scenario.mechanism,
        scenario.dynamics,
        scenario.path,
        scenario.law,
        scenario.q0,
        limits=Limits(torque=scenario.torque_limits, joint_speed=scenario.joint_speed_limits),
        duration=scenario.duration,
        step=float(scenario.step),
        correction_iterations=scenario.correction_iterations,
        event_options=scenario.event_options,
        options=PlanOptions(**(scenario.plan or {})),
    )


__all__ = ["Scenario", "ScenarioError", "plan_scenario", "resolve_step", "run_scenario", "stream_scenario"]
