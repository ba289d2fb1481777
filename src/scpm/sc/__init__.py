"""The SC core: null-space function, time laws, compiled integrator and events."""

from scpm.sc.dense import DenseOutput
from scpm.sc.events import Contact, Event, EventKind, EventOptions, EventSource, find_events
from scpm.sc.integrator import SimulationResult, Status, integrate, velocity
from scpm.sc.nullspace import augmented_jacobian, closure, null_vector, null_vector_minors
from scpm.sc.simulate import simulate
from scpm.sc.timelaw import NaturalMotion, SpeedLaw, TimeLaw

__all__ = [
    "Contact",
    "DenseOutput",
    "Event",
    "EventKind",
    "EventOptions",
    "EventSource",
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
