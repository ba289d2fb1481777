"""Benchmark: actuator torques along the demo trajectory, per state, against a 0.5 us target (issue 18).

The scenario is the bundled ``demo`` (five-bar a = l = m = 1 m, line path y = 1 m,
natural motion, 1001 samples; the paper's masses: 1 kg at the output point split
between the legs, 0.01 kg at each elbow, massless links, no gravity). After
compilation, with medians over ``--repeats`` runs, per state:

(a) ``trajectory_dynamics(..., derivatives="exact")`` end to end on the trajectory's q:
    passive-joint kinematics and accelerations by automatic differentiation
    (``chain_state``), then the reduced solve (17)-(20), in chunks of 4096 and 1024
    states (one state per natively compiled loop step, ``lax.scan``, each (cos, sin)
    evaluated once, ``trig_once``), with the copy back to NumPy (one allocation for
    all outputs);
(b) the reduced solve alone, ``jax.jit(jax.vmap(partial(reduced_dynamics, mech, params)))``,
    on joint states precomputed by ``jax.vmap(chain_state)``;
(c) the same at scale: the trajectory's q tiled to ``--batch`` states (default 100 000):
    (b), ``chain_state`` alone, both fused in one program, and (a).

A short profile follows at the big batch: the building blocks of the reduced solve
(the generalized forces of both legs by autodiff, the closure blocks by ``jacfwd``) and,
for comparison, the LAPACK routes (``jnp.linalg.svd``, ``jnp.linalg.solve``) that the
reduced solve avoids with the unrolled small-matrix routines of ``scpm._linalg``; the
count of LAPACK calls left in its lowered program closes it.

Optionally, when ``import pinocchio`` works (PyPI package ``pin``; not a dependency of
scpm), the same five-bar is built in Pinocchio (``benchmarks/pinocchio_model.py``: two
serial 2R chains from the base, half the output mass at each rod's tip, the closure by
multipliers: a 4x4 solve per state, independent of scpm's reduced equations) and
evaluated at scpm's joint states (``chain_state``). It is timed (i) as a Python loop
per state (``rnea`` + ``computeJointJacobians`` + ``getFrameJacobian`` x2; the 4x4
solves batched in NumPy after the loop) and (ii) batched (``rneaInParallel`` on one
thread, the tips' Jacobians in closed form and the solves in vectorized NumPy). The
torques must agree with scpm's to 1e-8 (relative, per state) where cond(D_x f) < 100;
``tests/dynamics/test_pinocchio.py`` asserts the same, tighter, for the five-bar and
the 3-RRR.

Head to head closes the run (with Pinocchio): for the five-bar (``demo``) and the 3-RRR
(``fig8``, the plate its own body), the trajectory's q tiled to ``--batch`` states,
scpm's ``trajectory_dynamics`` end to end (kinematics included) against Pinocchio's
batched route given scpm's joint states, in interleaved rounds; medians of the time per
state and of the per-round ratio Pinocchio / scpm, against the issue's targets: scpm
<= 0.5 us per state for the five-bar and >= 1.5x faster than Pinocchio for both.

Usage::

    python benchmarks/torques.py [--batch 100000] [--repeats 7] [--json out.json]
                                 [--pin CPU] [--no-pinocchio]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import sys
import time
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np

import scpm  # noqa: F401  (float64, XLA flags)
from scpm.dynamics.analysis import trajectory_dynamics
from scpm.dynamics.kinematics import chain_state, closure_partition
from scpm.dynamics.lagrangian import chain_energy, generalized_forces
from scpm.dynamics.reduced import reduced_dynamics
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario

TARGET_US = 0.5
"""Target cost of the torques at one state [us], the five-bar's (issue 18)."""

TARGET_SPEEDUP = 1.5
"""Target of Pinocchio's batched time / scpm's trajectory_dynamics time, per state, same states (issue 18)."""

HEAD_TO_HEAD = (("five_bar", "demo"), ("three_rrr", "fig8"))
"""(label, bundled scenario) of the head-to-head comparison with Pinocchio."""

