"""Benchmark: a 1000 x 1000 singularity map of the five-bar for one working mode.

Target: <= 0.5 s after compilation. The evaluation is one compiled program
(``scpm.studies.maps._grid_measures``: the grid is built inside it, the points are
evaluated by ``lax.map`` over vmapped blocks); timed end to end through the public
``singularity_map`` (including the copy of the grids to NumPy), median of ``--repeats``.

Usage::

    python benchmarks/map_grid.py [--resolution 1000] [--repeats 7] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np

import scpm
from scpm.studies.maps import singularity_map

TARGET_S = 0.5


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--resolution", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args(argv)
    mech = scpm.FiveBar.create(a=(1.0, 1.0), l=(1.0, 1.0), m=(1.0, 1.0))
    xs = np.linspace(-1.1, 1.1, args.resolution)
    ys = np.linspace(-1.8, 1.8, args.resolution)
    mode = np.array([[1, -1]])
    started = time.perf_counter()
    smap = singularity_map(mech, (xs, ys), modes=mode)
    first = time.perf_counter() - started
    times = []
    for _ in range(args.repeats):
        started = time.perf_counter()
        smap = singularity_map(mech, (xs, ys), modes=mode)
        times.append(time.perf_counter() - started)
    median = statistics.median(times)
    points = args.resolution**2
    print(f"{args.resolution} x {args.resolution} map, one working mode: first call (with compilation) {first:.2f} s")
    print(
        f"after compilation: median {median:.3f} s, min {min(times):.3f} s over {args.repeats} runs "
        f"({1e9 * median / points:.0f} ns per point); reachable {100 * smap['reachable'].mean():.1f} %"
    )
    ok = median <= TARGET_S
    print(f"target <= {TARGET_S} s: {'met' if ok else 'NOT met'}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(
                {"resolution": args.resolution, "first_s": first, "times_s": times, "median_s": median, "target_s": TARGET_S},
                fh,
                indent=2,
            )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
