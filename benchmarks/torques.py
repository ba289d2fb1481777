"""Benchmark: actuator torques along the demo trajectory, per state, against a 1 us target.

The scenario is the bundled ``demo`` (five-bar a = l = m = 1 m, line path y = 1 m,
natural motion, 1001 samples; the paper's masses: 1 kg at the output point split
between the legs, 0.01 kg at each elbow, massless links, no gravity). After
compilation, with medians over ``--repeats`` runs, per state:

(a) ``trajectory_dynamics(..., derivatives="exact")`` end to end on the trajectory's q:
    passive-joint kinematics and accelerations by automatic differentiation
    (``chain_state``), then the reduced solve (17)-(20), in chunks of 4096 and 1024
    states (one state per natively compiled loop step, ``lax.map``, XLA's fusion pass
    off for the five-bar), with the copy back to NumPy;
(b) the reduced solve alone, ``jax.jit(jax.vmap(partial(reduced_dynamics, mech, params)))``,
    on joint states precomputed by ``jax.vmap(chain_state)``;
(c) the same at scale: the trajectory's q tiled to ``--batch`` states (default 100 000):
    (b), ``chain_state`` alone, both fused in one program, and (a).

A short profile follows at the big batch: the building blocks of the reduced solve
(the generalized forces of both legs by autodiff, the closure blocks by ``jacfwd``,
the 2x2 SVD and the 1x1 solves, which XLA:CPU runs as LAPACK calls, one per matrix),
and a what-if section: benchmark-local re-implementations of the same equations (not
scpm's code) with the 2x2 SVD in closed form and the 1x1 solves as divisions, batched by
``vmap`` and run one state per native loop step by ``lax.map``, checked against scpm.

Optionally, when ``import pinocchio`` works (PyPI package ``pin``; not a dependency of
scpm), the same five-bar is built as two serial 2R chains in one Pinocchio model (two
branches from the base): the elbow point mass on the arm, half the output mass at each
rod's end, massless links, no gravity. The torques come from Pinocchio's ``rnea``
for the open chains, d = M(phi) phi'' + c, and the closure projection
d = S tau + C^T lambda, with C = [J_tip1, -J_tip2] the tips' xy Jacobians and S the
selection of the two actuated joints: a 4x4 solve per state, independent of scpm's
reduced equations. Joint states (phi, phi', phi'') are scpm's ``chain_state``. It is
timed (i) as a Python loop per state (``rnea`` + ``computeJointJacobians`` +
``getFrameJacobian`` x2; the 4x4 solves batched in NumPy after the loop) and (ii) batched
(``rneaInParallel`` on one thread, the tips' Jacobians in closed form and the solves in
vectorized NumPy). The torques must agree with scpm's to 1e-8 (relative, per state)
where cond(D_x f) < 100.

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
from scpm.dynamics.kinematics import chain_state, closure_partition, joint_coordinates
from scpm.dynamics.lagrangian import chain_energy, generalized_forces
from scpm.dynamics.reduced import RCOND, reduced_dynamics
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario
from scpm.sc.integrator import velocity

TARGET_US = 1.0
"""Target cost of the torques at one state [us]."""

REGULAR_COND = 100.0
"""cond(D_x f) below which scpm and Pinocchio torques are compared."""

AGREEMENT_TOL = 1e-8
"""Largest relative torque difference scpm vs Pinocchio at regular states."""

SLOW_STATES = 10_000
"""States for the slowest what-if row."""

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
    print(f"{'':<58}{'states':>8}{'median ms':>11}{'us/state':>10}{'min us':>9}{'<=1us':>7}{'1st call s':>11}")
    print("-" * 114)
    for r in rows:
        print(
            f"{r['label']:<58}{r['n_states']:>8d}{1e3 * r['median_s']:>11.3f}{r['us_per_state']:>10.3f}"
            f"{r['min_us_per_state']:>9.3f}{'yes' if r['meets_target'] else 'no':>7}{r['first_call_s']:>11.2f}"
        )


# -- Pinocchio model of the same five-bar ------------------------------------------------
def pinocchio_model(pin, mech, params):
    """Two serial 2R chains (two branches from the base), bodies from scpm's parameters."""
    if not params.planar or not params.distribute_output:
        raise ValueError("the Pinocchio model covers planar mechanisms with a distributed output")
    a, l, m = (np.asarray(v) for v in (mech.a, mech.l, mech.m))
    base = [np.array([a[0], 0.0, 0.0]), np.array([-a[1], 0.0, 0.0])]
    chains = params.chains
    mass, offset, inertia = (np.asarray(v) for v in (chains.mass, chains.offset, chains.inertia))
    out_share = float(np.asarray(params.output.mass)) / mech.n
    if float(np.asarray(params.output.inertia)) != 0.0 or np.any(np.asarray(params.output.offset) != 0.0):
        raise ValueError("the Pinocchio model takes a point output body")
    model = pin.Model()
    tips = []
    for i in range(mech.n):
        j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3(np.eye(3), base[i]), f"arm{i + 1}")
        j2 = model.addJoint(j1, pin.JointModelRZ(), pin.SE3(np.eye(3), np.array([l[i], 0.0, 0.0])), f"rod{i + 1}")
        joints = (j1, j2)
        for b, link in enumerate(chains.link):
            if mass[i, b] == 0.0 and inertia[i, b] == 0.0:
                continue
            lever = np.array([offset[i, b, 0], offset[i, b, 1], 0.0])
            body = pin.Inertia(float(mass[i, b]), lever, np.diag([0.0, 0.0, float(inertia[i, b])]))
            model.appendBodyToJoint(joints[link], body, pin.SE3.Identity())
        tip = pin.SE3(np.eye(3), np.array([m[i], 0.0, 0.0]))
        model.appendBodyToJoint(j2, pin.Inertia(out_share, tip.translation, np.zeros((3, 3))), pin.SE3.Identity())
        tips.append(model.addFrame(pin.Frame(f"tip{i + 1}", j2, tip, pin.FrameType.OP_FRAME)))
    g = np.asarray(params.gravity)
    model.gravity = pin.Motion(np.array([g[0], g[1], 0.0]), np.zeros(3))
    return model, tips


