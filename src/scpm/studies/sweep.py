"""Parameter sweeps: sweep files, samples, batched runs, summary rows, resume.

A sweep file (TOML) names a base scenario and the parameters to vary::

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
``path.point``, ``motion.b``, ``dynamics.output_mass``, ...).

Every run yields one summary row (:data:`COLUMNS`); a run that cannot be set up (no IK
solution at its start, an invalid geometry) or fails is a row with its ``error``. Runs
are cut into chunks of ``chunk`` runs in run order; each chunk's rows are written to
``chunks/NNNNN.json`` atomically, and the table ``summary.csv`` atomically from them,
so an interrupted sweep resumes by computing only the chunks without a file.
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

import jax
import numpy as np

from scpm._arrays import device_array
from scpm._files import atomic_write_text
from scpm.io.fields import no_unknown_keys, number, numbers, positive
from scpm.io.scenario import (
    build_section,
    bundled_scenario,
    dynamics_from_table,
    motion_from_table,
    parse_scenario,
)
from scpm.mechanisms import MECHANISMS
from scpm.paths import PATHS
from scpm.pipeline import ScenarioError
from scpm.sc.events import EventOptions
from scpm.sc.integrator import Status
from scpm.sc.start import inverse_kinematics_branches
from scpm.studies.batch import KINDS, Structure, chunk_events, simulate_chunk

SECTIONS = ("mechanism", "path", "start", "motion", "events", "dynamics")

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
        "min_cond",
        "max_cond",
        "max_residual",
    ]
)
"""Summary columns after the parameter columns; ``status`` is ``completed``,
``stationary_point``, ``non_finite`` or ``error``; ``peak_tau`` = max |tau_i| over the
run [N m] (empty without dynamics); cond = cond(D_x f) over the samples."""


@dataclasses.dataclass(frozen=True)
class Parameter:
    """One varied key: a list of values (``values``), or a random law (``random``)."""

    key: str
    values: list | None = None
    random: str | None = None
    low: Any = None
    high: Any = None

    def draw(self, rng: np.random.Generator):
        if self.random == "uniform":
            value = rng.uniform(self.low, self.high)
        else:
            value = rng.normal(self.low, self.high)
        value = np.asarray(value, dtype=float)
        return value.tolist() if value.ndim else float(value)


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A parsed sweep file.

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


def load_sweep(file: str | FilePath) -> Sweep:
    """Read and validate a sweep file; raises :class:`ScenarioError` naming the field."""
    file = FilePath(file)
    try:
        data = tomllib.loads(file.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ScenarioError(f"{file}: cannot read sweep file ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{file}: malformed TOML ({exc})") from None
    return parse_sweep(data, folder=file.parent, name=file.stem)


def _base_scenario(data: dict, folder: FilePath) -> dict:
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
            except tomllib.TOMLDecodeError as exc:
                raise ScenarioError(f"sweep.scenario: {candidate}: malformed TOML ({exc})") from None
    raise ScenarioError(f"sweep.scenario: no scenario file {name!r} (next to the sweep file or bundled)")


def _parameter(i: int, table: dict) -> Parameter:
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
        no_unknown_keys(field, table, {"key", "range", "count"})
        bounds = numbers(f"{field}.range", table["range"])
        count = table.get("count")
        if len(bounds) != 2:
            raise ScenarioError(f"{field}.range: expected [low, high], got {table['range']!r}")
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ScenarioError(f"{field}.count: expected a positive integer, got {count!r}")
        return Parameter(key=key, values=np.linspace(bounds[0], bounds[1], count).tolist())
    law = table["random"]
    if law == "uniform":
        no_unknown_keys(field, table, {"key", "random", "low", "high"})
        names = ("low", "high")
    elif law == "normal":
        no_unknown_keys(field, table, {"key", "random", "mean", "std"})
        names = ("mean", "std")
    else:
        raise ScenarioError(f"{field}.random: unknown law {law!r} (known: uniform, normal)")
    a, b = (numbers(f"{field}.{n}", table.get(n)) if n in table else None for n in names)
    for n, v in zip(names, (a, b)):
        if v is None:
            raise ScenarioError(f"{field}.{n}: missing key")
    if len(a) != len(b):
        raise ScenarioError(f"{field}.{names[1]}: expected {len(a)} values like {field}.{names[0]}")
    if law == "normal" and min(b) < 0:
        raise ScenarioError(f"{field}.std: must be non-negative, got {b}")

    def squeeze(v):
        return v[0] if len(v) == 1 and not isinstance(table[names[0]], list) else v

    return Parameter(key=key, random=law, low=squeeze(a), high=squeeze(b))


def parse_sweep(data: dict, *, folder: FilePath = FilePath("."), name: str = "sweep") -> Sweep:
    """Validate a sweep given as nested dicts (the parsed TOML)."""
    no_unknown_keys("", data, {"sweep", "scenario", "parameter"})
    table = data.get("sweep", {})
    if not isinstance(table, dict):
        raise ScenarioError("sweep: must be a table")
    no_unknown_keys("sweep", table, {"scenario", "chunk", "seed", "samples"})
    base = _base_scenario(data, folder)
    parse_scenario(copy.deepcopy(base), name="base scenario")  # the base itself must be valid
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
    grid = [p for p in parameters if p.values is not None]
    rng = np.random.default_rng(seed)
    runs = []
    for combination in itertools.product(*(p.values for p in grid)):
        for _ in range(samples):
            run = {p.key: v for p, v in zip(grid, combination)}
            for p in parameters:
                if p.random is not None:
                    run[p.key] = p.draw(rng)
            runs.append(run)
    digest = hashlib.sha256(json.dumps([base, runs, chunk], sort_keys=True, default=str).encode()).hexdigest()[:16]
    return Sweep(base=base, parameters=parameters, runs=runs, chunk=chunk, fingerprint=digest, name=name)


# -- setting up runs -------------------------------------------------------------------------
@dataclasses.dataclass
class _Prepared:
    mechanism: Any
    path: Any
    law: Any
    params: Any
    start: dict
    step: float
    structure: Structure


def _key(value) -> str:
    return json.dumps(value, sort_keys=True, default=str)


class _Builder:
    """Builds each run's model objects with the scenario parser's own validation, cached per table."""

    def __init__(self, base: dict):
        self.base = base
        self.cache: dict = {}

    def _cached(self, key, build):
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

    def prepare(self, overrides: dict) -> _Prepared:
        tables = {s: copy.copy(self.base[s]) for s in SECTIONS if s in self.base}
        for key, value in overrides.items():
            section, name = key.split(".")
            tables.setdefault(section, {})[name] = value
        for section in ("mechanism", "path", "start", "motion"):
            if not isinstance(tables.get(section), dict):
                raise ScenarioError(f"{section}: missing table [{section}]")
        mech_key = _key(tables["mechanism"])
        mechanism = self._cached(("mechanism", mech_key), lambda: build_section("mechanism", tables["mechanism"], MECHANISMS))
        path = self._cached(("path", _key(tables["path"])), lambda: build_section("path", tables["path"], PATHS))
        if path.dim != mechanism.n:
            raise ScenarioError(f"path: a {path.dim}-D path for a mechanism with {mechanism.n} output coordinates")
        law, options = self._cached(("motion", _key(tables["motion"])), lambda: motion_from_table(tables["motion"]))
        events = tables.get("events", {})

        def event_options():
            if not isinstance(events, dict):
                raise ScenarioError("events: must be a table")
            no_unknown_keys("events", events, {f.name for f in dataclasses.fields(EventOptions)})
            return EventOptions(**{k: positive(f"events.{k}", v) for k, v in events.items()})

        event_opts = self._cached(("events", _key(events)), event_options)
        dyn_table = tables.get("dynamics")
        params, derivatives = self._cached(
            ("dynamics", mech_key, _key(dyn_table)), lambda: dynamics_from_table(dyn_table, mechanism)
        )
        if params is not None and derivatives != "exact":
            raise ScenarioError("dynamics.derivatives: sweeps compute torques with exact derivatives only")
        start = tables["start"]
        no_unknown_keys("start", start, {"s", "theta_a", "working_mode"})
        s = number("start.s", start.get("s")) if "s" in start else None
        if s is None:
            raise ScenarioError("start.s: missing key")
        has_theta, has_mode = "theta_a" in start, "working_mode" in start
        if has_theta == has_mode:
            raise ScenarioError("start.theta_a: give exactly one of start.theta_a and start.working_mode")
        if has_mode:
            modes = start["working_mode"]
            if not isinstance(modes, list) or not all(isinstance(v, int) and not isinstance(v, bool) for v in modes):
                raise ScenarioError(f"start.working_mode: expected a list of +1/-1 integers, got {modes!r}")
            if len(modes) != mechanism.n or not all(v in (-1, 1) for v in modes):
                raise ScenarioError(f"start.working_mode: expected {mechanism.n} values, each +1 or -1, got {modes!r}")
            start_info = {"s": s, "working_mode": np.asarray(modes)}
        else:
            theta = numbers("start.theta_a", start["theta_a"])
            if len(theta) != mechanism.n:
                raise ScenarioError(f"start.theta_a: expected {mechanism.n} angles, got {start['theta_a']!r}")
            start_info = {"s": s, "theta_a": np.asarray(theta)}
        n_steps = max(1, int(round(options["duration"] / options["step"])))
        structure = Structure(
            n_steps=n_steps,
            correction_iterations=options["correction_iterations"],
            stop_at_stationary=options["stop_at_stationary"],
            event_options=event_opts,
            with_dynamics=params is not None,
        )
        return _Prepared(mechanism, path, law, params, start_info, options["step"], structure)


def _stack(trees: list):
    """Stack pytrees of identical structure leaf by leaf (NumPy), leading axis = run."""
    return jax.tree_util.tree_map(lambda *leaves: np.stack([np.asarray(v) for v in leaves]), *trees)


# Module level: a jax.jit made inside _start_states would trace again at every chunk.
_inverse_kinematics_batch = jax.jit(jax.vmap(inverse_kinematics_branches.__wrapped__))


def _start_states(prepared: list[_Prepared]) -> tuple[np.ndarray, list[str | None]]:
    """q0 of every run (as ``scpm.sc.start.start_state``), one compiled, vmapped IK call."""
    mech = _stack([p.mechanism for p in prepared])
    path = _stack([p.path for p in prepared])
    s = np.array([p.start["s"] for p in prepared])
    branches = _inverse_kinematics_batch(mech, path, device_array(s))
    x, margin, positive, negative = (np.asarray(v) for v in branches)
    q0 = np.zeros((len(prepared), positive.shape[1] + 1))
    errors: list[str | None] = [None] * len(prepared)
    for i, p in enumerate(prepared):
        out = np.nonzero(~(margin[i] >= 0))[0]
        if out.size:
            errors[i] = (
                f"start.s: output point x = {x[i].round(6).tolist()} is out of reach of sub-chain {out[0] + 1}: "
                "no inverse-kinematics solution"
            )
            continue
        if "working_mode" in p.start:
            theta = np.where(p.start["working_mode"] > 0, positive[i], negative[i])
        else:
            wanted = p.start["theta_a"]
            gaps = [np.abs(np.angle(np.exp(1j * (branch - wanted)))) for branch in (positive[i], negative[i])]
            theta = np.where(gaps[0] <= gaps[1], positive[i], negative[i])
            bad = np.nonzero(np.minimum(*gaps) > 1e-3)[0]
            if bad.size:
                leg = bad[0]
                errors[i] = (
                    f"start.theta_a: angle {wanted[leg]:.6g} rad of sub-chain {leg + 1} is no inverse-kinematics solution "
                    f"at s = {p.start['s']} (nearest: {theta[leg]:.6g} rad)"
                )
                continue
            theta = wanted + np.angle(np.exp(1j * (theta - wanted)))
        q0[i] = np.concatenate([[p.start["s"]], theta])
    return q0, errors


def _empty_row(run: int) -> dict:
    row = {c: "" for c in COLUMNS}
    row["run"] = run
    return row


def _error_row(run: int, message: str) -> dict:
    row = _empty_row(run)
    row.update(status="error", error=message)
    return row


def run_chunk(sweep: Sweep, index: int) -> list[dict]:
    """Simulate chunk ``index`` of the sweep and return its summary rows (run order).

    Pure function of (sweep, index): the in-process and the distributed runs call it alike.
    """
    run_ids = list(sweep.chunk_runs(index))
    builder = _Builder(sweep.base)
    rows: dict[int, dict] = {}
    groups: dict = {}
    for run in run_ids:
        try:
            prepared = builder.prepare(sweep.runs[run])
        except ScenarioError as exc:
            rows[run] = _error_row(run, str(exc))
            continue
        treedef = jax.tree_util.tree_structure((prepared.mechanism, prepared.path, prepared.law, prepared.params))
        groups.setdefault((treedef, prepared.structure), []).append((run, prepared))
    for (_, structure), members in groups.items():
        prepared = [p for _, p in members]
        q0, errors = _start_states(prepared)
        good = [i for i, e in enumerate(errors) if e is None]
        for i, e in enumerate(errors):
            if e is not None:
                rows[members[i][0]] = _error_row(members[i][0], e)
        if good:
            good_runs = [members[i][0] for i in good]
            for run, row in zip(good_runs, _simulate_group([prepared[i] for i in good], q0[good], structure, sweep.chunk)):
                row["run"] = run
                rows[run] = row
    return [_with_parameters(rows[run], sweep.runs[run]) for run in run_ids]


def _simulate_group(prepared: list[_Prepared], q0: np.ndarray, structure: Structure, size: int) -> list[dict]:
    # Padded to the sweep's chunk size with copies of the last run: one compiled shape.
    count = len(prepared)
    padded = prepared + [prepared[-1]] * (size - count)
    q0 = np.concatenate([q0, np.repeat(q0[-1:], size - count, axis=0)])
    models = tuple(_stack([getattr(p, name) for p in padded]) for name in ("mechanism", "path", "law"))
    params = _stack([p.params for p in padded]) if structure.with_dynamics else None
    step = np.array([p.step for p in padded])
    out = simulate_chunk(
        *models,
        params,
        device_array(q0),
        device_array(step),
        n_steps=structure.n_steps,
        correction_iterations=structure.correction_iterations,
        stop_at_stationary=structure.stop_at_stationary,
    )
    out = {k: np.asarray(v)[:count] for k, v in out.items()}
    models = jax.tree_util.tree_map(lambda leaf: leaf[:count], models)
    params = None if params is None else jax.tree_util.tree_map(lambda leaf: leaf[:count], params)
    step = step[:count]
    events = chunk_events(models, out["q"], out["measures"], out["n_valid"], out["status"], step, structure, params)
    rows = []
    for i in range(len(prepared)):
        row = _empty_row(-1)
        status = Status(int(out["status"][i]))
        row.update(
            status=status.name.lower(),
            n_samples=int(out["n_valid"][i]),
            t_end=float((out["n_valid"][i] - 1) * step[i]),
            min_cond=float(out["min_cond"][i]),
            max_cond=float(out["max_cond"][i]),
            max_residual=float(out["max_residual"][i]),
        )
        if status == Status.NON_FINITE:
            row["error"] = "the state became non-finite; the summary covers the finite samples"
        kinds = [e["kind"] for e in events[i]]
        for kind in KINDS:
            row[f"n_{kind}"] = kinds.count(kind)
        row["n_events"] = len(kinds)
        if structure.with_dynamics:
            verdicts = [e.get("torque_verdict") for e in events[i]]
            row.update(
                n_torque_consistent=verdicts.count("torque_consistent"),
                n_torque_infeasible=verdicts.count("torque_infeasible"),
                n_torque_undetermined=verdicts.count("torque_undetermined"),
                peak_tau=float(out["peak_tau"][i]),
                t_peak_tau=float(out["t_peak_tau"][i]),
            )
        rows.append(row)
    return rows


def parameter_columns(sweep: Sweep) -> list[str]:
    """CSV columns of the varied parameters: ``key`` for a number, ``key_0``, ``key_1``, ... for a vector."""
    columns = []
    for p in sweep.parameters:
        sample = sweep.runs[0][p.key]
        columns += [f"{p.key}_{i}" for i in range(len(sample))] if isinstance(sample, list) else [p.key]
    return columns


def _with_parameters(row: dict, run: dict) -> dict:
    out = {}
    for key, value in run.items():
        if isinstance(value, list):
            out.update({f"{key}_{i}": v for i, v in enumerate(value)})
        else:
            out[key] = value
    out.update(row)
    return out


# -- files: chunk results, the table, resume --------------------------------------------------
def chunk_file(out: FilePath, index: int) -> FilePath:
    return FilePath(out) / "chunks" / f"{index:05d}.json"


def write_chunk(out: FilePath, sweep: Sweep, index: int, rows: list[dict]) -> None:
    """Record one chunk's rows atomically (a reader sees the whole chunk or none)."""
    file = chunk_file(out, index)
    file.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(file, json.dumps({"fingerprint": sweep.fingerprint, "chunk": index, "rows": rows}))


