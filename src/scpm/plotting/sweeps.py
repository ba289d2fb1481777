"""The sweep summary figure: outcomes and event kinds, peak actuator effort (torque or force), conditioning."""

from __future__ import annotations

from pathlib import Path as FilePath

import matplotlib.pyplot as plt
import numpy as np

from scpm.plotting.figures import KIND_COLORS, save_figure


def _numbers(rows, column) -> np.ndarray:
    """The column as floats; NaN where a row has none, or a value that is no number (a bad
    parameter value of a run, which its row reports as an error)."""
    return np.array([_number(r.get(column)) for r in rows])


def _number(value) -> float:
    if value in ("", None):
        return np.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        return np.nan


def sweep_figure(sweep, rows: list[dict], file: str | FilePath) -> FilePath:
    """Three panels: runs by outcome and events by kind; peak |tau| against the first
    varied parameter (feasible / infeasible crossings); max cond(D_x f) against it."""
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax = axes[0]
    statuses = ["completed", "stationary_point", "non_finite", "error"]
    counts = [sum(r["status"] == s for r in rows) for s in statuses]
    kinds = list(KIND_COLORS)
    totals = [np.nansum(_numbers(rows, f"n_{k}")) for k in kinds]
    labels = [s.replace("_", " ") for s in statuses] + [k.replace("_", " ") for k in kinds]
    colors = ["tab:blue", "black", "tab:red", "0.6"] + [KIND_COLORS[k] for k in kinds]
    ax.barh(range(len(labels)), counts + totals, color=colors)
    ax.axhline(len(statuses) - 0.5, color="0.5", lw=0.6)
    ax.set_yticks(range(len(labels)), labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("runs (top) / events over all runs (bottom)")
    ax.set_title("outcomes and singularity events", fontsize=9)

    column = next(
        (c for c in rows[0] if c.split("_")[0] in {p.key for p in sweep.parameters} or c in {p.key for p in sweep.parameters}),
        "run",
    )
    x = _numbers(rows, column)
    peak = _numbers(rows, "peak_tau")
    infeasible = _numbers(rows, "n_torque_infeasible") > 0
    ax = axes[1]
    if np.isfinite(peak).any():
        ax.semilogy(x[~infeasible], peak[~infeasible], "o", ms=4, color="tab:blue", label="all DK crossings torque-consistent")
        ax.semilogy(x[infeasible], peak[infeasible], "x", ms=5, color="tab:red", label="a torque-infeasible DK crossing")
        ax.legend(fontsize=7, loc="best")
    else:
        ax.text(0.5, 0.5, "no [dynamics] in the scenario", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel(column)
    units = list(dict.fromkeys(str(r["peak_tau_unit"]) for r in rows if r.get("peak_tau_unit")))
    unit = " or ".join(units) if units else "N m"
    word = "torque" if unit == "N m" else "force" if unit == "N" else "effort"
    ax.set_ylabel(f"peak |tau| over the run [{unit}]")
    ax.set_title(f"peak actuator {word}", fontsize=9)

    ax = axes[2]
    cond = _numbers(rows, "max_cond")
    ok = np.isfinite(cond)
    ax.semilogy(x[ok], cond[ok], "o", ms=4, color="tab:purple")
    ax.set_xlabel(column)
    ax.set_ylabel("max cond(Dx f) over the run")
    ax.set_title("closest approach to a DK singularity", fontsize=9)
    fig.suptitle(f"{sweep.name}: {len(rows)} runs", fontsize=11)
    fig.tight_layout()
    return save_figure(fig, file)
