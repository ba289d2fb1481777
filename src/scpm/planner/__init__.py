"""Time laws that cross DK singularities with bounded torque (issue 5; see docs/planner.md).

``plan_time_law`` (``scpm.planner.plan``) is the entry point; the modules beside it
hold its steps: ``motion`` (the user's motion as measured), ``window`` with ``tracing``
and ``consistency_ode`` (the traced path and the consistency ODE around each DK
event), ``crossing_speeds`` (the scan over crossing speeds and blends), ``crossing``
(one planned crossing), ``assembly`` (the planned law and its motion), ``fine_grid``
(torques on the 1e-4 s grid around crossings), ``summary`` (the findings in words and
as JSON), ``verify`` (the independent forward-dynamics checks), ``options`` and
``results`` (what it takes and returns).
"""

from scpm.planner.options import Limits, PlanOptions
from scpm.planner.plan import plan_time_law
from scpm.planner.results import PlanResult, WindowReport
from scpm.planner.summary import summary_document
from scpm.planner.timelaw import PlannedLaw
from scpm.planner.verify import CrossingCheck, verify_plan

__all__ = [
    "CrossingCheck",
    "Limits",
    "PlanOptions",
    "PlanResult",
    "PlannedLaw",
    "WindowReport",
    "plan_time_law",
    "summary_document",
    "verify_plan",
]