SELECT = np.zeros((4, 2))
SELECT[0, 0] = SELECT[2, 1] = 1.0  # actuated joints: the arms, q = [th_a1, th_p1, th_a2, th_p2]


def closure_solve(d, c):
    """tau from d = S tau + C^T lambda; d (N, 4), C (N, 2, 4)."""
    lhs = np.concatenate([np.broadcast_to(SELECT, (len(d), 4, 2)), np.swapaxes(c, 1, 2)], axis=2)
    return np.linalg.solve(lhs, d[..., None])[:, :2, 0]


def pinocchio_loop(pin, model, data, tips, q, v, a):
    """Per state from Python: rnea, joint Jacobians, the two tips' Jacobians; then the solves."""
    n = len(q)
    d = np.empty((n, 4))
    c = np.empty((n, 2, 4))
    rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for j in range(n):
        d[j] = pin.rnea(model, data, q[j], v[j], a[j])
        pin.computeJointJacobians(model, data, q[j])
        c[j] = pin.getFrameJacobian(model, data, tips[0], rf)[:2] - pin.getFrameJacobian(model, data, tips[1], rf)[:2]
    return closure_solve(d, c)


def tip_jacobians(mech, q):
    """Closed-form xy Jacobians of the two rod tips, C = [J_tip1, -J_tip2], (N, 2, 4)."""
    l, m = np.asarray(mech.l), np.asarray(mech.m)
    c = np.zeros((len(q), 2, 4))
    for i, sign in ((0, 1.0), (1, -1.0)):
        t1, t12 = q[:, 2 * i], q[:, 2 * i] + q[:, 2 * i + 1]
        c[:, 0, 2 * i] = sign * (-l[i] * np.sin(t1) - m[i] * np.sin(t12))
        c[:, 1, 2 * i] = sign * (l[i] * np.cos(t1) + m[i] * np.cos(t12))
        c[:, 0, 2 * i + 1] = sign * (-m[i] * np.sin(t12))
        c[:, 1, 2 * i + 1] = sign * (m[i] * np.cos(t12))
    return c


def pinocchio_batched(pin, pool, mech, qt, vt, at, d_out, q):
    """rneaInParallel (one thread) on (4, N) arrays, closed-form tip Jacobians, vectorized solves."""
    pin.rneaInParallel(1, pool, qt, vt, at, d_out)
    return closure_solve(d_out.T, tip_jacobians(mech, q))


def relative_error(tau, ref):
    return np.linalg.norm(tau - ref, axis=1) / np.maximum(np.linalg.norm(ref, axis=1), np.finfo(float).tiny)


