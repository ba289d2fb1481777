"""Time laws that cross DK singularities with bounded torque (issue 5; see docs/planner.md)."""

from scpm.planner.plan import Limits, PlanOptions, PlanResult, WindowReport, plan_time_law
from scpm.planner.timelaw import PlannedLaw

__all__ = ["Limits", "PlanOptions", "PlanResult", "PlannedLaw", "WindowReport", "plan_time_law"]
