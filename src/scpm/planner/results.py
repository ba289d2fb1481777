"""What the planner answers: one report per DK singularity and the plan as a whole."""

from __future__ import annotations

import dataclasses

import numpy as np

from scpm.planner.timelaw import PlannedLaw
from scpm.sc.events import Event
from scpm.sc.integrator import SimulationResult


@dataclasses.dataclass(frozen=True)
class WindowReport:
    """What the planner found at one DK singularity.

    Attributes
    ----------
    event : Event
        The singularity in the user's motion.
    feasible : bool
    reason : str
        Why not, when not feasible.
    user_speed : float
        The user's crossing speed |x'| [path units/s].
    slowest, fastest : float
        Slowest and fastest feasible crossing speeds on the scan (NaN when none).
    speed : float
        The chosen crossing speed (NaN when none).
    peak_ratio : float
        max |tau_i| / limit_i of the chosen law over the planned stretch.
    sigma_range : (float, float)
        The planned stretch [sigma_0, sigma_3] (the chosen blends' outer edges) in sigma
        (natural-motion time) from the singularity; the traced extent when not feasible.
    traced_range : (float, float)
        Extent of the traced path in sigma: the planned stretch lies inside it.
    speeds, ratios : ndarray
        The scanned crossing speeds and their peak torque ratios (inf where a speed
        limit fails, or where u = b^2 > 0 fails on the planned stretch of every blend
        offered for a side).
    """

    event: Event
    feasible: bool
    reason: str
    user_speed: float
    slowest: float = float("nan")
    fastest: float = float("nan")
    speed: float = float("nan")
    peak_ratio: float = float("nan")
    sigma_range: tuple[float, float] = (float("nan"), float("nan"))
    traced_range: tuple[float, float] = (float("nan"), float("nan"))
    speeds: np.ndarray | None = None
    ratios: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class PlanResult:
    """The planner's answer.

    Attributes
    ----------
    feasible : bool
        A time law within the limits was found and verified.
    reason : str
        One line: why not, when not feasible; a summary otherwise.
    user : SimulationResult
        The user's motion, with torques.
    planned : SimulationResult or None
        The planned motion, with torques (``None`` when infeasible).
    law : PlannedLaw or None
    windows : list of WindowReport
    fine : list of dict
        Per planned crossing: ``t_user``, ``tau_user``, ``q_user``, ``crossing_user`` and
        ``t_planned``, ``tau_planned``, ``q_planned``, ``crossing_planned``: the 1e-4 s
        grids around the crossing, time-major, and its time in each motion
        (:func:`scpm.planner.fine_grid.torques_around_crossing`).
    """

    feasible: bool
    reason: str
    user: SimulationResult
    planned: SimulationResult | None
    law: PlannedLaw | None
    windows: list
    fine: list
