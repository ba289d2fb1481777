"""scpm: parallel manipulators under the singularity-consistent (SC) parameterization.

Implements Nenchev, Bhattacharya and Uchiyama, "Dynamic Analysis of Parallel
Manipulators under the Singularity-Consistent Parameterization", Robotica 15(4),
375-384 (1997).

Units are SI throughout: lengths in m, angles in rad, time in s. Importing scpm
enables JAX's 64-bit mode (``jax_enable_x64``): every computation runs in float64,
because singularity analysis compares quantities that vanish to many digits.

Arrays along a trajectory are time-major: shape ``(n_samples, ...)``.

Importing scpm also raises XLA:CPU's small-while-loop threshold in ``XLA_FLAGS`` (unless
the variable already sets it), so that compiled integration loops run natively.
"""

import os as _os

# XLA:CPU compiles a while loop into one native function only when an iteration touches
# fewer bytes than this threshold (1 KiB by default); the SC integration loop needs more.
# Natively compiled, the RK4 loop runs ~10x faster (benchmarks/sc_rk4_vs_c.py). The flag
# is read when the backend starts, so it must be set before the first computation.
_SMALL_LOOP_FLAG = "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1048576"
if "xla_cpu_small_while_loop_byte_threshold" not in _os.environ.get("XLA_FLAGS", ""):
    _os.environ["XLA_FLAGS"] = (_os.environ.get("XLA_FLAGS", "") + " " + _SMALL_LOOP_FLAG).strip()

import jax as _jax  # noqa: E402

_jax.config.update("jax_enable_x64", True)

from scpm.io.scenario import load_scenario  # noqa: E402
from scpm.mechanisms import FiveBar, Mechanism, ThreeRRR  # noqa: E402
from scpm.paths import CustomPath, LinePath, Path  # noqa: E402
from scpm.pipeline import Scenario, ScenarioError, plan_scenario, run_scenario  # noqa: E402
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
    "ThreeRRR",
    "augmented_jacobian",
    "find_events",
    "load_scenario",
    "null_vector",
    "null_vector_minors",
    "plan_scenario",
    "run_scenario",
    "simulate",
]
