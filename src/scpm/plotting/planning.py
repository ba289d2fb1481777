"""The planning figure: the user's (natural) motion against the planned time law.

Four panels: |tau| (log) with the torque limit, the output speed |x'| and the rate b,
each against time for both motions, and |tau| on the 1e-4 s grids around each crossing
against the time from the crossing.
"""

from __future__ import annotations

from pathlib import Path as FilePath

import matplotlib.pyplot as plt
import numpy as np  # noqa: E402

from scpm.plotting.figures import save_figure  # noqa: E402

USER, PLANNED = "tab:red", "tab:blue"


def planning_figure(result, torque_limits, file: str | FilePath, *, title: str = "") -> FilePath:
    """Draw the overlay of ``result`` (a :class:`scpm.planner.PlanResult`) into ``file`` (PNG)."""
    user, planned = result.user, result.planned
    limit = float(np.min(torque_limits))
    fig, axes = plt.subplots(
        4, 1, figsize=(10, 11), gridspec_kw={"hspace": 0.45, "left": 0.09, "right": 0.97, "top": 0.94, "bottom": 0.05}
    )
    ax_tau, ax_speed, ax_b, ax_fine = axes

    tau_user = np.max(np.abs(user["tau"]), axis=1)
    tau_planned = np.max(np.abs(planned["tau"]), axis=1)
    floor = 1e-3
    ax_tau.semilogy(user.t, np.maximum(tau_user, floor), color=USER, label="natural (user's law): max_i |tau_i|")
    ax_tau.semilogy(planned.t, np.maximum(tau_planned, floor), color=PLANNED, label="planned: max_i |tau_i|")
    ax_tau.axhline(limit, color="k", ls="--", lw=0.8, label=f"limit {limit:g} N m")
    ax_tau.set_ylabel("|torque| [N m]")
    step = float(np.median(np.diff(user.t))) if len(user.t) > 1 else 0.0
    ax_tau.set_title(f"torque on the {step:g} s samples", fontsize=9)

    speed_user = np.linalg.norm(user["dx"], axis=1)
    speed_planned = np.linalg.norm(planned["dx"], axis=1)
    ax_speed.plot(user.t, speed_user, color=USER, label="natural")
    ax_speed.plot(planned.t, speed_planned, color=PLANNED, label="planned")
    ax_speed.set_ylabel("output speed |x'|\n[path units/s]")

    ax_b.plot(user.t, user["b"], color=USER, label="natural")
    ax_b.plot(planned.t, planned["b"], color=PLANNED, label="planned")
    ax_b.set_ylabel("rate b")
    ax_b.set_xlabel("time [s]")

    for fine, window in zip(result.fine, result.windows):
        for ax in (ax_tau, ax_speed, ax_b):
            ax.axvline(fine["crossing_user"], color=USER, lw=0.8, ls=":")
            ax.axvline(fine["crossing_planned"], color=PLANNED, lw=0.8, ls=":")
        ms = 1e3 * (fine["t_user"] - fine["crossing_user"])
        ax_fine.semilogy(ms, np.maximum(np.max(np.abs(fine["tau_user"]), axis=1), floor), color=USER, label="natural")
        ms = 1e3 * (fine["t_planned"] - fine["crossing_planned"])
        ax_fine.semilogy(
            ms,
            np.maximum(np.max(np.abs(fine["tau_planned"]), axis=1), floor),
            color=PLANNED,
            label=f"planned, crossing at {window.speed:.3g}/s (feasible {window.slowest:.3g} to {window.fastest:.3g}/s)",
        )
    ax_fine.axhline(limit, color="k", ls="--", lw=0.8, label=f"limit {limit:g} N m")
    ax_fine.set_xlabel("time from the DK crossing [ms] (1e-4 s grid)")
    ax_fine.set_ylabel("max_i |tau_i| [N m]")
    ax_fine.set_title("torque through the crossing", fontsize=9)
    for ax in axes:
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, lw=0.3, alpha=0.5)
    fig.suptitle(title or "planned time law", fontsize=11)
    return save_figure(fig, file)
