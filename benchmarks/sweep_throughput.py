"""Benchmark: sweep throughput, five-bar trajectories x RK4 steps, events and torques included.

Target (issue 18): end-to-end steps/s >= 0.5 x the ceiling printed last, measured in the
same run; with ``--no-dynamics`` (no torques) against the RK4-only ceiling. Also printed:
the ratio to one trajectory of the C reference (``benchmarks/sc_rk4_vs_c.py``, imported,
not copied). The sweep is the demo scenario (a = l = m = 1 m, line y = 1 m,
10 s at 0.01 s, the paper's masses) over start points s in [-0.69, 0.69] and rates b,
chunks of ``--chunk`` runs; timed after compilation, per chunk:

* simulate: the compiled batch (RK4 loop, per-sample measures, torques at every
  sample, reductions), ``scpm.studies.batch.simulate_chunk``;
* events: candidate detection, location, classification and torque verdicts
  (``chunk_events``);
* end to end: ``compute_chunks`` with ``--workers`` threads, as ``scpm sweep --workers``
  runs them (set-up of the runs from the sweep file included).

The ceiling is that of any sweep built from scpm's compiled kernels: two cores at one
lane-step each per (RK4 step + one torque solve), both timed on one trajectory (the
torques over its 1e5 states, as ``benchmarks/torques.py`` times them), with perfect
scaling and free measures and events. It is timed right after each round's sweep (the
faster of two timings), and the last line is the median over rounds of the sweep's rate
over its round's ceiling: the machine's load, which changes over a run, bears on both. (Batching several
states per loop step does not lower that cost on XLA:CPU: 32 states per step took
1.7x longer per state than one, its sin, cos and atan2 being scalar libm calls.)

Usage::

    python benchmarks/sweep_throughput.py [--runs 10000] [--steps 1000] [--chunk 256] [--workers 2]
        [--rounds 5] [--no-dynamics] [--batching map|vmap]

``--batching`` chooses how the compiled programs map over runs and queries
(:mod:`scpm._batching`; by default ``map`` on a CPU, ``vmap`` on an accelerator), to time
one against the other on the backend JAX sees.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(__file__))

import jax
import numpy as np

import scpm  # noqa: F401
from sc_rk4_vs_c import CReference, setup
from scpm.io.sweep_file import parse_sweep
from scpm.pipeline.sweep import run_chunk
from scpm.pipeline.sweep_schedule import compute_chunks

TARGET = 0.5
"""End to end / ceiling, issue 18."""


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--chunk", type=int, default=256)
    ap.add_argument("--workers", type=int, default=2, help="chunks at once, in threads (compute_chunks)")
    ap.add_argument("--rounds", type=int, default=5, help="end-to-end sweeps timed; the median is reported")
    ap.add_argument("--no-dynamics", action="store_true", help="no [dynamics]: no torques, the RK4-only ceiling")
    ap.add_argument("--batching", choices=("map", "vmap"), help="lax.map or vmap over runs (default: by backend)")
    args = ap.parse_args(argv)
    if args.batching:
        os.environ["SCPM_BATCHING"] = args.batching  # read when the sweep's runs are set up
    print(f"backend {jax.default_backend()}, batching {args.batching or 'by backend'}")
    import tomllib

    from scpm.io.scenario import bundled_scenario

    base = tomllib.loads(bundled_scenario("demo").read_text())
    base["motion"]["duration"] = args.steps * 0.01
    if args.no_dynamics:
        del base["dynamics"]
    per_side = int(np.ceil(np.sqrt(args.runs)))
    sweep = parse_sweep(
        {
            "sweep": {"chunk": args.chunk},
            "scenario": base,
            "parameter": [
                {"key": "start.s", "range": [-0.69, 0.69], "count": per_side},
                {"key": "motion.b", "range": [0.8, 1.2], "count": int(np.ceil(args.runs / per_side))},
            ],
        }
    )
    sweep = type(sweep)(
        base=sweep.base,
        parameters=sweep.parameters,
        runs=sweep.runs[: args.runs],
        chunk=args.chunk,
        fingerprint=sweep.fingerprint,
        name="throughput",
    )
    started = time.perf_counter()
    run_chunk(sweep, 0)
    print(
        f"{len(sweep.runs)} runs x {args.steps} steps, chunks of {args.chunk}, {args.workers} worker threads; "
        f"first chunk with compilation {time.perf_counter() - started:.1f} s"
    )
    # The ceiling: what one lane-step must cost at least, whatever the batching. Each of
    # the target's steps needs an RK4 step and, with torques at every sample, one solve of
    # (17)-(20); both are timed on one trajectory, in the natively compiled loops that the
    # single-run pipeline uses (one state per loop step: XLA:CPU's code batched over states
    # was slower per state, its sin/cos/atan2 run as scalar libm calls), the torques over
    # n_rk4 states as benchmarks/torques.py times them. They are timed in every round, right
    # after its sweep, so that a change of the machine's load bears on both alike.
    from scpm.dynamics.analysis import inverse_dynamics_batch
    from scpm.sc.integrator import integrate

    mech, path, law, q0 = setup()
    n_rk4 = 100 * args.steps

    def rk4_run():
        return jax.block_until_ready(
            integrate(
                mech,
                path,
                law,
                q0,
                jax.numpy.asarray(0.01),
                n_steps=n_rk4,
                correction_iterations=1,
                stop_at_stationary=False,
            )
        )

    qs = rk4_run()[0]  # on the device: the compiled loop alone, no transfer
    params = mech.dynamic_parameters(output_mass=1.0, elbow_masses=[0.01, 0.01])  # the paper's masses

    def torques():
        return jax.block_until_ready(inverse_dynamics_batch(mech, params, path, law, qs))

    if not args.no_dynamics:
        torques()

    def ceiling() -> tuple[float, float, float]:
        """(steps/s on 2 cores, s per RK4 step, s per torque solve), each the faster of two timings."""
        rk4 = min(_timed(rk4_run) for _ in range(2)) / n_rk4
        tau = 0.0 if args.no_dynamics else min(_timed(torques) for _ in range(2)) / len(qs)
        return 2.0 / (rk4 + tau), rk4, tau

    times, ceilings = [], []
    for _ in range(args.rounds):
        started = time.perf_counter()
        rows = [r for _, chunk in compute_chunks(sweep, range(sweep.n_chunks), workers=args.workers) for r in chunk]
        times.append(time.perf_counter() - started)
        ceilings.append(ceiling())
    elapsed = statistics.median(times)
    steps = sum(r["n_samples"] - 1 for r in rows if r["status"] != "error")
    rate = steps / elapsed
    print(
        f"end to end (set-up, RK4, measures, torques at every sample, events, verdicts): median of {len(times)} "
        f"{elapsed:.2f} s (from {min(times):.2f} to {max(times):.2f}), "
        f"{rate:.3g} steps/s; {sum(r['status'] == 'error' for r in rows)} error rows, "
        f"{sum(r['n_events'] or 0 for r in rows if r['status'] != 'error')} events"
    )

    # Where the time goes: one chunk, split into its stages (same machine, same run).
    from scpm.studies import batch
    from scpm.studies import sweep_rows as sweep_module

    stages = {"simulate": [], "events": []}
    original_sim, original_events = batch.simulate_chunk, sweep_module.chunk_events

    def timed(name, fn):
        def call(*a, **k):
            t = time.perf_counter()
            out = fn(*a, **k)
            import jax

            jax.block_until_ready(out) if name == "simulate" else None
            stages[name].append(time.perf_counter() - t)
            return out

        return call

    sweep_module.simulate_chunk = timed("simulate", original_sim)
    sweep_module.chunk_events = timed("events", original_events)
    for _ in range(3):
        list(compute_chunks(sweep, [0]))
    sweep_module.simulate_chunk, sweep_module.chunk_events = original_sim, original_events
    chunk_steps = args.chunk * args.steps
    sim, ev = statistics.median(stages["simulate"]), statistics.median(stages["events"])
    print(f"one chunk, one thread: simulate {sim:.2f} s ({chunk_steps / sim:.3g} steps/s), events+verdicts {ev:.2f} s")

    with tempfile.TemporaryDirectory() as tmp:
        cref = CReference(tmp)
        c_times = [cref.run(mech, path, law, q0, args.steps * 100)[0] for _ in range(5)]
    c_rate = args.steps * 100 / statistics.median(c_times)
    print(f"C reference, one trajectory (RK4 + projection only): {c_rate:.3g} steps/s; sweep / C = {rate / c_rate:.2f}")
    ceiling_rate = statistics.median(c[0] for c in ceilings)
    rk4, tau = statistics.median(c[1] for c in ceilings), statistics.median(c[2] for c in ceilings)
    what = f"RK4 step {rk4 * 1e6:.3f} us" + ("" if args.no_dynamics else f" + torques {tau * 1e6:.3f} us per state")
    print(
        f"ceiling on 2 cores ({what}, perfect scaling, no measures, no events; timed after each sweep): "
        f"median {ceiling_rate:.3g} steps/s"
    )
    ratios = [steps / t / c[0] for t, c in zip(times, ceilings)]
    ratio = statistics.median(ratios)
    print(
        f"end to end / ceiling, per round: median {ratio:.2f} (from {min(ratios):.2f} to {max(ratios):.2f}; "
        f"target >= {TARGET}: {'met' if ratio >= TARGET else 'NOT met'})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
