"""Wall time of a cold `scpm demo` process with a warm JAX compilation cache.

Each run is a fresh Python process (imports, tracing, cache loads, figure, files), the
way a user meets it; the first run fills the persistent compilation cache and is
reported separately.

    python benchmarks/demo_wall_time.py [--repeats 7]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time


def run_demo(out: str, env: dict) -> float:
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "scpm", "demo", "--out", out], check=True, capture_output=True, env=env)
    return time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as folder:
        env = dict(os.environ, SCPM_CACHE_DIR=os.path.join(folder, "cache"))
        first = run_demo(os.path.join(folder, "demo"), env)
        warm = [run_demo(os.path.join(folder, "demo"), env) for _ in range(args.repeats)]
    result = {"first_run_s": first, "warm_cache_median_s": statistics.median(warm), "warm_cache_runs_s": warm}
    print(f"first run (empty compilation cache): {first:.2f} s")
    print(
        f"warm cache, median of {args.repeats}: {result['warm_cache_median_s']:.2f} s "
        f"(min {min(warm):.2f}, max {max(warm):.2f}); target <= 3 s"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)


if __name__ == "__main__":
    main()
