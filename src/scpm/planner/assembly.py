"""The planned law from the planned crossings, and the planned motion it drives."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp

from scpm.planner.crossing import CrossingPlan
from scpm.planner.motion import simulate_with_torques
from scpm.planner.timelaw import PlannedLaw
from scpm.sc.integrator import SimulationResult

_WINDOW_FIELDS = ("center", "direction", "xi", "u", "du", "q_nodes", "dq_nodes", "blend", "sign")
"""The fields of a PlannedLaw with one row per window."""


def merge_laws(laws: list[PlannedLaw]) -> PlannedLaw:
    """One law with the windows of several one-window laws (same user law, same node count)."""
    fields = {f.name: getattr(laws[0], f.name) for f in dataclasses.fields(PlannedLaw)}
    for name in _WINDOW_FIELDS:
        fields[name] = jnp.concatenate([getattr(law, name) for law in laws])
    return PlannedLaw(**fields)


def planned_motion(
    crossings: list[CrossingPlan], mech, params, path, q0, *, duration: float, **simulation
) -> tuple[PlannedLaw, SimulationResult]:
    """The merged law of feasible ``crossings`` and its motion, with torques.

    The motion runs ``duration`` plus the time the planned crossings add, so that it
    covers the user's stretch of path; ``simulation`` holds the keywords ``step``,
    ``correction_iterations`` and ``event_options`` of ``scpm.simulate``.
    """
    law = merge_laws([c.law for c in crossings if c.law is not None])
    extra_time = sum(c.extra_time for c in crossings)
    return law, simulate_with_torques(mech, params, path, law, q0, duration=duration + max(extra_time, 0.0), **simulation)