def read_chunk(out: FilePath, sweep: Sweep, index: int) -> list[dict] | None:
    """The rows of a finished chunk of this same sweep, or None."""
    try:
        doc = json.loads(chunk_file(out, index).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if doc.get("fingerprint") != sweep.fingerprint or doc.get("chunk") != index:
        return None
    return doc["rows"]


def prepare_output(out: FilePath, sweep: Sweep, *, resume: bool) -> list[int]:
    """Create ``out`` and return the chunks still to compute.

    Without ``resume`` an earlier sweep's chunk files there are removed; with it, the
    chunks of the same sweep (same fingerprint) are kept and skipped.
    """
    out = FilePath(out)
    (out / "chunks").mkdir(parents=True, exist_ok=True)
    manifest = out / "sweep.json"
    if resume and manifest.exists():
        try:
            old = json.loads(manifest.read_text(encoding="utf-8"))
        except ValueError:
            old = {}
        if old.get("fingerprint") != sweep.fingerprint:
            raise ScenarioError(
                f"--resume: {out} holds a different sweep (edit the sweep file back, or start afresh without --resume)"
            )
    if not resume:
        for stale in (out / "chunks").glob("*.json"):
            stale.unlink()
    atomic_write_text(
        manifest,
        json.dumps(
            {
                "name": sweep.name,
                "fingerprint": sweep.fingerprint,
                "runs": len(sweep.runs),
                "chunk": sweep.chunk,
                "chunks": sweep.n_chunks,
            },
            indent=2,
        ),
    )
    return [i for i in range(sweep.n_chunks) if read_chunk(out, sweep, i) is None]


def _csv_value(value) -> str:
    if value is None or value == "":
        return ""
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if any(c in text for c in ',"\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


def write_table(out: FilePath, sweep: Sweep) -> tuple[FilePath, list[dict]]:
    """Assemble ``summary.csv`` from the chunk files, atomically; every chunk must be done."""
    rows = []
    for index in range(sweep.n_chunks):
        chunk = read_chunk(out, sweep, index)
        if chunk is None:
            raise RuntimeError(f"chunk {index} of the sweep has no result file")
        rows += chunk
    columns = ["run"] + parameter_columns(sweep) + [c for c in COLUMNS if c != "run"]
    lines = [",".join(columns)] + [",".join(_csv_value(row.get(c, "")) for c in columns) for row in rows]
    file = FilePath(out) / "summary.csv"
    atomic_write_text(file, "\n".join(lines) + "\n")
    return file, rows


def read_table(file: str | FilePath) -> list[dict[str, str]]:
    """summary.csv as a list of dicts of strings (the CSV's exact text)."""
    import csv

    with open(file, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def run_sweep(
    sweep: Sweep,
    out: str | FilePath,
    *,
    resume: bool = False,
    scheduler: str | None = None,
    progress: bool = True,
    workers: int = 1,
):
    """Run every missing chunk (in-process, or on a Dask scheduler) and write the table.

    Returns (path of summary.csv, rows, indices of the chunks computed by this call).
    """
    from tqdm import tqdm

    out = FilePath(out)
    todo = prepare_output(out, sweep, resume=resume)
    total = sum(len(sweep.chunk_runs(i)) for i in todo)
    bar = tqdm(total=total, unit="run", desc=sweep.name, disable=not progress, dynamic_ncols=True)
    try:
        if scheduler:
            from scpm.studies.distributed import run_chunks_distributed

            for index, rows in run_chunks_distributed(sweep, todo, scheduler):
                write_chunk(out, sweep, index, rows)
                bar.update(len(rows))
        elif workers > 1:
            from concurrent.futures import ThreadPoolExecutor, as_completed

            # XLA runs with the GIL released: threads put both cores to work on two chunks.
            with ThreadPoolExecutor(max_workers=workers) as pool:
                futures = {pool.submit(run_chunk, sweep, i): i for i in todo}
                for future in as_completed(futures):
                    rows = future.result()
                    write_chunk(out, sweep, futures[future], rows)
                    bar.update(len(rows))
        else:
            for index in todo:
                rows = run_chunk(sweep, index)
                write_chunk(out, sweep, index, rows)
                bar.update(len(rows))
    finally:
        bar.close()
    file, rows = write_table(out, sweep)
    return file, rows, todo
