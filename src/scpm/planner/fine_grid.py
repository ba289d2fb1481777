"""Torques on a 1e-4 s grid around each crossing, for the user's and the planned motion.

The RK4 samples of a trajectory may straddle a crossing where the natural motion's
torque peaks; the dense output on a fine grid around it shows the peak, and shows that
the planned motion has none.
"""

from __future__ import annotations

import numpy as np

from scpm.dynamics.analysis import trajectory_dynamics
from scpm.planner.options import Limits, PlanOptions
from scpm.sc.events import Event
from scpm.sc.integrator import SimulationResult

FINE_STEP = 1e-4
"""Time step [s] of the grid on which torques are checked around each crossing."""


def torques_around_crossing(
    user: SimulationResult,
    planned: SimulationResult,
    user_law,
    planned_law,
    mech,
    params,
    path,
    event: Event,
    options: PlanOptions,
    correction_iterations: int,
) -> dict:
    """Torques on a :data:`FINE_STEP` grid of half-width ``options.fine_half_width`` around the crossing.

    The planned motion's crossing is its DK event nearest to the user's singular state
    (or the sample nearest to it, when it reports none there).

    Returns
    -------
    dict
        For ``name`` in ``user`` and ``planned``: ``t_name`` (K,) [s], ``tau_name``
        (K, n) [N m], ``q_name`` (K, n+1) and ``crossing_name`` (float) [s], the centre.
    """
    q_c = np.concatenate([[event.s], event.theta_a])
    distance = np.linalg.norm(planned.q - q_c, axis=1)
    k = int(np.argmin(distance))
    matches = [e for e in planned.events if e.source.is_dk and abs(e.t - planned.t[k]) <= 2 * (planned.t[1] - planned.t[0])]
    t_planned = matches[0].t if matches else float(planned.t[k])
    out = {}
    for name, result, law, centre in (("user", user, user_law, event.t), ("planned", planned, planned_law, t_planned)):
        times = centre + FINE_STEP * np.arange(
            -round(options.fine_half_width / FINE_STEP), round(options.fine_half_width / FINE_STEP) + 1
        )
        times = times[(times >= result.t[0]) & (times <= result.t[-1])]
        if result.sol is None:
            raise ValueError("the motion has fewer than two samples: no dense output to plan on")
        q = result.sol(times)
        dyn = trajectory_dynamics(mech, params, path, law, q)
        out[f"t_{name}"] = times
        out[f"tau_{name}"] = dyn["tau"]
        out[f"q_{name}"] = q
        out[f"crossing_{name}"] = centre
    return out


def planned_peak_ratio(planned: SimulationResult, fine: list[dict], limits: Limits) -> float:
    """max |tau_i| / limit_i of the planned motion, over its samples and every fine grid."""
    ratio = np.max(np.abs(planned["tau"]) / limits.torque)
    return max([ratio] + [np.max(np.abs(f["tau_planned"]) / limits.torque) for f in fine])
