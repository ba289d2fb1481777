"""One run of a sweep set up from its scenario tables: the base with the run's overrides.

The tables are validated by the scenario parser's own functions, so that a run's error
names its field as a scenario file would (``mechanism.m: lengths must be positive``).
Runs of a sweep share most of their tables: each model object is built once per table
content and kept, errors included, for the life of a :class:`RunSetup`.
"""

from __future__ import annotations

import copy
import dataclasses
import json
from collections.abc import Callable
from typing import Any

import numpy as np

from scpm.io.fields import no_unknown_keys, number, numbers, positive
from scpm.io.scenario import MECHANISM_KINDS, build_section, dynamics_from_table, motion_from_table
from scpm.paths import PATHS
from scpm.pipeline import ScenarioError
from scpm.sc.events import EventOptions
from scpm.studies.batch import Structure
from scpm.studies.sweep_rows import SweepRun

SECTIONS = ("mechanism", "path", "start", "motion", "events", "dynamics")
"""Scenario tables a sweep parameter may vary."""


def _key(value) -> str:
    return json.dumps(value, sort_keys=True, default=str)


class RunSetup:
    """Builds each run's :class:`SweepRun` from the base tables and the run's overrides.

    Called with a run's ``{"section.key": value}``; raises :class:`ScenarioError` naming
    the field.
    """

    def __init__(self, base: dict):
        self.base = base
        self.cache: dict = {}
        # most runs vary a few keys: the other tables are the base's, and so are their keys
        self.base_keys = {s: _key(base[s]) for s in SECTIONS if s in base}

    def _cached(self, key, build: Callable[[], Any]):
        if key not in self.cache:
            try:
                self.cache[key] = build()
            except ScenarioError as exc:
                self.cache[key] = exc
            except ValueError as exc:  # a create() message not yet prefixed
                self.cache[key] = ScenarioError(str(exc))
        value = self.cache[key]
        if isinstance(value, Exception):
            raise value
        return value

    def __call__(self, overrides: dict) -> SweepRun:
        tables = {s: self.base[s] for s in SECTIONS if s in self.base}
        varied = set()
        for field, value in overrides.items():
            section, name = field.split(".")
            if section not in varied:
                tables[section] = copy.copy(tables.get(section, {}))
                varied.add(section)
            tables[section][name] = value
        for section in ("mechanism", "path", "start", "motion"):
            if not isinstance(tables.get(section), dict):
                raise ScenarioError(f"{section}: missing table [{section}]")

        def key(section):
            return _key(tables.get(section)) if section in varied else self.base_keys.get(section, "null")

        keys = tuple(key(section) for section in ("mechanism", "path", "motion", "events", "dynamics"))
        # runs that differ in their start only share all of it: one look-up, not one per table
        model = self._cached(("model", keys), lambda: self._model(tables, *keys))
        return SweepRun(**model, **_start(tables["start"], model["mechanism"]))

    def _model(self, tables: dict, mech_key: str, path_key: str, motion_key: str, events_key: str, dyn_key: str) -> dict:
        """A run's fields but its start, from its tables and their keys; each model object built once."""
        mechanism = self._cached(
            ("mechanism", mech_key), lambda: build_section("mechanism", tables["mechanism"], MECHANISM_KINDS)
        )
        path = self._cached(("path", path_key), lambda: build_section("path", tables["path"], PATHS))
        if path.dim != mechanism.n:
            raise ScenarioError(f"path: a {path.dim}-D path for a mechanism with {mechanism.n} output coordinates")
        law, options = self._cached(("motion", mech_key, motion_key), lambda: motion_from_table(tables["motion"], mechanism))
        events = tables.get("events", {})
        event_options = self._cached(("events", events_key), lambda: _event_options(events))
        dyn_table = tables.get("dynamics")
        dynamics, derivatives = self._cached(("dynamics", mech_key, dyn_key), lambda: dynamics_from_table(dyn_table, mechanism))
        if dynamics is not None and derivatives != "exact":
            raise ScenarioError("dynamics.derivatives: sweeps compute torques with exact derivatives only")
        structure = Structure(
            n_steps=max(1, int(round(options["duration"] / options["step"]))),
            correction_iterations=options["correction_iterations"],
            stop_at_stationary=options["stop_at_stationary"],
            event_options=event_options,
            with_dynamics=dynamics is not None,
        )
        return {
            "mechanism": mechanism,
            "path": path,
            "law": law,
            "dynamics": dynamics,
            "step": options["step"],
            "structure": structure,
        }


def _event_options(events) -> EventOptions:
    """The ``[events]`` table, as the scenario parser reads it."""
    if not isinstance(events, dict):
        raise ScenarioError("events: must be a table")
    no_unknown_keys("events", events, {f.name for f in dataclasses.fields(EventOptions)})
    return EventOptions(**{k: positive(f"events.{k}", v) for k, v in events.items()})


def _start(start: dict, mechanism) -> dict:
    """The ``[start]`` table: ``s`` and ``theta_a`` or ``working_mode``, checked for the mechanism's
    n sub-chains; neither is left to the start's inverse kinematics (one solution for leg lengths)."""
    n = mechanism.n
    no_unknown_keys("start", start, {"s", "theta_a", "working_mode"})
    s = number("start.s", start.get("s")) if "s" in start else None
    if s is None:
        raise ScenarioError("start.s: missing key")
    has_theta, has_mode = "theta_a" in start, "working_mode" in start
    if has_theta and has_mode:
        raise ScenarioError("start.theta_a: give exactly one of start.theta_a and start.working_mode")
    if not (has_theta or has_mode):
        return {"s": s}
    if has_mode:
        modes = start["working_mode"]
        if not isinstance(modes, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in modes):
            raise ScenarioError(f"start.working_mode: expected a list of +1/-1 integers, got {modes!r}")
        if len(modes) != n or not all(v in (-1, 1) for v in modes):
            raise ScenarioError(f"start.working_mode: expected {n} values, each +1 or -1, got {modes!r}")
        return {"s": s, "working_mode": np.asarray(modes)}
    theta = numbers("start.theta_a", start["theta_a"])
    if len(theta) != n:
        what = "angles" if all(mechanism.angular_actuators) else "values [rad or m, one per actuator]"
        raise ScenarioError(f"start.theta_a: expected {n} {what}, got {start['theta_a']!r}")
    return {"s": s, "theta_a": np.asarray(theta)}


__all__ = ["SECTIONS", "RunSetup"]
