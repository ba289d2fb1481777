"""Peak resident memory of `scpm simulate` on a long five-bar run, with and without torques.

The bundled demo scenario with its duration raised (10 000 s at 0.01 s: 1e6 samples),
once as it is ([dynamics]: torques and verdicts) and once without its [dynamics]
section. Each run is a fresh ``python -m scpm simulate`` process; its peak resident set
size comes from the kernel (``os.wait4``). Issue 17 asks for under 500 MB for both: the
samples go to the files block by block. Such a run ends "inaccurate" (exit 1): its error
estimate over 10 000 s is above the tolerance, which does not matter here.

    python benchmarks/peak_memory.py [--duration 10000] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from scpm.io.scenario import bundled_scenario

LIMIT_MB = 500.0
"""Issue 17's bound on a 1e6-sample run's peak resident memory [MB]."""


def scenario_files(folder: Path, duration: float) -> dict[str, Path]:
    """The demo scenario over ``duration`` seconds, with and without [dynamics]: name -> file."""
    text = bundled_scenario("demo").read_text(encoding="utf-8")
    text, found = re.subn(r"(?m)^duration = .*$", f"duration = {duration!r}", text)
    if found != 1:
        raise SystemExit("the demo scenario has no single 'duration = ...' line")
    files = {"with dynamics": folder / "long.toml", "without dynamics": folder / "long_nodyn.toml"}
    files["with dynamics"].write_text(text, encoding="utf-8")
    files["without dynamics"].write_text(text.split("[dynamics]")[0], encoding="utf-8")
    return files


def peak_of_run(scenario: Path, out: Path) -> dict:
    """Run ``scpm simulate scenario --out out``: its exit code, wall time [s] and peak RSS [MB]."""
    started = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "scpm", "simulate", str(scenario), "--out", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)  # reaped here: Popen must not wait again
    return {
        "exit_code": proc.returncode,
        "wall_s": time.perf_counter() - started,
        "peak_rss_mb": usage.ru_maxrss / 1024.0,  # ru_maxrss is in kB on Linux
        "bytes_written": sum(f.stat().st_size for f in out.iterdir()) if out.is_dir() else 0,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10000.0, help="simulated time [s] (0.01 s steps)")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    args = parser.parse_args()

    results = {}
    with tempfile.TemporaryDirectory() as folder:
        for name, scenario in scenario_files(Path(folder), args.duration).items():
            result = peak_of_run(scenario, Path(folder) / scenario.stem)
            results[name] = result
            verdict = "within" if result["peak_rss_mb"] < LIMIT_MB else "OVER"
            print(
                f"{name}: peak RSS {result['peak_rss_mb']:.0f} MB ({verdict} {LIMIT_MB:.0f} MB), "
                f"{result['wall_s']:.1f} s, exit {result['exit_code']}, {result['bytes_written'] / 2**20:.0f} MB written"
            )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)


if __name__ == "__main__":
    main()
