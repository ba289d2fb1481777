"""scpm: parallel manipulators under the singularity-consistent (SC) parameterization.

Implements Nenchev, Bhattacharya and Uchiyama, "Dynamic Analysis of Parallel
Manipulators under the Singularity-Consistent Parameterization", Robotica 15(4),
375-384 (1997).

Units are SI throughout: lengths in m, angles in rad, time in s. Importing scpm
enables JAX's 64-bit mode (``jax_enable_x64``): every computation runs in float64,
because singularity analysis compares quantities that vanish to many digits.

Arrays along a trajectory are time-major: shape ``(n_samples, ...)``.
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from scpm.mechanisms import FiveBar, Mechanism  # noqa: E402
from scpm.paths import CustomPath, LinePath, Path  # noqa: E402
from scpm.sc import (  # noqa: E402
    Event,
    EventKind,
    NaturalMotion,
    SimulationResult,
    SpeedLaw,
    Status,
    augmented_jacobian,
    find_events,
    null_vector,
    null_vector_minors,
    simulate,
)
from scpm.io.scenario import Scenario, ScenarioError, load_scenario, run_scenario  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "CustomPath",
    "Event",
    "EventKind",
    "FiveBar",
    "LinePath",
    "Mechanism",
    "NaturalMotion",
    "Path",
    "Scenario",
    "ScenarioError",
    "SimulationResult",
    "SpeedLaw",
    "Status",
    "augmented_jacobian",
    "find_events",
    "load_scenario",
    "null_vector",
    "null_vector_minors",
    "run_scenario",
    "simulate",
]
