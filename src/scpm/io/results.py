"""Result files: trajectory.npz, trajectory.csv and events.json.

Files are written under a temporary name and renamed when complete, so a reader never
sees a half-written result and a failed run leaves nothing behind.
"""

from __future__ import annotations

import json
from pathlib import Path as FilePath

import numpy as np

from scpm._files import atomic_write
from scpm.sc.integrator import SimulationResult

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


def write_results(result: SimulationResult, out_dir: str | FilePath) -> dict[str, FilePath]:
    """Write trajectory.npz, trajectory.csv and events.json into ``out_dir``.

    Returns the paths written, by name.
    """
    out_dir = FilePath(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    arrays = trajectory_arrays(result)
    files = {
        "trajectory.npz": out_dir / "trajectory.npz",
        "trajectory.csv": out_dir / "trajectory.csv",
        "events.json": out_dir / "events.json",
    }

    def npz(tmp):
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, **arrays)

    def csv(tmp):
        columns, header = [], []
        for name, values in arrays.items():
            values = values.reshape(len(result.t), -1)
            columns.append(values)
            header += (
                [name] if values.shape[1] == 1 and arrays[name].ndim == 1 else [f"{name}_{i}" for i in range(values.shape[1])]
            )
        table = np.hstack([c.astype(float) for c in columns])
        np.savetxt(tmp, table, delimiter=",", header=",".join(header), comments="", fmt="%.17g")

    def events(tmp):
        doc = [event.to_dict() for event in result.events]
        tmp.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")

    for name, writer in (("trajectory.npz", npz), ("trajectory.csv", csv), ("events.json", events)):
        atomic_write(files[name], writer)
    return files


def format_events(result: SimulationResult) -> str:
    """A plain-text table of the events, one line each."""
    has_torque = any(e.dynamics is not None for e in result.events)
    header = f"{'t [s]':>12}  {'kind':<20}  {'contact':<9}  {'s':>10}  {'x':<24}  " + ("torque" if has_torque else "")
    lines = [header.rstrip()]
    for e in result.events:
        x = "(" + ", ".join(f"{v:+.6f}" for v in e.x) + ")"
        verdict = e.dynamics.verdict.value if e.dynamics is not None else ""
        lines.append(f"{e.t:12.6f}  {e.kind.value:<20}  {e.contact.value:<9}  {e.s:+10.6f}  {x:<24}  {verdict}".rstrip())
    if not result.events:
        lines.append("(no singularity events)")
    return "\n".join(lines)
