"""Sweep files (TOML): the base scenario, the varied parameters and the list of runs.

A sweep file names a base scenario and the parameters to vary::

    [sweep]
    scenario = "demo.toml"     # path relative to this file, or a bundled name;
                               # or an inline [scenario] table instead
    chunk = 64                 # runs per compiled batch (bounds memory)
    seed = 7                   # for random parameters
    samples = 1                # runs per grid point (random parameters drawn anew)

    [[parameter]]              # a list of values
    key = "mechanism.m"
    values = [[1.0, 1.0], [1.1, 1.0]]
    [[parameter]]              # a range: count values from low to high
    key = "start.s"
    range = [-0.9, -0.5]
    count = 5
    [[parameter]]              # random: uniform in [low, high] (or normal: mean, std)
    key = "motion.b"
    random = "uniform"
    low = 0.5
    high = 1.5

The runs are the Cartesian product of the list and range parameters, repeated
``samples`` times, random parameters drawn per run from ``numpy.random.default_rng(seed)``.
Keys are ``section.key`` of the scenario format (``mechanism.m``, ``start.s``,
``path.point``, ``motion.b``, ``dynamics.output_mass``, ...). Each run's tables are
validated when its chunk runs (:class:`scpm.io.sweep_runs.RunSetup`): a run that cannot
be set up is a row with its error, not the end of the sweep.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from pathlib import Path as FilePath
from typing import Any

import numpy as np

from scpm.errors import LimitError
from scpm.io.fields import no_unknown_keys, numbers
from scpm.io.limits import MAX_SWEEP_RUNS, check_chunk, check_sweep_size
from scpm.io.scenario import bundled_scenario, parse_scenario
from scpm.io.sweep_runs import SECTIONS, RunSetup
from scpm.pipeline import ScenarioError


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One varied key: a list of values (``values``), or a random law (``random``)."""

    key: str
    values: list | None = None
    random: str | None = None
    low: Any = None
    high: Any = None

    def draw(self, rng: np.random.Generator):
        """One value of the random law (low, high: uniform bounds, or normal mean and std)."""
        if self.random == "uniform":
            value = rng.uniform(self.low, self.high)
        else:
            value = rng.normal(self.low, self.high)
        value = np.asarray(value, dtype=float)
        return value.tolist() if value.ndim else float(value)


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A parsed sweep file (a :class:`scpm.pipeline.sweep.SweepPlan`).

    Attributes
    ----------
    base : dict
        The base scenario as parsed TOML (validated).
    parameters : list of Parameter
    runs : list of dict
        Per run, ``{key: value}`` of the varied parameters.
    chunk : int
    fingerprint : str
        Digest of the base and the runs: a resume only continues the same sweep.
    name : str
    """

    base: dict
    parameters: list
    runs: list
    chunk: int
    fingerprint: str
    name: str = "sweep"

    @property
    def n_chunks(self) -> int:
        return math.ceil(len(self.runs) / self.chunk)

    def chunk_runs(self, index: int) -> range:
        return range(index * self.chunk, min((index + 1) * self.chunk, len(self.runs)))

    def run_setup(self) -> RunSetup:
        """A fresh set-up of runs from the base tables (its cache lives as long as it does)."""
        return RunSetup(self.base)


def load_sweep(file: str | FilePath) -> Sweep:
    """Read and validate a sweep file; raises :class:`ScenarioError` naming the field."""
    file = FilePath(file)
    try:
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"{file}: cannot read sweep file ({exc.strerror})") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{file}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{file}: malformed TOML ({exc})") from None
    return parse_sweep(data, folder=file.parent, name=file.stem)


def parse_sweep(data: dict, *, folder: FilePath = FilePath("."), name: str = "sweep") -> Sweep:
    """Validate a sweep given as nested dicts (the parsed TOML)."""
    no_unknown_keys("", data, {"sweep", "scenario", "parameter"})
    table = data.get("sweep", {})
    if not isinstance(table, dict):
        raise ScenarioError("sweep: must be a table")
    no_unknown_keys("sweep", table, {"scenario", "chunk", "seed", "samples"})
    base = _base_scenario(data, folder)
    chunk, seed, samples = table.get("chunk", 64), table.get("seed", 0), table.get("samples", 1)
    for field, value, low in (("sweep.chunk", chunk, 1), ("sweep.seed", seed, 0), ("sweep.samples", samples, 1)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ScenarioError(f"{field}: expected an integer >= {low}, got {value!r}")
    raw = data.get("parameter", [])
    if not isinstance(raw, list) or not raw:
        raise ScenarioError("parameter: expected at least one [[parameter]] table")
    parameters = [_parameter(i, t) for i, t in enumerate(raw)]
    keys = [p.key for p in parameters]
    if len(set(keys)) != len(keys):
        raise ScenarioError(f"parameter: a key is varied twice ({', '.join(sorted(k for k in keys if keys.count(k) > 1))})")
    try:  # the number of runs from the counts, before the base scenario's start state is computed
        n_runs = check_sweep_size([len(p.values) for p in parameters if p.values is not None], samples)
    except LimitError as exc:
        raise ScenarioError(str(exc)) from None
    scenario = parse_scenario(copy.deepcopy(base), name="base scenario")  # the base itself must be valid
    if not isinstance(scenario.step, float):
        raise ScenarioError('motion.step: a sweep needs a step in seconds, not "auto" (its runs share one step)')
    try:  # the chunks' sizes, before a run or a chunk is built
        check_chunk(scenario.mechanism, chunk, n_runs, scenario.duration, scenario.step, dynamics=scenario.dynamics is not None)
    except LimitError as exc:
        raise ScenarioError(str(exc)) from None
    runs = _runs(parameters, samples, np.random.default_rng(seed))
    digest = hashlib.sha256(json.dumps([base, runs, chunk], sort_keys=True, default=str).encode()).hexdigest()[:16]
    return Sweep(base=base, parameters=parameters, runs=runs, chunk=chunk, fingerprint=digest, name=name)


def _runs(parameters: list[Parameter], samples: int, rng: np.random.Generator) -> list[dict]:
    """The grid of the value parameters, each point ``samples`` times, random ones drawn per run."""
    grid = {p.key: p.values for p in parameters if p.values is not None}
    runs = []
    for combination in itertools.product(*grid.values()):
        for _ in range(samples):
            run = dict(zip(grid, combination))
            for p in parameters:
                if p.random is not None:
                    run[p.key] = p.draw(rng)
            runs.append(run)
    return runs


def _base_scenario(data: dict, folder: FilePath) -> dict:
    """The base scenario's tables: inline ``[scenario]``, or the file ``sweep.scenario`` names."""
    table = data.get("sweep", {})
    inline, named = "scenario" in data, "scenario" in table
    if inline == named:
        raise ScenarioError("sweep.scenario: give exactly one of sweep.scenario (a file) and an inline [scenario] table")
    if inline:
        if not isinstance(data["scenario"], dict):
            raise ScenarioError("scenario: must be a table")
        return copy.deepcopy(data["scenario"])
    name = table["scenario"]
    if not isinstance(name, str):
        raise ScenarioError(f"sweep.scenario: expected a file name, got {name!r}")
    candidates = [folder / name, FilePath(name), bundled_scenario(FilePath(name).stem)]
    for candidate in candidates:
        if candidate.is_file():
            try:
                return tomllib.loads(candidate.read_text(encoding="utf-8"))
            except UnicodeDecodeError:
                raise ScenarioError(f"sweep.scenario: {candidate}: not UTF-8 text") from None
            except tomllib.TOMLDecodeError as exc:
                raise ScenarioError(f"sweep.scenario: {candidate}: malformed TOML ({exc})") from None
    raise ScenarioError(f"sweep.scenario: no scenario file {name!r} (next to the sweep file or bundled)")