REGULAR_COND = 100.0
"""cond(D_x f) below which scpm and Pinocchio torques are compared."""

AGREEMENT_TOL = 1e-8
"""Largest relative torque difference scpm vs Pinocchio at regular states."""

STATE_KEYS = ("x", "dx", "ddx", "phi", "dphi", "ddphi")


# -- timing helpers ---------------------------------------------------------------------
def time_fn(fn, repeats):
    """Seconds per call, ``repeats`` timed calls after one untimed (compile, warm-up) call."""
    t = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - t
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return times, first


def record(results, key, label, times, first, n_states):
    med = statistics.median(times)
    row = {
        "label": label,
        "n_states": n_states,
        "times_s": times,
        "median_s": med,
        "min_s": min(times),
        "first_call_s": first,
        "us_per_state": 1e6 * med / n_states,
        "min_us_per_state": 1e6 * min(times) / n_states,
    }
    row["meets_target"] = row["us_per_state"] <= TARGET_US
    results["timings"][key] = row
    return row


def print_table(rows, title):
    print(f"\n{title}")
    print(f"{'':<58}{'states':>8}{'median ms':>11}{'us/state':>10}{'min us':>9}{'target':>7}{'1st call s':>11}")
    print("-" * 114)
    for r in rows:
        print(
            f"{r['label']:<58}{r['n_states']:>8d}{1e3 * r['median_s']:>11.3f}{r['us_per_state']:>10.3f}"
            f"{r['min_us_per_state']:>9.3f}{'yes' if r['meets_target'] else 'no':>7}{r['first_call_s']:>11.2f}"
        )


