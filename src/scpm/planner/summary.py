"""The planner's findings in words (the one-line reason of a plan) and as a JSON document."""

from __future__ import annotations

import numpy as np

from scpm.planner.results import PlanResult, WindowReport


def _feasible_range(report: WindowReport) -> str:
    speeds = report.speeds
    assert speeds is not None, "a feasible report has its scan"
    # a feasible end of the scanned range is a bound of the scan, not of the feasible set
    slow = f"{report.slowest:.3g}" if report.slowest > speeds[0] else f"<= {report.slowest:.3g} (scan end)"
    fast = f"{report.fastest:.3g}" if report.fastest < speeds[-1] else f">= {report.fastest:.3g} (scan end)"
    return f"{slow} to {fast}"


def plan_summary(reports: list[WindowReport]) -> str:
    """One line for a feasible plan: per crossing its speed, the feasible range, the user's speed and the peak."""
    return "; ".join(
        f"t = {r.event.t:.4f} s: crossing at {r.speed:.3g}/s (feasible {_feasible_range(r)}/s, user {r.user_speed:.3g}/s), "
        f"peak |tau|/limit {r.peak_ratio:.3g}"
        for r in reports
    )


def summary_document(result: PlanResult, scenario=None) -> dict:
    """The planner's findings as plain JSON types.

    Parameters
    ----------
    result : PlanResult
    scenario : optional
        Anything with ``torque_limits`` (a :class:`scpm.pipeline.Scenario`): the
        document then states the limits.

    Returns
    -------
    dict
        ``feasible``, ``reason``, ``windows`` (one dict per :class:`WindowReport`, with
        the fine-grid peaks where the plan has them) and, for a feasible plan,
        ``max_torque_planned`` [N m] and ``duration_planned`` [s].
    """
    windows = []
    for r in result.windows:
        windows.append(
            {
                "t_user": r.event.t,
                "kind": r.event.kind.value,
                "x": r.event.x.tolist(),
                "feasible": r.feasible,
                "reason": r.reason,
                "user_crossing_speed": r.user_speed,
                "slowest_feasible_crossing_speed": r.slowest,
                "fastest_feasible_crossing_speed": r.fastest,
                "crossing_speed": r.speed,
                "peak_torque_ratio": r.peak_ratio,
                "sigma_range": list(r.sigma_range),
                "traced_range": list(r.traced_range),
            }
        )
    doc = {"feasible": result.feasible, "reason": result.reason, "windows": windows}
    if scenario is not None:
        doc["torque_limits"] = np.asarray(scenario.torque_limits).tolist()
    for j, fine in enumerate(result.fine):
        windows[j]["t_planned"] = fine["crossing_planned"]
        windows[j]["fine_grid_max_torque_user"] = float(np.max(np.abs(fine["tau_user"])))
        windows[j]["fine_grid_max_torque_planned"] = float(np.max(np.abs(fine["tau_planned"])))
    if result.planned is not None:
        doc["max_torque_planned"] = float(np.max(np.abs(result.planned["tau"])))
        doc["duration_planned"] = float(result.planned.t[-1])
    return doc