def pinocchio_part(args, results, mech, params, states, tau_scpm, cond, us_reduced, us_big):
    try:
        import pinocchio as pin
    except ImportError:
        print("\npinocchio not installed: skipped")
        results["pinocchio"] = {"installed": False}
        return True
    model, tips = pinocchio_model(pin, mech, params)
    data = model.createData()
    q = np.ascontiguousarray(np.asarray(states["phi"]).reshape(-1, 4))
    v = np.ascontiguousarray(np.asarray(states["dphi"]).reshape(-1, 4))
    a = np.ascontiguousarray(np.asarray(states["ddphi"]).reshape(-1, 4))
    n = len(q)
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
    jac_diff = float(np.max(np.abs(c_pin - tip_jacobians(mech, q[:1])[0])))

    tau_loop = pinocchio_loop(pin, model, data, tips, q, v, a)
    pool = pin.ModelPool(model, 1)
    qt, vt, at = (np.asfortranarray(u.T) for u in (q, v, a))
    d_out = np.asfortranarray(np.zeros((4, n)))
    tau_batch = pinocchio_batched(pin, pool, mech, qt, vt, at, d_out, q)

    regular = cond < REGULAR_COND
    err_loop, err_batch = relative_error(tau_loop, tau_scpm), relative_error(tau_batch, tau_scpm)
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
    times, first = time_fn(lambda: pinocchio_loop(pin, model, data, tips, q, v, a), args.repeats)
    rows.append(record(results, "pin_loop", "Pinocchio, Python loop: rnea + 2 Jacobians, + solves", times, first, n))
    times, first = time_fn(lambda: [pin.rnea(model, data, q[j], v[j], a[j]) for j in range(n)], args.repeats)
    rows.append(record(results, "pin_rnea_loop", "Pinocchio, Python loop: rnea only", times, first, n))
    times, first = time_fn(lambda: pinocchio_batched(pin, pool, mech, qt, vt, at, d_out, q), args.repeats)
    rows.append(record(results, "pin_batched", "Pinocchio batched: rneaInParallel(1) + NumPy closure", times, first, n))
    times, first = time_fn(lambda: pin.rneaInParallel(1, pool, qt, vt, at, d_out), args.repeats)
    rows.append(record(results, "pin_rnea_batched", "Pinocchio batched: rneaInParallel(1) only", times, first, n))

    big = args.batch
    reps = -(-big // n)
    q_b, v_b, a_b = (np.ascontiguousarray(np.tile(u, (reps, 1))[:big]) for u in (q, v, a))
    qt_b, vt_b, at_b = (np.asfortranarray(u.T) for u in (q_b, v_b, a_b))
    d_b = np.asfortranarray(np.zeros((4, big)))
    times, first = time_fn(lambda: pinocchio_batched(pin, pool, mech, qt_b, vt_b, at_b, d_b, q_b), args.repeats)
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


# -- profile of the reduced solve ------------------------------------------------------
def profile(args, results, mech, params, states):
    """Per-state cost of the building blocks of reduced_dynamics at the big batch."""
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
        ("prof_svd", "jnp.linalg.svd of (D_x f)^T, (N, 2, 2)", lambda: f_svd(d_x_f_t)),
        ("prof_solve", "jnp.linalg.solve J_pp^T w = d_p, (N, 1, 1), one leg", lambda: f_solve(j_pp_t, rhs[..., None])),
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
        f"LAPACK custom calls in the lowered reduced solve (XLA:CPU loops over the batch, one call per "
        f"matrix; they also keep a lax.map loop from compiling natively): {counted}"
    )


# -- what-if: the same equations with tiny closed-form linear algebra (benchmark-local) --
# Not scpm's code: re-implementations of chain_state and reduced_dynamics (tau only) for
# n = 2, k = 2, with the 1x1 solves as divisions and the 2x2 SVD of (D_x f)^T in closed
# form, so that no LAPACK call is left and XLA:CPU can run one state per native loop
# iteration (lax.map), as scpm's own integrator does with ``solve_spd``.
def _svd2(a):
    """a = U diag(s) Vt for a 2x2 matrix, U and Vt rotations, s[1] signed; s[1] = det / s[0]."""
    e, f = 0.5 * (a[0, 0] + a[1, 1]), 0.5 * (a[0, 0] - a[1, 1])
    g, h = 0.5 * (a[1, 0] + a[0, 1]), 0.5 * (a[1, 0] - a[0, 1])
    s0 = jnp.hypot(e, h) + jnp.hypot(f, g)
    s1 = (a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]) / jnp.maximum(s0, jnp.finfo(a.dtype).tiny)
    a1, a2 = jnp.arctan2(g, f), jnp.arctan2(h, e)
    th, ph = 0.5 * (a2 - a1), 0.5 * (a2 + a1)

    def rot(t):
        c, sn = jnp.cos(t), jnp.sin(t)
        return jnp.stack([jnp.stack([c, -sn]), jnp.stack([sn, c])])

    return rot(ph), jnp.stack([s0, s1]), rot(th)


def _solve_small(m, r):
    return r / m[0, 0] if m.shape == (1, 1) else jnp.linalg.solve(m, r)


