"""Result files: trajectory.npz, trajectory.csv and events.json.

Files are written under a temporary name and renamed when complete, so a reader never
sees a half-written result and a failed run leaves nothing behind. No NaN or inf is
written: a run that turned non-finite ends at its last finite sample
(``Status.NON_FINITE``), and a result that holds a non-finite value all the same is
refused (:class:`scpm.errors.NonFiniteResultError`) and its files are not written.

A run's samples can be written as they are computed (:class:`TrajectoryWriter`, a
consumer of :func:`scpm.pipeline.stream_scenario`): the CSV rows go out block by block,
and each array of the npz, kept in memory up to :data:`SPILL_BYTES` in all and on disk
beyond, is written into the zip entry by entry when the run is done. The files are
those :func:`write_results` writes for the same run, bit for bit in their arrays.

Units: an actuated coordinate is an angle [rad] or a length [m] and its effort a torque
[N m] or a force [N], per actuator (``Mechanism.actuator_units``, ``effort_units``).
trajectory.npz holds ``units``, a JSON object that gives each array's unit (one string,
or a list with one per column), and every event of events.json a ``units`` object for
its fields (:func:`array_units`, :func:`event_units`).
"""

from __future__ import annotations

import json
import os
import shutil
import time
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path as FilePath
from typing import TextIO

import jax
import numpy as np

from scpm._arrays import device_array
from scpm._files import atomic_write, deferred_interrupts, temporary_sibling
from scpm.errors import NonFiniteResultError
from scpm.mechanisms.base import Mechanism
from scpm.sc.events import Event
from scpm.sc.integrator import SimulationResult
from scpm.sc.simulate import StreamedRun

MIXED = "mixed"
"""The unit of an array whose elements mix units in a way fixed by the mechanism's
equations (det D_x f, the null-space vector n(q) of eq. (10), the closure residual,
the multipliers of (20)): see docs/theory.md."""

#: Arrays of trajectory.npz besides ``t``, in CSV column order.
TRAJECTORY_FIELDS = (
    "s",
    "x",
    "dx",
    "ddx",
    "theta_a",
    "dtheta_a",
    "ddtheta_a",
    "theta_p",
    "null_vector",
    "b",
    "det_dk",
    "det_ik",
    "dk_measure",
    "ik_measure",
    "residual",
)


#: Arrays added when the scenario has dynamics.
DYNAMICS_FIELDS = ("tau", "w_a", "cond_dk", "ill_conditioned", "consistency", "dtheta_p", "ddtheta_p")


def trajectory_arrays(result: SimulationResult) -> dict[str, np.ndarray]:
    """The arrays written to trajectory.npz, time-major."""
    arrays = result.arrays
    names = TRAJECTORY_FIELDS + tuple(n for n in DYNAMICS_FIELDS if n in arrays)
    return {"t": result.t, **{name: arrays[name] for name in names}}


def mechanism_of(result: SimulationResult | StreamedRun) -> Mechanism | None:
    """The mechanism a result was simulated for (its dense output's), or None."""
    model = getattr(result.sol, "model", None)  # (mechanism, path, law) of the dense output
    mech = model[0] if model else None
    return mech if isinstance(mech, Mechanism) else None


def output_units(mech: Mechanism, x: np.ndarray) -> list[str]:
    """Unit of each output coordinate x (the pose representation, as ``trajectory.x``).

    From the output frame's origin dimension d: a point (d numbers) in m; a planar pose
    (d + 1: x, y, phi) in m and rad; a spatial pose [p, R row by row] (d + 9) in m and
    dimensionless rotation-matrix entries ("1").
    """
    x = np.asarray(x, dtype=float)
    d = int(np.shape(jax.device_get(mech.output_frame(device_array(x)))[0])[0])
    if x.shape[0] == d:
        return ["m"] * d
    if x.shape[0] == d + 1:
        return ["m"] * d + ["rad"]
    if x.shape[0] == d + 9:
        return ["m"] * d + ["1"] * 9
    return ["path units"] * x.shape[0]


def _rates(units: list[str], order: int) -> list[str]:
    suffix = {1: "/s", 2: "/s^2"}[order]
    return [u + suffix for u in units]


