"""Cost of the torque verdicts of a run, warm (programs compiled), against the rest of the run.

The verdicts of all DK events of the demo (the paper's first five-bar, 10 s at 0.01 s)
are decided from the exact limit at each singular instant; the target is <= 0.2 s warm.
Times are medians of ``--repeats`` calls in one process, after one warm-up call.

    python benchmarks/verdicts.py [--scenario demo] [--repeats 21]
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import scpm  # noqa: F401  (float64)
from scpm.dynamics.analysis import torque_verdicts, trajectory_dynamics
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario

TARGET_S = 0.2


def _median(func, repeats: int) -> float:
    func()
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        func()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="demo")
    parser.add_argument("--repeats", type=int, default=21)
    args = parser.parse_args()
    sc = load_scenario(bundled_scenario(args.scenario))

    kinematic = dataclasses.replace(sc, dynamics=None)  # the scenario's simulation, events, no torques

    def run():
        return run_scenario(kinematic)

    result = run()
    dk = sum(e.source in ("dk", "dk+ik") for e in result.events)
    simulation = _median(run, args.repeats)
    torques = _median(lambda: trajectory_dynamics(sc.mechanism, sc.dynamics, sc.path, sc.law, result.q), args.repeats)
    verdicts = _median(lambda: torque_verdicts(sc.mechanism, sc.dynamics, sc.path, sc.law, result), args.repeats)
    print(f"{args.scenario}: {len(result.t)} samples, {len(result.events)} events, {dk} DK events")
    print(f"  simulation with events (median of {args.repeats}): {simulation * 1e3:.1f} ms")
    print(f"  torques at every sample:                 {torques * 1e3:.1f} ms")
    print(
        f"  torque verdicts of all DK events:        {verdicts * 1e3:.1f} ms "
        f"({verdicts / max(dk, 1) * 1e3:.2f} ms per event); target <= {TARGET_S:g} s: "
        f"{'met' if verdicts <= TARGET_S else 'NOT met'}"
    )


if __name__ == "__main__":
    main()
