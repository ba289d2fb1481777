"""Scenario objects to results: the layer between the science (sc, dynamics, planner,
studies) and the files (io).

A :class:`Scenario` holds model objects and run settings, built in code or by
:func:`scpm.io.scenario.load_scenario` from a TOML file; :func:`run_scenario` simulates
it (with torques and their verdicts when it has dynamics), :func:`stream_scenario` does
the same handing the samples to a consumer block by block, :func:`plan_scenario` plans
a time law through its DK singularities.
"""

from scpm.pipeline.scenario import Scenario, ScenarioError, plan_scenario, resolve_step, run_scenario, stream_scenario

__all__ = ["Scenario", "ScenarioError", "plan_scenario", "resolve_step", "run_scenario", "stream_scenario"]