def pinocchio_part(args, results, mech, params, states, tau_scpm, cond, us_reduced, us_big):
    """The torques of the five-bar's Pinocchio model at scpm's joint states: agreement and timings."""
    try:
        import pinocchio as pin
    except ImportError:
        print("\npinocchio not installed: skipped")
        results["pinocchio"] = {"installed": False}
        return True
    import pinocchio_model as pm  # imports pinocchio

    planar = pm.build_model(mech, params)
    model, tips = planar.model, planar.tips
    data = model.createData()
    q, v, a = pm.joint_arrays(planar, {k: np.asarray(u) for k, u in states.items()})
    n, nv = len(q), model.nv
    print(
        f"\npinocchio {pin.__version__}: {model.njoints - 1} joints (two 2R branches), nq = {model.nq}, "
        f"bodies {[round(model.inertias[j].mass, 6) for j in range(1, model.njoints)]} kg"
    )

    # cross-checks: computeFrameJacobian vs computeJointJacobians + getFrameJacobian, closed form
    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    c_pin = (
        pin.computeFrameJacobian(model, data, q[0], tips[0], rf)[:2]
        - pin.computeFrameJacobian(model, data, q[0], tips[1], rf)[:2]
    )
    jac_diff = float(np.max(np.abs(c_pin - pm.closure_jacobians(planar, q[:1])[0])))

    tau_loop = pm.inverse_dynamics_loop(planar, data, q, v, a)
    pool = pin.ModelPool(model, 1)
    qt, vt, at = (np.asfortranarray(u.T) for u in (q, v, a))
    d_out = np.asfortranarray(np.zeros((nv, n)))
    tau_batch = pm.inverse_dynamics_batched(planar, pool, qt, vt, at, d_out, q)

    regular = cond < REGULAR_COND
    err_loop, err_batch = pm.relative_error(tau_loop, tau_scpm), pm.relative_error(tau_batch, tau_scpm)
    max_loop, max_batch = float(np.max(err_loop[regular])), float(np.max(err_batch[regular]))
    agree = max(max_loop, max_batch) <= AGREEMENT_TOL
    print(f"tip Jacobians, Pinocchio vs closed form: max |diff| = {jac_diff:.2e}")
    print(
        f"torques vs scpm, {int(regular.sum())} of {n} states with cond(D_x f) < {REGULAR_COND:g}: "
        f"max relative difference {max_loop:.2e} (loop), {max_batch:.2e} (batched); "
        f"median {float(np.median(err_loop[regular])):.2e}  -> {'OK' if agree else 'FAIL'} (tol {AGREEMENT_TOL:g})"
    )
    print(f"  over all states (incl. near-singular, where (20) is damped): max {float(np.max(err_loop)):.2e}")

    rows = []
    times, first = time_fn(lambda: pm.inverse_dynamics_loop(planar, data, q, v, a), args.repeats)
    rows.append(record(results, "pin_loop", "Pinocchio, Python loop: rnea + 2 Jacobians, + solves", times, first, n))
    times, first = time_fn(lambda: [pin.rnea(model, data, q[j], v[j], a[j]) for j in range(n)], args.repeats)
    rows.append(record(results, "pin_rnea_loop", "Pinocchio, Python loop: rnea only", times, first, n))
    times, first = time_fn(lambda: pm.inverse_dynamics_batched(planar, pool, qt, vt, at, d_out, q), args.repeats)
    rows.append(record(results, "pin_batched", "Pinocchio batched: rneaInParallel(1) + NumPy closure", times, first, n))
    times, first = time_fn(lambda: pin.rneaInParallel(1, pool, qt, vt, at, d_out), args.repeats)
    rows.append(record(results, "pin_rnea_batched", "Pinocchio batched: rneaInParallel(1) only", times, first, n))

    big = args.batch
    reps = -(-big // n)
    q_b, v_b, a_b = (np.ascontiguousarray(np.tile(u, (reps, 1))[:big]) for u in (q, v, a))
    qt_b, vt_b, at_b = (np.asfortranarray(u.T) for u in (q_b, v_b, a_b))
    d_b = np.asfortranarray(np.zeros((nv, big)))
    times, first = time_fn(lambda: pm.inverse_dynamics_batched(planar, pool, qt_b, vt_b, at_b, d_b, q_b), args.repeats)
    rows.append(record(results, "pin_batched_big", "Pinocchio batched: rneaInParallel(1) + NumPy closure", times, first, big))
    times, first = time_fn(lambda: pin.rneaInParallel(1, pool, qt_b, vt_b, at_b, d_b), args.repeats)
    rows.append(record(results, "pin_rnea_batched_big", "Pinocchio batched: rneaInParallel(1) only", times, first, big))
    print_table(rows, "Pinocchio (same joint states, from scpm's chain_state)")

    t = results["timings"]
    ratios = {
        "scpm_reduced / pin_loop": us_reduced / t["pin_loop"]["us_per_state"],
        "scpm_reduced / pin_batched": us_reduced / t["pin_batched"]["us_per_state"],
        "scpm_reduced_big / pin_batched_big": us_big / t["pin_batched_big"]["us_per_state"],
        "scpm_reduced_big / pin_rnea_batched_big": us_big / t["pin_rnea_batched_big"]["us_per_state"],
        "scpm_trajectory / pin_batched": t["a_trajectory_dynamics"]["us_per_state"] / t["pin_batched"]["us_per_state"],
        "scpm_trajectory_big / pin_batched_big": t["c_trajectory_dynamics"]["us_per_state"]
        / t["pin_batched_big"]["us_per_state"],
    }
    print("\ntime ratio scpm / Pinocchio (per state, same joint states; < 1: scpm faster)")
    print(f"  scpm reduced, {n} states / Pinocchio Python loop           : {ratios['scpm_reduced / pin_loop']:8.3f}")
    print(f"  scpm reduced, {n} states / Pinocchio batched               : {ratios['scpm_reduced / pin_batched']:8.3f}")
    print(f"  scpm reduced, {big} states / Pinocchio batched            : {ratios['scpm_reduced_big / pin_batched_big']:8.3f}")
    print(
        f"  scpm reduced, {big} states / Pinocchio rneaInParallel only: {ratios['scpm_reduced_big / pin_rnea_batched_big']:8.3f}"
    )
    print("  (scpm end to end, kinematics included, against Pinocchio given the joint states:)")
    print(f"  scpm trajectory_dynamics, {n} states / Pinocchio batched   : {ratios['scpm_trajectory / pin_batched']:8.3f}")
    print(f"  scpm trajectory_dynamics, {big} states / Pinocchio batched: {ratios['scpm_trajectory_big / pin_batched_big']:8.3f}")
    results["pinocchio"] = {
        "installed": True,
        "version": pin.__version__,
        "tip_jacobian_max_abs_diff": jac_diff,
        "regular_states": int(regular.sum()),
        "max_rel_diff_loop": max_loop,
        "max_rel_diff_batched": max_batch,
        "max_rel_diff_all_states": float(np.max(err_loop)),
        "agree": agree,
        "ratios": ratios,
    }
    return agree


def head_to_head(args, results):
    """scpm's trajectory_dynamics against Pinocchio's batched route at ``--batch`` states, interleaved rounds."""
    import pinocchio as pin

    import pinocchio_model as pm

    rows, out, ok = [], {}, True
    for label, scenario in HEAD_TO_HEAD:
        sc = load_scenario(bundled_scenario(scenario))
        mech, params, path, law = sc.mechanism, sc.dynamics, sc.path, sc.law
        q_run = np.asarray(run_scenario(sc).q)
        q_big = np.ascontiguousarray(np.tile(q_run, (-(-args.batch // len(q_run)), 1))[: args.batch])
        n = len(q_big)
        planar = pm.build_model(mech, params)
        q, v, a = pm.joint_arrays(planar, pm.chain_states(mech, path, law, q_big))
        pool = pin.ModelPool(planar.model, 1)
        qt, vt, at = (np.asfortranarray(u.T) for u in (q, v, a))
        d_out = np.asfortranarray(np.zeros((planar.model.nv, n)))
        out_scpm = trajectory_dynamics(mech, params, path, law, q_big)  # compiles
        tau_pin = pm.inverse_dynamics_batched(planar, pool, qt, vt, at, d_out, q)
        regular = out_scpm["cond_dk"] < REGULAR_COND
        agreement = float(np.max(pm.relative_error(tau_pin, out_scpm["tau"])[regular]))
        ok = ok and agreement <= AGREEMENT_TOL
        t_scpm, t_pin, cpu_scpm, cpu_pin = [], [], [], []
        for _ in range(args.repeats):
            t, c = time.perf_counter(), time.process_time()
            trajectory_dynamics(mech, params, path, law, q_big)
            t_scpm.append(time.perf_counter() - t)
            cpu_scpm.append(time.process_time() - c)
            t, c = time.perf_counter(), time.process_time()
            pm.inverse_dynamics_batched(planar, pool, qt, vt, at, d_out, q)
            t_pin.append(time.perf_counter() - t)
            cpu_pin.append(time.process_time() - c)
        speedup = statistics.median(p / s for p, s in zip(t_pin, t_scpm))
        rows.append(record(results, f"h2h_scpm_{label}", f"{label}: scpm trajectory_dynamics, end to end", t_scpm, 0.0, n))
        rows.append(record(results, f"h2h_pin_{label}", f"{label}: Pinocchio batched, given the joint states", t_pin, 0.0, n))
        out[label] = {
            "states": n,
            "regular_states": int(regular.sum()),
            "max_rel_diff": agreement,
            "speedup": speedup,
            "scpm_us": rows[-2]["us_per_state"],
            "pinocchio_us": rows[-1]["us_per_state"],
            # CPU time of this process (all its threads): on a shared machine, wall time also
            # counts the time other processes hold the CPU
            "scpm_cpu_us": 1e6 * statistics.median(cpu_scpm) / n,
            "pinocchio_cpu_us": 1e6 * statistics.median(cpu_pin) / n,
            "cpu_speedup": statistics.median(p / s for p, s in zip(cpu_pin, cpu_scpm)),
        }
    print_table(rows, f"head to head, interleaved rounds (target column: <= {TARGET_US:g} us per state)")
    for label, r in out.items():
        met = r["speedup"] >= TARGET_SPEEDUP and (label != "five_bar" or r["scpm_us"] <= TARGET_US)
        r["target_met"] = met
        print(
            f"  {label}: Pinocchio / scpm per state = {r['speedup']:.2f} (median over rounds; target >= "
            f"{TARGET_SPEEDUP:g}{f', and scpm <= {TARGET_US:g} us' if label == 'five_bar' else ''}: "
            f"{'met' if met else 'NOT met'}); torques agree to {r['max_rel_diff']:.1e} at {r['regular_states']} "
            f"states with cond(D_x f) < {REGULAR_COND:g}"
        )
        print(
            f"    CPU time per state: scpm {r['scpm_cpu_us']:.3f} us, Pinocchio {r['pinocchio_cpu_us']:.3f} us, "
            f"ratio {r['cpu_speedup']:.2f}"
        )
    results["head_to_head"] = out
    return ok


# -- profile of the reduced solve ------------------------------------------------------
def profile(args, results, mech, params, states):
    """Per-state cost of the building blocks of reduced_dynamics at the big batch, and of the
    LAPACK routes (svd, solve) that its unrolled small-matrix solves replace."""
    n = len(states["x"])
    args_ = tuple(states[k] for k in STATE_KEYS)

    def forces(phi, dphi, ddphi):
        return jnp.stack(
            [
                generalized_forces(lambda u, du, i=i: chain_energy(mech, params, i, u, du), phi[i], dphi[i], ddphi[i])
                for i in range(mech.n)
            ]
        )

    def blocks(x, phi):
        return [closure_partition(mech, i, x, phi[i]) for i in range(mech.n)]

    f_forces = jax.jit(jax.vmap(forces))
    f_blocks = jax.jit(jax.vmap(blocks))
    parts = jax.block_until_ready(f_blocks(states["x"], states["phi"]))
    d_x_f_t = jnp.swapaxes(jnp.stack([p["j_xa"] for p in parts], axis=1), 1, 2)  # (N, n, n) = (D_x f)^T
    j_pp_t = jnp.swapaxes(parts[0]["J_pp"], 1, 2)
    rhs = jnp.ones((n, 1))
    f_svd = jax.jit(jnp.linalg.svd)
    f_solve = jax.jit(jnp.linalg.solve)
    f_div = jax.jit(lambda m, r: r / m[:, :, 0])
    reduced_tau = jax.jit(lambda *s: jax.vmap(partial(reduced_dynamics, mech, params))(*s)["tau"])

    rows = []
    for key, label, fn in [
        ("prof_reduced_tau", "reduced_dynamics, only tau kept (XLA drops the rest)", lambda: reduced_tau(*args_)),
        (
            "prof_forces",
            "generalized forces d_i of both legs (autodiff)",
            lambda: f_forces(states["phi"], states["dphi"], states["ddphi"]),
        ),
        ("prof_blocks", "closure blocks of both legs (jacfwd x2 each)", lambda: f_blocks(states["x"], states["phi"])),
        ("prof_svd", "LAPACK, not used: jnp.linalg.svd of (D_x f)^T, (N, 2, 2)", lambda: f_svd(d_x_f_t)),
        ("prof_solve", "LAPACK, not used: jnp.linalg.solve J_pp^T w, (N, 1, 1)", lambda: f_solve(j_pp_t, rhs[..., None])),
        ("prof_div", "the same 1x1 solve as a division", lambda: f_div(j_pp_t, rhs)),
    ]:
        times, first = time_fn(fn, args.repeats)
        rows.append(record(results, key, label, times, first, n))
    print_table(rows, f"profile of the reduced solve, {n} states (the solve runs twice per state, once per leg)")
    hlo = jax.jit(jax.vmap(partial(reduced_dynamics, mech, params))).lower(*args_).as_text()
    calls = re.findall(r"custom_call @(\w+)", hlo)
    counted = {c: calls.count(c) for c in sorted(set(calls))}
    results["reduced_custom_calls"] = counted
    print(
        f"LAPACK custom calls in the lowered reduced solve (XLA:CPU would loop over the batch, one call per "
        f"matrix, and they keep a lax.map loop from compiling natively; none expected): {counted}"
    )


# -- main -------------------------------------------------------------------------------
def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--batch", type=int, default=100_000, help="states in the big batch (default 100000)")
    ap.add_argument("--repeats", type=int, default=7, help="timed runs per measurement (default 7)")
    ap.add_argument("--json", metavar="PATH", help="also write the numbers to this JSON file")
    ap.add_argument("--pin", type=int, metavar="CPU", help="pin this process to one CPU before JAX starts")
    ap.add_argument("--no-pinocchio", action="store_true", help="skip the Pinocchio comparison")
    args = ap.parse_args(argv)
    if args.batch < 1 or args.repeats < 1:
        ap.error("--batch and --repeats must be >= 1")
    if args.pin is not None and os.sched_getaffinity(0) != {args.pin}:
        # Start afresh on that CPU: pinned after start-up, JAX's threads still share it
        # as if there were two cores (1.5-1.7 us per state against 0.96 with taskset).
        os.sched_setaffinity(0, {args.pin})
        os.execv(sys.executable, [sys.executable, *sys.argv])

    cpus = sorted(os.sched_getaffinity(0))
    print(
        f"jax {jax.__version__} ({jax.devices()[0].platform}), python {platform.python_version()}, "
        f"numpy {np.__version__}, {os.cpu_count()} cpus, affinity {cpus}; batch={args.batch}, repeats={args.repeats}"
    )
    t = time.perf_counter()
    sc = load_scenario(bundled_scenario("demo"))
    result = run_scenario(sc)
    print(
        f"demo scenario: {len(result.q)} states, simulated with torques in {time.perf_counter() - t:.1f} s (compilation included)"
    )
    mech, params, path, law = sc.mechanism, sc.dynamics, sc.path, sc.law
    q = np.asarray(result.q)
    n = len(q)
    results = {
        "jax_version": jax.__version__,
        "affinity": cpus,
        "n_states": n,
        "batch": args.batch,
        "repeats": args.repeats,
        "target_us_per_state": TARGET_US,
        "timings": {},
    }

    # (a) end to end
    out_a = trajectory_dynamics(mech, params, path, law, q)
    times, first = time_fn(lambda: trajectory_dynamics(mech, params, path, law, q), args.repeats)
    rows = [record(results, "a_trajectory_dynamics", "(a) trajectory_dynamics, exact, end to end", times, first, n)]

    # (b) the reduced solve from precomputed joint states
    states_fn = jax.jit(jax.vmap(partial(chain_state, mech, path, law)))
    reduced = jax.jit(jax.vmap(partial(reduced_dynamics, mech, params)))
    fused = jax.jit(lambda qq: reduced(*(lambda s: tuple(s[k] for k in STATE_KEYS))(states_fn(qq))))
    q_j = jnp.asarray(q)
    states = jax.block_until_ready(states_fn(q_j))
    s_args = tuple(states[k] for k in STATE_KEYS)
    out_b = jax.block_until_ready(reduced(*s_args))
    times, first = time_fn(lambda: reduced(*s_args), args.repeats)
    rows.append(record(results, "b_reduced", "(b) reduced_dynamics only (jit vmap), precomputed states", times, first, n))
    times, first = time_fn(lambda: states_fn(q_j), args.repeats)
    rows.append(record(results, "b_chain_state", "    chain_state only (jit vmap)", times, first, n))
    times, first = time_fn(lambda: fused(q_j), args.repeats)
    rows.append(record(results, "b_fused", "    chain_state + reduced_dynamics, one jit", times, first, n))

    tau_a, tau_b = out_a["tau"], np.asarray(out_b["tau"])
    cond = np.asarray(out_b["cond_dk"])
    diff_ab = float(np.max(np.abs(tau_a - tau_b)))
    diff_run = float(np.max(np.abs(tau_a - result.arrays["tau"])))

    # (c) at scale
    big = args.batch
    q_big = jnp.asarray(np.tile(q, (-(-big // n), 1))[:big])
    states_big = jax.block_until_ready(states_fn(q_big))
    sb_args = tuple(states_big[k] for k in STATE_KEYS)
    times, first = time_fn(lambda: reduced(*sb_args), args.repeats)
    rows.append(record(results, "c_reduced", "(c) reduced_dynamics only (jit vmap), precomputed states", times, first, big))
    times, first = time_fn(lambda: states_fn(q_big), args.repeats)
    rows.append(record(results, "c_chain_state", "    chain_state only (jit vmap)", times, first, big))
    times, first = time_fn(lambda: fused(q_big), args.repeats)
    rows.append(record(results, "c_fused", "    chain_state + reduced_dynamics, one jit", times, first, big))
    q_big_np = np.asarray(q_big)
    times, first = time_fn(lambda: trajectory_dynamics(mech, params, path, law, q_big_np), args.repeats)
    rows.append(record(results, "c_trajectory_dynamics", "    trajectory_dynamics, exact, end to end", times, first, big))

    print_table(rows, f"scpm torques (target <= {TARGET_US:g} us per state)")
    print(
        f"\ntau: (a) vs (b) max |diff| = {diff_ab:.2e} N m; (a) vs run_scenario's arrays: {diff_run:.2e} N m; "
        f"max |tau| = {float(np.max(np.abs(tau_a))):.3g} N m; {int((cond < REGULAR_COND).sum())} of {n} states "
        f"with cond(D_x f) < {REGULAR_COND:g}, max cond {float(np.max(cond)):.3g}"
    )
    results["tau_diff_a_vs_b"] = diff_ab
    results["tau_diff_a_vs_run_scenario"] = diff_run

    profile(args, results, mech, params, states_big)

    t = results["timings"]
    verdict = {
        "end_to_end_at_scale_us": t["c_fused"]["us_per_state"],
        "reduced_at_scale_us": t["c_reduced"]["us_per_state"],
        "trajectory_dynamics_us": t["a_trajectory_dynamics"]["us_per_state"],
        "trajectory_dynamics_big_us": t["c_trajectory_dynamics"]["us_per_state"],
    }
    verdict["target_met_reduced"] = verdict["reduced_at_scale_us"] <= TARGET_US
    verdict["target_met_end_to_end"] = verdict["end_to_end_at_scale_us"] <= TARGET_US
    # The target proper: torques over a whole trajectory, scpm's own route (a), end to end.
    verdict["target_met_trajectory"] = max(verdict["trajectory_dynamics_us"], verdict["trajectory_dynamics_big_us"]) <= TARGET_US
    results["verdict"] = verdict
    print(
        f"\ntarget <= {TARGET_US:g} us/state: trajectory_dynamics end to end {verdict['trajectory_dynamics_us']:.3f} us "
        f"on the demo ({n} states), {verdict['trajectory_dynamics_big_us']:.3f} us at {big} states "
        f"({'met' if verdict['target_met_trajectory'] else 'NOT met'}); jit-vmap routes: reduced solve at {big} states "
        f"{verdict['reduced_at_scale_us']:.3f} us ({'met' if verdict['target_met_reduced'] else 'NOT met'}), "
        f"chain_state + reduced {verdict['end_to_end_at_scale_us']:.3f} us "
        f"({'met' if verdict['target_met_end_to_end'] else 'NOT met'})"
    )

    ok = True
    if not args.no_pinocchio:
        ok = pinocchio_part(
            args, results, mech, params, states, tau_b, cond, t["b_reduced"]["us_per_state"], t["c_reduced"]["us_per_state"]
        )
        if results["pinocchio"]["installed"]:
            ok = head_to_head(args, results) and ok
    else:
        results["pinocchio"] = {"skipped": True}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
        print(f"wrote {args.json}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
