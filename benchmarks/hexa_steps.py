"""Benchmark: SC RK4 steps per second for HEXA, and HEXA / five-bar time per step, same run.

Both sides run ``scpm.sc.integrator.integrate`` unchanged (RK4, one closure projection
per step, the stationary check), timed after compilation, ``--repeats`` times each,
interleaved so that load from other processes hits both alike; medians are reported.

* five-bar: a = l = m = 1 m, line y = 1 m, s0 = -0.7, working modes (+1, -1), natural
  motion b = 1 (the paper's first example, as in benchmarks/sc_rk4_vs_c.py);
* HEXA: the default geometry, pose path rotating about the vertical through
  p = (0, 0, -0.45) m with a slow drift (so no stationary point stops it), elbows out,
  ``SpeedLaw`` (speed 1, max joint speed 3 rad/s), which keeps moving through the
  DK singularity.

Usage::

    python benchmarks/hexa_steps.py [--steps 100000] [--repeats 5] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import jax.numpy as jnp

import scpm
from scpm.mechanisms import Hexa
from scpm.paths import PoseLinePath
from scpm.sc.integrator import integrate
from scpm.sc.start import start_state


def _setup():
    five_bar = scpm.FiveBar.create()
    line = scpm.LinePath.create([0.0, 1.0], [1.0, 0.0])
    hexa = Hexa.create()
    rotation = PoseLinePath.create([0.0, 0.0, -0.45], [0.0, 0.0, 0.0], [0.0, 0.0, 0.01], [0.0, 0.0, 1.0])
    return {
        "five_bar": (five_bar, line, scpm.NaturalMotion.create(1.0), start_state(five_bar, line, -0.7, working_mode=(1, -1))),
        "hexa": (
            hexa,
            rotation,
            scpm.SpeedLaw.create(speed=1.0, max_joint_speed=3.0),
            start_state(hexa, rotation, 0.0, working_mode=[1] * 6),
        ),
    }


def _time(model, steps: int) -> tuple[float, int]:
    mech, path, law, q0 = model
    started = time.perf_counter()
    qs, n_valid, _ = integrate(mech, path, law, jnp.asarray(q0), jnp.asarray(0.01), n_steps=steps)
    qs.block_until_ready()
    return time.perf_counter() - started, int(n_valid)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", help="write the measurements here")
    args = parser.parse_args()
    models = _setup()
    for name, model in models.items():  # compile once per model (same shapes as the timed runs)
        _, n_valid = _time(model, args.steps)
        if n_valid != args.steps + 1:
            raise SystemExit(f"{name}: the integration stopped early ({n_valid} samples)")
    times = {name: [] for name in models}
    for _ in range(args.repeats):
        for name, model in models.items():
            times[name].append(_time(model, args.steps)[0])
    per_step = {name: statistics.median(v) / args.steps for name, v in times.items()}
    out = {
        "steps": args.steps,
        "repeats": args.repeats,
        "us_per_step": {k: 1e6 * v for k, v in per_step.items()},
        "steps_per_second": {k: 1.0 / v for k, v in per_step.items()},
        "hexa_over_five_bar": per_step["hexa"] / per_step["five_bar"],
        "all_seconds": times,
    }
    for name in models:
        print(f"{name:9s} {1e6 * per_step[name]:8.3f} us/step  {1.0 / per_step[name]:10.3e} steps/s  (median of {args.repeats})")
    print(f"HEXA / five-bar time per step: {out['hexa_over_five_bar']:.2f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(out, handle, indent=2)


if __name__ == "__main__":
    main()
