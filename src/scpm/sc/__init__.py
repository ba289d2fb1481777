"""The SC core: null-space function, time laws, compiled integrator and events."""

from scpm.sc.events import Event, EventKind, EventOptions, find_events
from scpm.sc.integrator import SimulationResult, Status, integrate, velocity
from scpm.sc.nullspace import augmented_jacobian, closure, null_vector, null_vector_minors
from scpm.sc.simulate import simulate
from scpm.sc.timelaw import NaturalMotion, SpeedLaw, TimeLaw

__all__ = [
    "Event",
    "EventKind",
    "EventOptions",
    "NaturalMotion",
    "SimulationResult",
    "SpeedLaw",
    "Status",
    "TimeLaw",
    "augmented_jacobian",
    "closure",
    "find_events",
    "integrate",
    "null_vector",
    "null_vector_minors",
    "simulate",
    "velocity",
]