def _parameter(i: int, table: dict) -> Parameter:
    """``[[parameter]]`` number ``i``: its key and values, range or random law."""
    field = f"parameter[{i}]"
    if not isinstance(table, dict):
        raise ScenarioError(f"{field}: must be a table")
    key = table.get("key")
    if not isinstance(key, str) or key.count(".") != 1 or key.split(".")[0] not in SECTIONS:
        raise ScenarioError(f"{field}.key: expected 'section.key' with section one of {', '.join(SECTIONS)}, got {key!r}")
    kinds = [k for k in ("values", "range", "random") if k in table]
    if len(kinds) != 1:
        raise ScenarioError(f"{field}: give exactly one of values, range, random")
    if kinds[0] == "values":
        no_unknown_keys(field, table, {"key", "values"})
        values = table["values"]
        if not isinstance(values, list) or not values:
            raise ScenarioError(f"{field}.values: expected a non-empty list, got {values!r}")
        return Parameter(key=key, values=list(values))
    if kinds[0] == "range":
        return Parameter(key=key, values=_range(field, table))
    return _random(field, key, table)


def _range(field: str, table: dict) -> list[float]:
    """``range = [low, high]`` and ``count``: count evenly spaced values."""
    no_unknown_keys(field, table, {"key", "range", "count"})
    bounds = numbers(f"{field}.range", table["range"])
    count = table.get("count")
    if len(bounds) != 2:
        raise ScenarioError(f"{field}.range: expected [low, high], got {table['range']!r}")
    if isinstance(count, bool) or not isinstance(count, int) or count < 1:
        raise ScenarioError(f"{field}.count: expected a positive integer, got {count!r}")
    try:  # one range alone may already be too many runs: refused before its values are built
        MAX_SWEEP_RUNS.check(f"{field}.count", count)
    except LimitError as exc:
        raise ScenarioError(str(exc)) from None
    return np.linspace(bounds[0], bounds[1], count).tolist()


def _random(field: str, key: str, table: dict) -> Parameter:
    """``random = "uniform"`` (low, high) or ``"normal"`` (mean, std), scalars or vectors."""
    law = table["random"]
    if law == "uniform":
        no_unknown_keys(field, table, {"key", "random", "low", "high"})
        names = ("low", "high")
    elif law == "normal":
        no_unknown_keys(field, table, {"key", "random", "mean", "std"})
        names = ("mean", "std")
    else:
        raise ScenarioError(f"{field}.random: unknown law {law!r} (known: uniform, normal)")
    given = {n: numbers(f"{field}.{n}", table[n]) for n in names if n in table}
    for n in names:
        if n not in given:
            raise ScenarioError(f"{field}.{n}: missing key")
    a, b = given[names[0]], given[names[1]]
    if len(a) != len(b):
        raise ScenarioError(f"{field}.{names[1]}: expected {len(a)} values like {field}.{names[0]}")
    if law == "normal" and min(b) < 0:
        raise ScenarioError(f"{field}.std: must be non-negative, got {b}")
    if law == "uniform" and any(lo > hi for lo, hi in zip(a, b)):
        raise ScenarioError(f"{field}.high: must be at least {field}.low, got low {a} and high {b}")

    def squeeze(v):
        return v[0] if len(v) == 1 and not isinstance(table[names[0]], list) else v

    return Parameter(key=key, random=law, low=squeeze(a), high=squeeze(b))


__all__ = ["Parameter", "Sweep", "load_sweep", "parse_sweep"]