def tau_closed_form(mech, params, x, dx, ddx, phi, dphi, ddphi):
    """reduced_dynamics' tau, (17)-(20), distributed output, with _svd2 and divisions."""
    d_a, j_aa, rows, h = [], [], [], jnp.zeros(mech.n, dtype=x.dtype)
    for i in range(mech.n):
        energy = lambda u, du, i=i: chain_energy(mech, params, i, u, du)  # noqa: E731
        d_i = generalized_forces(energy, phi[i], dphi[i], ddphi[i])
        blocks = closure_partition(mech, i, x, phi[i])
        w_pi = _solve_small(blocks["J_pp"].T, d_i[1:])
        d_a.append(d_i[0] - blocks["j_ap"] @ w_pi)
        j_aa.append(blocks["j_aa"])
        rows.append(blocks["j_xa"])
        h = h + blocks["J_xp"].T @ w_pi
    d_a, j_aa = jnp.stack(d_a), jnp.stack(j_aa)
    u, sigma, vt = _svd2(jnp.stack(rows).T)
    damping = RCOND * sigma[0]
    w_a = vt.T @ (sigma / (sigma**2 + damping**2) * (u.T @ -h))  # same Tikhonov solve of (20)
    return d_a - j_aa * w_a


def chain_state_closed_form(mech, path, law, q):
    """chain_state with the passive rates (12) solved by division: the tuple of STATE_KEYS."""

    def positions_and_rates(q):
        dq = velocity(mech, path, law, q)
        x, dx = path.point(q[0]), path.tangent(q[0]) * dq[0]
        phi = joint_coordinates(mech, x, q[1:])
        rates = []
        for i in range(mech.n):
            b = closure_partition(mech, i, x, phi[i])
            rates.append(_solve_small(b["J_pp"], -(b["J_xp"] @ dx + b["j_ap"] * dq[1 + i])))
        return (x, phi), (dx, jnp.concatenate([dq[1:, None], jnp.stack(rates)], axis=1))

    ((x, phi), (dx, dphi)), (_, (ddx, ddphi)) = jax.jvp(positions_and_rates, (q,), (velocity(mech, path, law, q),))
    return x, dx, ddx, phi, dphi, ddphi


def what_if(args, results, mech, params, path, law, q_big, states_big, tau_big, cond_big):
    if (mech.n, mech.k) != (2, 2) or not params.distribute_output:
        print("\nwhat-if section: written for n = k = 2 with a distributed output; skipped")
        return
    s_args = tuple(states_big[k] for k in STATE_KEYS)
    per_state = partial(tau_closed_form, mech, params)
    end_to_end = lambda qq: per_state(*chain_state_closed_form(mech, path, law, qq))  # noqa: E731
    variants = [
        ("w_vmap_reduced", "reduced, closed-form 2x2 SVD + divisions, jit vmap", jax.jit(jax.vmap(per_state)), s_args),
        (
            "w_map_reduced",
            "  the same, jit lax.map (one state per native loop step)",
            jax.jit(lambda *s: jax.lax.map(lambda z: per_state(*z), s)),
            s_args,
        ),
        (
            "w_map_chain_state",
            "chain_state, passive rates by division, jit lax.map",
            jax.jit(lambda qq: jax.lax.map(partial(chain_state_closed_form, mech, path, law), qq)),
            (q_big,),
        ),
        (
            "w_map_end_to_end",
            "chain_state + reduced, both closed-form, jit lax.map",
            jax.jit(lambda qq: jax.lax.map(end_to_end, qq)),
            (q_big,),
        ),
        # ~30x slower per state: on fewer states (a sequential loop's cost per state does not depend on N)
        (
            "w_map_scpm_reduced",
            "scpm's reduced_dynamics (tau) in jit lax.map (LAPACK inside)",
            jax.jit(lambda *s: jax.lax.map(lambda z: reduced_dynamics(mech, params, *z)["tau"], s)),
            tuple(v[:SLOW_STATES] for v in s_args),
        ),
    ]
    rows, regular, errors = [], cond_big < REGULAR_COND, {}
    for key, label, fn, fargs in variants:
        times, first = time_fn(lambda fn=fn, fargs=fargs: fn(*fargs), args.repeats)
        used = len(fargs[0])
        rows.append(record(results, key, label, times, first, used))
        if key != "w_map_chain_state":
            tau = np.asarray(fn(*fargs))
            errors[key] = float(np.max(relative_error(tau, tau_big[:used])[regular[:used]]))
    print_table(rows, "what-if, benchmark-local re-implementations (not scpm's code), same states")
    print("max relative tau difference to scpm at cond(D_x f) < 100: " + ", ".join(f"{k} {v:.1e}" for k, v in errors.items()))
    results["what_if_max_rel_diff"] = errors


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

    out_big = jax.block_until_ready(reduced(*sb_args))
    profile(args, results, mech, params, states_big)
    what_if(args, results, mech, params, path, law, q_big, states_big, np.asarray(out_big["tau"]), np.asarray(out_big["cond_dk"]))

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
    else:
        results["pinocchio"] = {"skipped": True}
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
        print(f"wrote {args.json}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
