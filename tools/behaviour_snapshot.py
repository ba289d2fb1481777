"""Snapshot of what every bundled scenario computes, to show that a refactoring changed nothing.

    python tools/behaviour_snapshot.py write before.npz      # on one commit
    python tools/behaviour_snapshot.py write after.npz       # on another
    python tools/behaviour_snapshot.py compare before.npz after.npz

Per scenario: event times, kinds, sources, contacts, torque verdicts and their orders,
the torques at every sample and cond(D_x f). ``compare`` prints the largest differences and
exits non-zero if an event's kind, source, contact or verdict differs, or an event time or
a torque differs by more than 1e-12 (s; for torques relative to the run's torque scale, at
the samples with cond(D_x f) < 1e4, where torques are well-conditioned).
"""

from __future__ import annotations

import argparse
import json
import sys
import tomllib

import numpy as np

import scpm  # noqa: F401  (float64)
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario

SCENARIOS = sorted(
    file.stem for file in bundled_scenario("demo").parent.glob("*.toml") if tomllib.loads(file.read_text()).get("mechanism")
)
"""Every bundled scenario and plan file (not the sweep files, which have no [mechanism] table)."""
REGULAR_COND = 1e4
"""Torques are compared at samples with cond(D_x f) below this: nearer a DK singularity they are
ill-conditioned, and rounding differences grow with the condition number."""
TOLERANCE = 1e-12


def _snapshot(name: str) -> dict:
    result = run_scenario(load_scenario(bundled_scenario(name)))
    events = [
        {
            "t": e.t,
            "kind": e.kind.value,
            "source": e.source,
            "contact": e.contact,
            **{k: (e.to_dict()).get(k) for k in ("torque_verdict", "det_order", "numerator_order", "blowup_exponent")},
            "coefficient": e.to_dict().get("blowup_coefficient"),
        }
        for e in result.events
    ]
    arrays = result.arrays
    return {"events": json.dumps(events), "tau": arrays.get("tau", np.zeros((0,))), "cond": arrays.get("cond_dk", np.zeros((0,)))}


def write(file: str, names: list[str]) -> None:
    arrays = {}
    for name in names:
        snap = _snapshot(name)
        arrays[f"{name}/events"] = np.array(snap["events"])
        arrays[f"{name}/tau"] = snap["tau"]
        arrays[f"{name}/cond"] = snap["cond"]
        print(f"{name}: {len(json.loads(snap['events']))} events", flush=True)
    np.savez(file, **arrays)


def compare(a: str, b: str) -> int:
    before, after = np.load(a), np.load(b)
    worst = 0.0
    for key in sorted(set(before.files) & set(after.files)):
        name, what = key.split("/")
        if what == "events":
            ea, eb = json.loads(str(before[key])), json.loads(str(after[key]))
            measured = ("t", "coefficient")
            same = len(ea) == len(eb) and all(
                {k: v for k, v in x.items() if k not in measured} == {k: v for k, v in y.items() if k not in measured}
                for x, y in zip(ea, eb)
            )
            dt = max((abs(x["t"] - y["t"]) for x, y in zip(ea, eb)), default=0.0)
            worst = max(worst, dt if same else np.inf)
            # the blow-up coefficient C of |tau| ~ C |t - t*|^-k: a fit's figure, reported, not judged
            pairs = [(x.get("coefficient"), y.get("coefficient")) for x, y in zip(ea, eb)]
            dc = max((abs(u - v) / max(abs(u), abs(v)) for u, v in pairs if u and v), default=0.0)
            print(
                f"{name}: {len(ea)} vs {len(eb)} events, kinds/verdicts {'equal' if same else 'DIFFER'}, "
                f"max |dt| {dt:.1e} s, blow-up coefficients within {dc:.1e} (relative)"
            )
        elif what == "tau":
            ta, tb = before[key], after[key]
            if ta.shape != tb.shape:
                print(f"{name}: torque arrays of shapes {ta.shape} and {tb.shape}")
                worst = np.inf
                continue
            cond = before.get(f"{name}/cond")
            regular = np.ones(len(ta), bool) if cond is None or len(cond) != len(ta) else cond < REGULAR_COND
            scale = max(float(np.max(np.abs(ta[regular]), initial=0.0)), 1.0)
            diff = float(np.max(np.abs(ta - tb)[regular], initial=0.0)) / scale
            overall = float(np.max(np.abs(ta - tb), initial=0.0)) / max(float(np.max(np.abs(ta), initial=0.0)), 1.0)
            worst = max(worst, diff)
            print(
                f"{name}: torques differ by {diff:.1e} at the {np.count_nonzero(regular)} samples with cond < "
                f"{REGULAR_COND:g} (relative to their max |tau| = {scale:.3g}); by {overall:.1e} of max |tau| at all samples"
            )
    missing = set(before.files) ^ set(after.files)
    if missing:
        print(f"only in one snapshot: {sorted(missing)}")
    print(f"largest difference {worst:.1e} (tolerance {TOLERANCE:g})")
    return 0 if worst <= TOLERANCE and not missing else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    w = commands.add_parser("write")
    w.add_argument("file")
    w.add_argument("--scenarios", nargs="+", default=SCENARIOS)
    c = commands.add_parser("compare")
    c.add_argument("before")
    c.add_argument("after")
    args = parser.parse_args()
    if args.command == "write":
        write(args.file, args.scenarios)
        return 0
    return compare(args.before, args.after)


if __name__ == "__main__":
    sys.exit(main())