def array_units(mech: Mechanism, result: SimulationResult) -> dict[str, str | list[str]]:
    """The unit of every array of trajectory.npz: a string, or a list of one per column.

    theta_a, tau and their kin per actuator (rad or m, N m or N), theta_p per passive
    joint, x per output coordinate; ``"path units"`` for s (the path's own parameter),
    ``"1"`` for dimensionless values, ``"mixed"`` (:data:`MIXED`) where the mechanism's
    equations mix them.
    """
    return _array_units(mech, result["x"][0])


def _array_units(mech: Mechanism, x0: np.ndarray) -> dict[str, str | list[str]]:
    """:func:`array_units` from the first output sample x0, shape (n,) or (d + 9,)."""
    actuators = list(mech.actuator_units)
    passive = list(mech.passive_units)
    x = output_units(mech, x0)
    units: dict[str, str | list[str]] = {
        "t": "s",
        "s": "path units",
        "x": x,
        "dx": _rates(x, 1),
        "ddx": _rates(x, 2),
        "theta_a": actuators,
        "dtheta_a": _rates(actuators, 1),
        "ddtheta_a": _rates(actuators, 2),
        "theta_p": passive,
        "null_vector": MIXED,
        "b": MIXED,
        "det_dk": MIXED,
        "det_ik": MIXED,
        "dk_measure": "1",
        "ik_measure": "1",
        "residual": MIXED,
        "tau": list(mech.effort_units),
        "w_a": MIXED,
        "cond_dk": "1",
        "ill_conditioned": "1",
        "consistency": MIXED,
        "dtheta_p": _rates(passive, 1),
        "ddtheta_p": _rates(passive, 2),
    }
    return units


def event_units(mech: Mechanism, x: np.ndarray, *, dynamics: bool) -> dict[str, str | list[str]]:
    """The units of an event's fields in events.json (``units`` of each event)."""
    actuators = list(mech.actuator_units)
    outputs = output_units(mech, x)
    units: dict[str, str | list[str]] = {
        "t": "s",
        "s": "path units",
        "x": outputs,
        "theta_a": actuators,
        "null_vector": MIXED,
        "dx": _rates(outputs, 1),
        "dtheta_a": _rates(actuators, 1),
        "dk_measure": "1",
        "ik_measure": "1",
    }
    if dynamics:
        efforts = list(dict.fromkeys(mech.effort_units))
        units.update(
            effort=list(mech.effort_units),
            consistency_residual=MIXED,
            kernel="1",
            cond_dk="1",
            blowup_coefficient=" or ".join(f"{u} s^k" for u in efforts),
            t_singular="s",
        )
    return units


def effort_word(mech: Mechanism | None) -> str:
    """What the actuators exert: "torque" (all revolute), "force" (all prismatic) or "effort"."""
    units = set(("N m",) if mech is None else mech.effort_units)
    return "torque" if units == {"N m"} else "force" if units == {"N"} else "effort"


def refuse_non_finite(name: str, values: np.ndarray, *, t: np.ndarray | None = None, where: np.ndarray | None = None) -> None:
    """Raise :class:`NonFiniteResultError` naming ``name`` if ``values`` holds NaN or inf.

    ``t`` (the sample times, shape (N,)) locates the first bad sample of a time-major
    array; ``where`` (a boolean mask broadcast against ``values``) limits the check to
    the entries that should hold numbers (a map's reachable points).
    """
    values = np.asarray(values)
    if values.dtype.kind not in "fc":
        return
    bad = ~np.isfinite(values)
    if where is not None:
        bad &= np.broadcast_to(np.asarray(where, dtype=bool).reshape(where.shape + (1,) * (values.ndim - where.ndim)), bad.shape)
    if not bad.any():
        return
    at = ""
    if t is not None and values.ndim >= 1 and len(values) == len(t):
        rows = bad.reshape(len(t), -1).any(axis=1)
        at = f" from t = {t[int(np.argmax(rows))]:.6g} s ({int(rows.sum())} of {len(t)} samples)"
    raise NonFiniteResultError(f"{name}: {int(bad.sum())} non-finite values{at}; the result is refused, nothing written")


def events_text(events: list[Event], mech: Mechanism | None) -> str:
    """events.json's text; :class:`NonFiniteResultError` for an event with a non-finite value
    (which JSON cannot hold)."""
    return "".join(_events_json(events, mech))


