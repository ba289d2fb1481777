"""Benchmark: SC RK4 time per step and torque time per state of the robots built from legs, same run.

Models, each run as its bundled scenario or the class defaults would (``scpm.sc.integrator.integrate``
unchanged: RK4, one closure projection per step, the stationary check; torques by
``scpm.dynamics.analysis.inverse_dynamics_batch``, exact derivatives, the class's default dynamic
parameters, at ``--states`` samples of the RK4 run), timed after compilation:

* ``five_bar``: a = l = m = 1 m, line y = 1 m, s0 = -0.7, working modes (+1, -1), natural motion
  b = 1 (the paper's first example, as in benchmarks/sc_rk4_vs_c.py);
* ``three_rrr``: the paper's 3-RRR turning about its centre from phi = -60 degrees, working modes
  (+1, +1, +1), natural motion (fig8.toml);
* ``delta``: the default Delta on a vertical line through (0, 0, -0.7) m, elbows out, natural
  motion (delta_vertical.toml);
* ``hexa``: the default HEXA turning about the vertical through p = (0, 0, -0.45) m with a slow
  drift (so no stationary point stops it), elbows out, ``SpeedLaw`` (as benchmarks/hexa_steps.py);
* ``gough_stewart``: the default Gough-Stewart platform turning likewise about the vertical
  through p = (0, 0, 1) m (as its bundled scenario). Target: Gough-Stewart / HEXA per RK4 step
  <= 1.5 (issue 16).

``--against TREE`` runs the same models in the source tree TREE as well (``TREE/src`` first on
``PYTHONPATH``: another commit of scpm, e.g. ``git archive`` of one before a change), each tree in a
worker process of its own, and reports this tree / TREE per model and measure. Only what both
trees have is used: the classes' ``create()`` and ``dynamic_parameters()``, ``integrate``,
``start_state`` and ``inverse_dynamics_batch``.

The runs are interleaved, each round running every model (and, with ``--against``, both trees in
turn), so that load from other processes hits the sides of a comparison alike; the figures are
medians over the rounds of the time per step or state and of the ratio within a round (the
steadier figure on a shared machine). ``--pin CPU`` keeps the processes on one core.

Usage::

    python benchmarks/legs_rk4.py [--steps 20000] [--states 1024] [--repeats 7] [--models five_bar hexa ...]
                                  [--against TREE] [--pin CPU] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

MODELS = ("five_bar", "three_rrr", "delta", "hexa", "gough_stewart")
MEASURES = ("rk4_step", "torque_state")
TARGETS = {("gough_stewart", "hexa", "rk4_step"): 1.5}
"""(measured, baseline, measure): the target of measured / baseline (issue 16)."""


# -- one tree's models (imports scpm: runs in a worker, or in this process without --against) ----------
def _setup(names) -> dict:
    import jax.numpy as jnp
    import numpy as np

    import scpm
    from scpm.mechanisms import Delta, GoughStewart, Hexa
    from scpm.paths import PoseLinePath
    from scpm.sc.start import start_state

    natural = scpm.NaturalMotion.create(1.0)
    speed = scpm.SpeedLaw.create(speed=1.0, max_joint_speed=3.0)
    builders = {
        "five_bar": lambda: (scpm.FiveBar.create(), scpm.LinePath.create([0.0, 1.0], [1.0, 0.0]), natural, -0.7, (1, -1)),
        "three_rrr": lambda: (
            scpm.ThreeRRR.create(),
            scpm.LinePath.create([0.0, 0.0, -np.pi / 3], [0.0, 0.0, 1.0]),
            natural,
            0.0,
            [1] * 3,
        ),
        "delta": lambda: (Delta.create(), scpm.LinePath.create([0.0, 0.0, -0.7], [0.0, 0.0, 1.0]), natural, 0.0, [1] * 3),
        "hexa": lambda: (
            Hexa.create(),
            PoseLinePath.create([0.0, 0.0, -0.45], [0.0, 0.0, 0.0], [0.0, 0.0, 0.01], [0.0, 0.0, 1.0]),
            speed,
            0.0,
            [1] * 6,
        ),
        "gough_stewart": lambda: (
            GoughStewart.create(),
            PoseLinePath.create([0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.01], [0.0, 0.0, 1.0]),
            scpm.SpeedLaw.create(speed=1.0, max_joint_speed=0.5),
            0.0,
            None,
        ),
    }
    models = {}
    for name in names:
        mech, path, law, s0, mode = builders[name]()
        q0 = jnp.asarray(start_state(mech, path, s0, working_mode=mode))
        models[name] = {"mech": mech, "path": path, "law": law, "q0": q0, "params": mech.dynamic_parameters()}
    return models


def _rk4(model, steps: int):
    import jax
    import jax.numpy as jnp

    from scpm.sc.integrator import integrate

    qs, n_valid, _ = integrate(model["mech"], model["path"], model["law"], model["q0"], jnp.asarray(0.01), n_steps=steps)
    jax.block_until_ready(qs)
    return qs, int(n_valid)


def _torques(model):
    import jax

    from scpm.dynamics.analysis import inverse_dynamics_batch

    out = inverse_dynamics_batch(model["mech"], model["params"], model["path"], model["law"], model["states"])
    jax.block_until_ready(out)


class Local:
    """The models of the tree this process imports, timed in this process."""

    def __init__(self, names, steps: int, states: int):
        self.steps, self.models = steps, _setup(names)
        self.first = {}
        for name, model in self.models.items():  # compile (the same shapes as the timed runs)
            started = time.perf_counter()
            qs, n_valid = _rk4(model, steps)
            if n_valid != steps + 1:
                raise SystemExit(f"{name}: the integration stopped early ({n_valid} samples)")
            model["states"] = qs[:: max(1, steps // states)][:states]
            middle = time.perf_counter()
            _torques(model)
            self.first[name] = {"rk4_step": middle - started, "torque_state": time.perf_counter() - middle}
        self.states = states

    def time(self, name: str, measure: str) -> float:
        """Seconds per RK4 step or per torque state of one timed call."""
        model = self.models[name]
        started = time.perf_counter()
        if measure == "rk4_step":
            _rk4(model, self.steps)
            return (time.perf_counter() - started) / self.steps
        _torques(model)
        return (time.perf_counter() - started) / self.states


class Worker:
    """The models of another tree (or of this one), timed in a subprocess that runs ``--worker``."""

    def __init__(self, tree: Path | None, names, steps: int, states: int, pin: int | None):
        env = dict(os.environ)
        if tree is not None:
            env["PYTHONPATH"] = os.pathsep.join([str(tree / "src"), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
        command = [sys.executable, __file__, "--worker", "--steps", str(steps), "--states", str(states), "--models", *names]
        if pin is not None:
            command += ["--pin", str(pin)]
        self.process = subprocess.Popen(command, stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, text=True)
        ready = json.loads(self._line())
        self.first, self.where = ready["first"], ready["scpm"]

    def _line(self) -> str:
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        if not line:
            raise SystemExit(f"a worker ended early (exit status {self.process.wait()})")
        return line

    def time(self, name: str, measure: str) -> float:
        assert self.process.stdin is not None
        self.process.stdin.write(json.dumps([name, measure]) + "\n")
        self.process.stdin.flush()
        return float(self._line())

    def close(self) -> None:
        assert self.process.stdin is not None
        self.process.stdin.close()
        self.process.wait()


def _worker(args) -> None:
    import scpm

    local = Local(args.models, args.steps, args.states)
    print(json.dumps({"first": local.first, "scpm": scpm.__file__}), flush=True)
    for line in sys.stdin:
        name, measure = json.loads(line)
        print(local.time(name, measure), flush=True)


def _median_ratio(a: list[float], b: list[float]) -> float:
    return statistics.median(x / y for x, y in zip(a, b))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="RK4 steps per run (default 20000)")
    parser.add_argument("--states", type=int, default=1024, help="states per torque call (default 1024)")
    parser.add_argument("--repeats", type=int, default=7, help="interleaved rounds (default 7)")
    parser.add_argument("--models", nargs="+", choices=MODELS, default=list(MODELS))
    parser.add_argument("--against", type=Path, metavar="TREE", help="also time the models of this source tree")
    parser.add_argument("--pin", type=int, metavar="CPU", help="pin the processes to one CPU")
    parser.add_argument("--json", help="write the measurements here")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})
    if args.worker:
        _worker(args)
        return
    import jax

    sides: dict[str, Local | Worker]
    if args.against is None:
        sides = {"this": Local(args.models, args.steps, args.states)}
    else:
        sides = {
            "this": Worker(None, args.models, args.steps, args.states, args.pin),
            "against": Worker(args.against, args.models, args.steps, args.states, args.pin),
        }
    times = {side: {(m, k): [] for m in args.models for k in MEASURES} for side in sides}
    for round_ in range(args.repeats):
        for name in args.models:
            for measure in MEASURES:
                order = list(sides) if round_ % 2 == 0 else list(sides)[::-1]
                for side in order:
                    times[side][(name, measure)].append(sides[side].time(name, measure))
    for side in sides.values():
        if isinstance(side, Worker):
            side.close()
    print(
        f"jax {jax.__version__}, affinity {sorted(os.sched_getaffinity(0))}; {args.steps} steps, {args.states} states, {args.repeats} rounds"
    )
    for side, worker in sides.items():
        where = getattr(worker, "where", None)
        print(f"{side}{f' ({where})' if where else ''}:")
        for name in args.models:
            step, state = (statistics.median(times[side][(name, k)]) for k in MEASURES)
            first = worker.first[name]
            print(
                f"  {name:14s} {1e6 * step:9.3f} us/step  {1e6 * state:9.2f} us/state"
                f"  (first calls {first['rk4_step']:.1f} s, {first['torque_state']:.1f} s)"
            )
    ratios = {}
    for (measured, baseline, measure), target in TARGETS.items():
        if measured in args.models and baseline in args.models:
            ratio = _median_ratio(times["this"][(measured, measure)], times["this"][(baseline, measure)])
            verdict = "met" if ratio <= target else "NOT met"
            print(f"{measured} / {baseline}, {measure}: {ratio:.3f} per round, target <= {target}: {verdict}")
            ratios[f"{measured}/{baseline}/{measure}"] = ratio
    if "against" in sides:
        print(f"this tree / {args.against}, per round:")
        for name in args.models:
            row = {k: _median_ratio(times["this"][(name, k)], times["against"][(name, k)]) for k in MEASURES}
            print(f"  {name:14s} RK4 step {row['rk4_step']:.3f}   torques per state {row['torque_state']:.3f}")
            ratios.update({f"{name}/{k}": v for k, v in row.items()})
    if args.json:
        record = {side: {f"{m}/{k}": v for (m, k), v in t.items()} for side, t in times.items()}
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump({"args": {k: str(v) for k, v in vars(args).items()}, "seconds": record, "ratios": ratios}, handle, indent=2)


if __name__ == "__main__":
    main()