def _events_json(events: list[Event], mech: Mechanism | None) -> Iterator[str]:
    """events.json's text in pieces, one event at a time (a long run has tens of thousands),
    as ``json.dumps(list, indent=2)`` writes the list; :class:`NonFiniteResultError` at the
    first event with a non-finite value."""
    if not events:
        yield "[]\n"
        return
    for i, event in enumerate(events):
        entry = event.to_dict()
        if mech is not None:
            entry["units"] = event_units(mech, event.x, dynamics=event.dynamics is not None)
        try:
            text = json.dumps(entry, indent=2, allow_nan=False)
        except ValueError:
            raise NonFiniteResultError(
                f"events: event {i} ({entry['kind']} at t = {entry['t']:.6g} s) holds a non-finite value; "
                "the result is refused, nothing written"
            ) from None
        # an element of the list: one level deeper, every line indented by two more spaces
        yield ("[\n" if i == 0 else ",\n") + "\n".join("  " + line for line in text.split("\n"))
    yield "\n]\n"


SPILL_BYTES = 8 * 2**20
"""Bytes of npz arrays a :class:`TrajectoryWriter` keeps in memory before it moves them to
files beside the results (about 25 000 five-bar samples)."""

CSV_ROWS = 4096
"""CSV rows formatted at once: the text of a few MB."""

_PIECE = 2**24
"""Bytes of an array handed to the zip compressor at once (numpy.savez's buffer size)."""


def _csv_columns(name: str, values: np.ndarray) -> list[str]:
    """CSV column names of an array: ``name``, or ``name_0``, ``name_1``, ... per column."""
    width = int(np.prod(values.shape[1:], dtype=int))
    return [name] if values.ndim == 1 else [f"{name}_{i}" for i in range(width)]


class _NpzArray:
    """One array of trajectory.npz as its blocks arrive: kept in memory, or appended to a
    file of raw values (:meth:`spill`); written as one zip entry by :meth:`write_entry`."""

    def __init__(self, file: FilePath, first: np.ndarray):
        self.file = file
        self.dtype, self.shape = first.dtype, first.shape[1:]
        self.rows = 0
        self.parts: list[np.ndarray] = []
        self.spilled = False

    def append(self, values: np.ndarray) -> int:
        """Keep a block; returns its bytes."""
        self.parts.append(values)
        self.rows += len(values)
        return values.nbytes

    def spill(self) -> None:
        """Move the blocks kept in memory to the end of the file."""
        if not self.parts:
            return
        with open(self.file, "ab") as fh:
            for part in self.parts:
                np.ascontiguousarray(part).tofile(fh)
        self.parts, self.spilled = [], True

    def write_entry(self, archive: zipfile.ZipFile, name: str) -> None:
        """The array as the .npy entry ``name``.npy, as :func:`numpy.savez_compressed` writes it."""
        header = {
            "descr": np.lib.format.dtype_to_descr(self.dtype),
            "fortran_order": False,
            "shape": (self.rows, *self.shape),
        }
        # force_zip64 as numpy does: the entry's size is not known before it is written
        with archive.open(f"{name}.npy", "w", force_zip64=True) as entry:
            np.lib.format.write_array_header_1_0(entry, header)
            if self.spilled:
                with open(self.file, "rb") as fh:
                    shutil.copyfileobj(fh, entry, 2**20)
            for part in self.parts:
                data = np.ascontiguousarray(part).data.cast("B")  # the buffer, not a copy
                # in pieces, as numpy writes: the compressor's output for one is held at once
                for start in range(0, len(data), _PIECE):
                    entry.write(data[start : start + _PIECE])


class TrajectoryWriter:
    """trajectory.npz, trajectory.csv and events.json of one run, written as its samples come.

    A :data:`scpm.sc.simulate.SampleConsumer`: call it with each block of samples in order
    (``writer(first, total, arrays)``, the arrays by name, ``t`` among them), then
    :meth:`finish` with the run's events. Use it as a context manager: on an error its
    temporary files are removed and nothing is left in ``folder``.

    A block with a NaN or inf is counted, not written; :meth:`finish` then refuses the run
    (:class:`scpm.errors.NonFiniteResultError`, naming the first array with one, its
    first time and how many samples) before any file is in place.

    Parameters
    ----------
    folder : path
        Where the three files go (created if missing).
    mechanism : Mechanism, optional
        Gives the units: trajectory.npz's ``units`` entry and each event's.
    spill_bytes : float, optional
        Bytes of npz arrays kept in memory before they move to files (default
        :data:`SPILL_BYTES`); inf for arrays that are in memory anyway (:func:`write_results`).

    Attributes
    ----------
    seconds : float
        Time spent writing [s].
    """

    def __init__(self, folder: str | os.PathLike, *, mechanism: Mechanism | None = None, spill_bytes: float | None = None):
        self.folder = FilePath(folder)
        self.mechanism = mechanism
        self.spill_bytes = SPILL_BYTES if spill_bytes is None else spill_bytes
        self.seconds = 0.0
        self._names: list[str] = []
        self._arrays: dict[str, _NpzArray] = {}
        self._kept = 0
        self._units: dict[str, str | list[str]] | None = None
        self._csv: TextIO | None = None
        self._csv_tmp = temporary_sibling(self.folder / "trajectory.csv")
        self._spill = temporary_sibling(self.folder / "trajectory.parts")
        self._bad: dict[str, list] = {}  # name -> [values, samples, first time]
        self._rows = 0

    def __enter__(self) -> TrajectoryWriter:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()

    def close(self) -> None:
        """Remove what the writer has not put in place (idempotent)."""
        with deferred_interrupts():
            if self._csv is not None:
                self._csv.close()
                self._csv = None
            self._csv_tmp.unlink(missing_ok=True)
            shutil.rmtree(self._spill, ignore_errors=True)
            self._arrays = {}

    def __call__(self, first: int, total: int, arrays: Mapping[str, np.ndarray]) -> None:
        started = time.perf_counter()
        if first != self._rows:
            raise ValueError(f"first: blocks must come in order, expected row {self._rows}, got {first}")
        if not self._names:
            self._start(arrays)
        block = {name: np.asarray(arrays[name]) for name in self._names}
        rows = len(block["t"])
        finite = self._count_non_finite(block)
        if finite and not self._bad:
            self._write_csv(block, rows)
            for name, values in block.items():
                self._kept += self._arrays[name].append(values)
            if self._kept > self.spill_bytes:
                self._spill.mkdir(exist_ok=True)
                for array in self._arrays.values():
                    array.spill()
                self._kept = 0
        self._rows += rows
        self.seconds += time.perf_counter() - started

    def _start(self, arrays: Mapping[str, np.ndarray]) -> None:
        """The arrays to write (in the order of :func:`trajectory_arrays`), the CSV header, the units."""
        self._names = ["t", *TRAJECTORY_FIELDS, *(name for name in DYNAMICS_FIELDS if name in arrays)]
        missing = [name for name in self._names if name not in arrays]
        if missing:
            raise ValueError(f"arrays: a block needs {', '.join(missing)}")
        self._arrays = {name: _NpzArray(self._spill / name, np.asarray(arrays[name])) for name in self._names}
        if self.mechanism is not None:
            every = _array_units(self.mechanism, np.asarray(arrays["x"])[0])
            self._units = {name: every[name] for name in self._names if name in every}
        self.folder.mkdir(parents=True, exist_ok=True)
        header = [column for name in self._names for column in _csv_columns(name, np.asarray(arrays[name]))]
        # as numpy.savetxt writes a file: latin-1, the platform's line ends
        self._csv = open(self._csv_tmp, "w", encoding="latin1")
        self._csv.write(",".join(header) + "\n")

    def _count_non_finite(self, block: dict[str, np.ndarray]) -> bool:
        """Count the block's non-finite values per array; whether it has none."""
        finite = True
        for name, values in block.items():
            if values.dtype.kind not in "fc":
                continue
            bad = ~np.isfinite(values)
            if not bad.any():
                continue
            finite = False
            rows = bad.reshape(len(values), -1).any(axis=1)
            count = self._bad.setdefault(name, [0, 0, float(block["t"][int(np.argmax(rows))])])
            count[0] += int(bad.sum())
            count[1] += int(rows.sum())
        return finite

    def _write_csv(self, block: dict[str, np.ndarray], rows: int) -> None:
        """The block's rows, as numpy.savetxt formats them (%.17g, a comma between)."""
        assert self._csv is not None
        columns = [values.reshape(rows, -1) for values in block.values()]
        row = ",".join(["%.17g"] * sum(c.shape[1] for c in columns)) + "\n"
        for start in range(0, rows, CSV_ROWS):
            part = np.hstack([c[start : start + CSV_ROWS].astype(float) for c in columns])
            self._csv.write((row * len(part)) % tuple(part.ravel().tolist()))

    def finish(self, events: list[Event], *, text: str | None = None) -> dict[str, FilePath]:
        """Write trajectory.npz and events.json, put trajectory.csv in place; returns the paths by name.

        ``text``: events.json's text if already made (:func:`events_text` of ``events``).
        Raises :class:`scpm.errors.NonFiniteResultError` (and puts no file in place) if a
        sample or an event holds a NaN or inf.
        """
        if not self._names:
            raise ValueError("finish: no samples were written")
        started = time.perf_counter()
        for name in self._names:
            if name in self._bad:
                count, samples, t = self._bad[name]
                raise NonFiniteResultError(
                    f"{name}: {count} non-finite values from t = {t:.6g} s ({samples} of {self._rows} samples); "
                    "the result is refused, nothing written"
                )
        files = {
            "trajectory.npz": self.folder / "trajectory.npz",
            "trajectory.csv": self.folder / "trajectory.csv",
            "events.json": self.folder / "events.json",
        }
        events_tmp = temporary_sibling(files["events.json"])
        try:
            # events first: a non-finite one refuses the run before any file is in place
            with open(events_tmp, "w", encoding="utf-8") as fh:
                fh.writelines(_events_json(events, self.mechanism) if text is None else [text])
            atomic_write(files["trajectory.npz"], self._write_npz)
            assert self._csv is not None
            self._csv.close()
            self._csv = None
            os.replace(self._csv_tmp, files["trajectory.csv"])
            os.replace(events_tmp, files["events.json"])
        finally:
            with deferred_interrupts():
                events_tmp.unlink(missing_ok=True)
        self.close()
        self.seconds += time.perf_counter() - started
        return files

    def _write_npz(self, tmp: FilePath) -> None:
        """trajectory.npz as numpy.savez_compressed writes it, one array at a time."""
        with open(tmp, "wb") as fh, zipfile.ZipFile(fh, mode="w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
            for name in self._names:
                self._arrays[name].write_entry(zf, name)
            if self._units is not None:
                with zf.open("units.npy", "w", force_zip64=True) as entry:
                    np.lib.format.write_array(entry, np.array(json.dumps(self._units)))


def write_results(
    result: SimulationResult, out_dir: str | FilePath, *, mechanism: Mechanism | None = None
) -> dict[str, FilePath]:
    """Write trajectory.npz, trajectory.csv and events.json into ``out_dir``.

    ``mechanism`` (by default the one of the result's dense output) gives the units:
    trajectory.npz's ``units`` entry and each event's ``units``. Returns the paths
    written, by name. A result with a NaN or inf anywhere is refused before any file is
    written (:class:`scpm.errors.NonFiniteResultError`).
    """
    mech = mechanism if mechanism is not None else mechanism_of(result)
    arrays = trajectory_arrays(result)
    for name, values in arrays.items():
        refuse_non_finite(name, values, t=result.t)
    text = events_text(result.events, mech)  # its refusal comes before the folder is made
    with TrajectoryWriter(out_dir, mechanism=mech, spill_bytes=np.inf) as writer:
        writer(0, len(result.t), arrays)
        return writer.finish(result.events, text=text)


def format_events(result: SimulationResult | StreamedRun, *, mechanism: Mechanism | None = None) -> str:
    """A plain-text table of the events, one line each; the verdict column is headed by
    what the actuators exert (torque, force or effort; ``mechanism`` by default the result's)."""
    has_torque = any(e.dynamics is not None for e in result.events)
    word = effort_word(mechanism if mechanism is not None else mechanism_of(result))
    header = f"{'t [s]':>12}  {'kind':<20}  {'contact':<9}  {'s':>10}  {'x':<24}  " + (word if has_torque else "")
    lines = [header.rstrip()]
    for e in result.events:
        x = "(" + ", ".join(f"{v:+.6f}" for v in e.x) + ")"
        verdict = e.dynamics.verdict.value if e.dynamics is not None else ""
        lines.append(f"{e.t:12.6f}  {e.kind.value:<20}  {e.contact.value:<9}  {e.s:+10.6f}  {x:<24}  {verdict}".rstrip())
    if not result.events:
        lines.append("(no singularity events)")
    return "\n".join(lines)
