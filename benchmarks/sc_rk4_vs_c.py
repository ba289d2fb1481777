"""Benchmark: the compiled JAX SC integrator against a plain C reference.

Both sides integrate the same ODE with the same integrator and the same per-step work:

* five-bar, a = l = m = 1 m, A1 = (+a1, 0), A2 = (-a2, 0), elbow
  B_i = A_i + l_i (cos th_i, sin th_i), closure f_i = |x - B_i|^2 - m_i^2;
* line path x = (0, 1) + s (1, 0), augmented q = [s, th1, th2], D_q h = [D_s f | D_th f];
* null vector of eq. (10): v0 = j_aa1 j_aa2, v1 = -j_s1 j_aa2, v2 = -j_s2 j_aa1;
* natural motion q' = b n(q), b = 1, classic RK4, step 0.01 s;
* every step: the stationary check |n| / prod_i |row_i D_q h| < 1e-6, then RK4, then ONE
  minimum-norm Gauss-Newton projection q <- q - J^T (J J^T + mu I)^-1 h(q),
  mu = 1e-14 trace(J J^T) / 2 + DBL_MIN (as ``project_to_closure``), the finiteness
  check, and the sample stored in a (n_steps + 1, 3) array.

The JAX side is ``scpm.sc.integrator.integrate`` unchanged (calls of a compiled while
loop of ``STEPS_PER_CALL`` steps, one program for every duration), timed after
compilation, beside ``integrate_sampled`` (the sweeps' loop, sampling nothing here) compiled as one ``lax.scan`` of all the steps. The runs are interleaved (each round: C once, then every JAX
program once), and "JAX/C per round" is the median over rounds of the ratio within a
round, the steadiest figure on a loaded machine. The C side is written to a temporary directory, compiled with
``gcc -O2 -lm`` and timed inside the program (clock_gettime around the loop); the
subprocess wall time is reported separately.

Importing scpm raises XLA:CPU's small-while-loop threshold (see ``scpm/__init__.py``)
so the scan compiles into one native loop; ``--pin CPU`` gives steadier numbers on a
small shared machine. A last row times the same loop with the model baked in as
compile-time constants: the price of keeping parameters as traced pytree leaves.

Usage::

    python benchmarks/sc_rk4_vs_c.py [--steps 100000] [--repeats 7] [--json out.json]
                                     [--pin CPU]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

import scpm
from scpm.sc.integrator import Status, integrate, integrate_sampled
from scpm.sc.nullspace import closure

STEP = 0.01
S0 = -0.7
WORKING_MODE = (1, -1)
STATIONARY_TOL = 1e-6
N_COMPARE = 1000
AGREEMENT_TOL = 1e-8

C_SOURCE = r"""
/* C reference of scpm.sc.integrator.integrate for the five-bar on a line path. */
#define _POSIX_C_SOURCE 199309L
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

typedef struct {
    double a[2], l[2], m[2];  /* mechanism [m] */
    double p0[2], dir[2];     /* path x = p0 + s dir */
    double b0;                /* natural motion b */
} Model;

/* D_q h at q (rows i = 1, 2: [j_s_i, j_aa_i on the diagonal of D_theta f]) and h(q). */
static void jacobian(const Model *p, const double q[3], double js[2], double jaa[2], double h[2]) {
    const double x0 = p->p0[0] + q[0] * p->dir[0];
    const double x1 = p->p0[1] + q[0] * p->dir[1];
    const double ax[2] = {p->a[0], -p->a[1]};
    for (int i = 0; i < 2; ++i) {
        const double c = cos(q[1 + i]), sn = sin(q[1 + i]);
        const double r0 = x0 - (ax[i] + p->l[i] * c);  /* x - B_i */
        const double r1 = x1 - (p->l[i] * sn);
        h[i] = r0 * r0 + r1 * r1 - p->m[i] * p->m[i];
        js[i] = 2.0 * (r0 * p->dir[0] + r1 * p->dir[1]);  /* D_s f_i */
        jaa[i] = 2.0 * p->l[i] * (r0 * sn - r1 * c);       /* D_theta_i f_i */
    }
}

static void null_vector(const double js[2], const double jaa[2], double n[3]) {
    n[0] = jaa[0] * jaa[1];
    n[1] = -js[0] * jaa[1];
    n[2] = -js[1] * jaa[0];
}

static void field(const Model *p, const double q[3], double v[3]) {
    double js[2], jaa[2], h[2], n[3];
    jacobian(p, q, js, jaa, h);
    null_vector(js, jaa, n);
    for (int k = 0; k < 3; ++k) v[k] = p->b0 * n[k];
}

static double stationary_measure(const Model *p, const double q[3]) {
    double js[2], jaa[2], h[2], n[3];
    jacobian(p, q, js, jaa, h);
    null_vector(js, jaa, n);
    const double scale = sqrt(js[0] * js[0] + jaa[0] * jaa[0]) * sqrt(js[1] * js[1] + jaa[1] * jaa[1]);
    return sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]) / fmax(scale, DBL_MIN);
}

static void rk4(const Model *p, const double q[3], double dt, double out[3]) {
    double k1[3], k2[3], k3[3], k4[3], u[3];
    field(p, q, k1);
    for (int k = 0; k < 3; ++k) u[k] = q[k] + 0.5 * dt * k1[k];
    field(p, u, k2);
    for (int k = 0; k < 3; ++k) u[k] = q[k] + 0.5 * dt * k2[k];
    field(p, u, k3);
    for (int k = 0; k < 3; ++k) u[k] = q[k] + dt * k3[k];
    field(p, u, k4);
    for (int k = 0; k < 3; ++k) out[k] = q[k] + (dt / 6.0) * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]);
}

/* One minimum-norm Gauss-Newton step q <- q - J^T (J J^T + mu I)^-1 h(q). */
static void project(const Model *p, double q[3]) {
    double js[2], jaa[2], h[2];
    jacobian(p, q, js, jaa, h);
    double g00 = js[0] * js[0] + jaa[0] * jaa[0];
    double g01 = js[0] * js[1];
    double g11 = js[1] * js[1] + jaa[1] * jaa[1];
    const double mu = 1e-14 * (g00 + g11) / 2.0 + DBL_MIN;
    g00 += mu;
    g11 += mu;
    /* 2x2 LDL^T of the symmetric positive definite Gram matrix, as scpm's solve_spd. */
    const double l10 = g01 / g00;
    const double d1 = g11 - l10 * g01;
    const double z1 = h[1] - l10 * h[0];
    const double y1 = z1 / d1;
    const double y0 = h[0] / g00 - l10 * y1;
    q[0] -= js[0] * y0 + js[1] * y1;
    q[1] -= jaa[0] * y0;
    q[2] -= jaa[1] * y1;
}

int main(int argc, char **argv) {
    if (argc != 21) {
        fprintf(stderr, "usage: %s n_steps step b0 q0[3] a[2] l[2] m[2] p0[2] dir[2] tol corr stop out\n", argv[0]);
        return 2;
    }
    int k = 1;
    const long n_steps = strtol(argv[k++], NULL, 10);
    const double dt = strtod(argv[k++], NULL);
    Model p;
    p.b0 = strtod(argv[k++], NULL);
    double q[3];
    for (int j = 0; j < 3; ++j) q[j] = strtod(argv[k++], NULL);
    for (int j = 0; j < 2; ++j) p.a[j] = strtod(argv[k++], NULL);
    for (int j = 0; j < 2; ++j) p.l[j] = strtod(argv[k++], NULL);
    for (int j = 0; j < 2; ++j) p.m[j] = strtod(argv[k++], NULL);
    for (int j = 0; j < 2; ++j) p.p0[j] = strtod(argv[k++], NULL);
    for (int j = 0; j < 2; ++j) p.dir[j] = strtod(argv[k++], NULL);
    const double tol = strtod(argv[k++], NULL);
    const int corrections = atoi(argv[k++]);
    const int stop_at_stationary = atoi(argv[k++]);
    const char *out = argv[k++];

    double *qs = malloc((size_t)(n_steps + 1) * 3 * sizeof(double));
    if (!qs) return 3;
    for (int j = 0; j < 3; ++j) qs[j] = q[j];
    int status = 0;       /* 0 completed, 1 stationary point, 2 non-finite */
    long n_valid = 1;

    struct timespec t0, t1;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (long i = 0; i < n_steps; ++i) {
        int running = status == 0;
        if (stop_at_stationary) {
            if (running && stationary_measure(&p, q) < tol) status = 1;
            running = status == 0;
        }
        double qn[3];
        rk4(&p, q, dt, qn);
        for (int c = 0; c < corrections; ++c) project(&p, qn);
        const int finite = isfinite(qn[0]) && isfinite(qn[1]) && isfinite(qn[2]);
        if (running && !finite) status = 2;
        running = status == 0;
        if (running) {
            q[0] = qn[0]; q[1] = qn[1]; q[2] = qn[2];
            ++n_valid;
        }
        double *dst = qs + 3 * (i + 1);
        dst[0] = q[0]; dst[1] = q[1]; dst[2] = q[2];
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    const double loop_s = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);

    double checksum = 0.0;  /* reads every stored sample, so no store can be elided */
    for (long i = 0; i < 3 * (n_steps + 1); ++i) checksum += qs[i];
    if (out[0] != '-' || out[1] != '\0') {
        FILE *f = fopen(out, "wb");
        if (!f) return 4;
        fwrite(qs, sizeof(double), (size_t)(n_steps + 1) * 3, f);
        fclose(f);
    }
    printf("loop_s %.9e n_valid %ld status %d checksum %.17g\n", loop_s, n_valid, status, checksum);
    free(qs);
    return 0;
}
"""


# -- problem setup ----------------------------------------------------------------------
def _nothing(mech, q):
    """No per-sample values: integrate_sampled's loop with the steps alone."""
    return ()


def setup():
    mech = scpm.FiveBar.create(a=(1.0, 1.0), l=(1.0, 1.0), m=(1.0, 1.0))
    path = scpm.LinePath.create([0.0, 1.0], [1.0, 0.0])
    law = scpm.NaturalMotion.create(1.0)
    x0 = path.point(jnp.asarray(S0))
    theta0 = mech.inverse_kinematics(x0, working_mode=jnp.asarray(WORKING_MODE))
    q0 = jnp.concatenate([jnp.asarray([S0]), theta0])
    return mech, path, law, q0


# -- C reference ------------------------------------------------------------------------
class CReference:
    def __init__(self, workdir: str):
        gcc = shutil.which("gcc")
        if gcc is None:
            raise SystemExit("gcc not found on PATH")
        self.src = os.path.join(workdir, "sc_rk4.c")
        self.exe = os.path.join(workdir, "sc_rk4")
        with open(self.src, "w") as fh:
            fh.write(C_SOURCE)
        subprocess.run([gcc, "-O2", "-o", self.exe, self.src, "-lm"], check=True)
        self.workdir = workdir

    def run(self, mech, path, law, q0, n_steps, *, corrections=1, stop=True, out="-"):
        vals = [
            float(v)
            for v in np.concatenate(
                [
                    np.asarray(q0),
                    np.asarray(mech.a),
                    np.asarray(mech.l),
                    np.asarray(mech.m),
                    np.asarray(path.point0),
                    np.asarray(path.direction),
                ]
            )
        ]
        args = [self.exe, str(n_steps), float(STEP).hex(), float(law.b0).hex()]
        args += [v.hex() for v in vals]  # hex floats: exact round trip through strtod
        args += [float(STATIONARY_TOL).hex(), str(corrections), str(int(stop)), out]
        t = time.perf_counter()
        proc = subprocess.run(args, check=True, capture_output=True, text=True)
        wall = time.perf_counter() - t
        tok = proc.stdout.split()
        info = dict(zip(tok[0::2], tok[1::2]))
        return float(info["loop_s"]), wall, int(info["n_valid"]), int(info["status"])

    def trajectory(self, mech, path, law, q0, n_steps, **kw):
        """All n_steps + 1 samples, shape (n_steps + 1, 3), with n_valid and the status code."""
        out = os.path.join(self.workdir, "traj.bin")
        _, _, n_valid, status = self.run(mech, path, law, q0, n_steps, out=out, **kw)
        return np.fromfile(out, dtype=np.float64).reshape(n_steps + 1, 3), n_valid, status


# -- timing helpers ---------------------------------------------------------------------
def time_jax(fn, repeats, warm=True):
    if warm:
        jax.block_until_ready(fn())  # compile + warm up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        jax.block_until_ready(fn())
        times.append(time.perf_counter() - t)
    return times


def residual(mech, path, qs):
    res = jax.jit(jax.vmap(lambda q: jnp.max(jnp.abs(closure(mech, path, q)))))(jnp.asarray(qs))
    return float(jnp.max(res))


# -- alternative JAX formulations of the same step (investigation only) ------------------
# -- main -------------------------------------------------------------------------------
def _row(label, med, mn, n_steps, c_sps, extra="", ratio=True):
    sps = n_steps / med
    rel = f"{sps / c_sps:>8.3f}" if ratio else f"{'-':>8}"
    return f"{label:<34}{med:>10.5f}{mn:>10.5f}{sps:>12.4g}{1e6 / sps:>9.3f}{rel}{extra}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=100_000, help="RK4 steps per run (default 100000)")
    ap.add_argument("--repeats", type=int, default=7, help="timed runs per measurement (default 7)")
    ap.add_argument("--json", metavar="PATH", help="also write the numbers to this JSON file")
    ap.add_argument(
        "--pin", type=int, metavar="CPU", help="pin this process (XLA threads, C subprocess) to one CPU before JAX starts"
    )
    args = ap.parse_args(argv)
    if args.steps < N_COMPARE or args.repeats < 1:
        ap.error(f"--steps must be >= {N_COMPARE} and --repeats >= 1")
    if args.pin is not None:
        os.sched_setaffinity(0, {args.pin})
    n_steps, repeats = args.steps, args.repeats

    mech, path, law, q0 = setup()
    step = jnp.asarray(STEP)
    cpus = sorted(os.sched_getaffinity(0))
    print(
        f"jax {jax.__version__} ({jax.devices()[0].platform}), python {platform.python_version()}, "
        f"{os.cpu_count()} cpus, affinity {cpus}; steps={n_steps}, repeats={repeats}"
    )
    print(f"q0 = {np.asarray(q0).tolist()}")

    def jax_run(corrections=1):
        return integrate(mech, path, law, q0, step, n_steps=n_steps, correction_iterations=corrections, stop_at_stationary=True)

    results = {
        "steps": n_steps,
        "repeats": repeats,
        "jax_version": jax.__version__,
        "affinity": cpus,
        "q0": np.asarray(q0).tolist(),
    }
    failed = False
    with tempfile.TemporaryDirectory(prefix="sc_rk4_c_") as tmp:
        cref = CReference(tmp)

        # same ODE? C vs JAX trajectories
        q_c, n_valid_c, status_c = cref.trajectory(mech, path, law, q0, n_steps)
        qs_j, n_valid_j, status_j = jax_run()
        qs_j = np.asarray(qs_j)
        diff_1000 = float(np.max(np.abs(q_c[: N_COMPARE + 1] - qs_j[: N_COMPARE + 1])))
        diff_all = float(np.max(np.abs(q_c - qs_j)))
        print(
            f"\nagreement C vs JAX: max|dq| over the first {N_COMPARE} steps = {diff_1000:.3e}"
            f"  (over all {n_steps}: {diff_all:.3e});  JAX status {Status(int(status_j)).name}, "
            f"{int(n_valid_j)} valid samples"
        )
        if diff_1000 > AGREEMENT_TOL:
            print(f"ERROR: C and JAX trajectories differ by {diff_1000:.3e} > {AGREEMENT_TOL:g}")
            failed = True
        if (n_valid_c, status_c) != (int(n_valid_j), int(status_j)):
            print(f"ERROR: C ended with status {Status(status_c).name} after {n_valid_c} samples")
            failed = True
        results["agreement"] = {
            "max_abs_diff_first_1000": diff_1000,
            "max_abs_diff_all": diff_all,
            "jax_status": Status(int(status_j)).name,
            "jax_n_valid": int(n_valid_j),
        }

        # constraint residuals, closed loop vs open loop
        res_corr = residual(mech, path, qs_j)
        res_open = residual(mech, path, np.asarray(jax_run(corrections=0)[0]))
        res_c = residual(mech, path, q_c)
        print(
            f"residual max|f| over {n_steps} steps [m^2]: JAX with correction {res_corr:.3e}, "
            f"JAX open loop (correction_iterations=0) {res_open:.3e}, C with correction {res_c:.3e}"
        )
        results["residual"] = {"jax_corrected": res_corr, "jax_open_loop": res_open, "c_corrected": res_c}

        # Timings, interleaved: every round runs C once, then each JAX program once, so
        # that a change in the load of a shared machine hits both sides alike.
        # The last program has the model baked in as compile-time constants: what scpm
        # gives up so that a new geometry or time law reuses the compiled program.
        fixed = jax.jit(lambda m, p, lw, q: integrate_sampled(m, p, lw, q, step, _nothing, n_steps=n_steps))
        constant = jax.jit(lambda q: integrate_sampled(mech, path, law, q, step, _nothing, n_steps=n_steps))
        programs = {
            "JAX integrate": jax_run,
            "JAX integrate_sampled (one scan)": lambda: fixed(mech, path, law, q0),
            "JAX, model as constants (scan)": lambda: constant(q0),
        }
        compile_s = {}
        for key, fn in programs.items():
            t = time.perf_counter()
            jax.block_until_ready(fn())  # compile (integrate is already compiled) + warm up
            compile_s[key] = time.perf_counter() - t
        cref.run(mech, path, law, q0, n_steps)  # warm the binary and the page cache
        c_loop, c_wall = [], []
        times = {key: [] for key in programs}
        for _ in range(repeats):
            lt, wt, _, _ = cref.run(mech, path, law, q0, n_steps)
            c_loop.append(lt)
            c_wall.append(wt)
            for key, fn in programs.items():
                times[key].extend(time_jax(fn, 1, warm=False))
        c_med = statistics.median(c_loop)
        c_sps = n_steps / c_med
        results["c"] = {
            "loop_s": c_loop,
            "wall_s": c_wall,
            "median_loop_s": c_med,
            "median_wall_s": statistics.median(c_wall),
            "steps_per_s": c_sps,
        }

        rows = []
        for key in programs:
            med = statistics.median(times[key])
            rows.append(
                {
                    "program": key,
                    "compile_s": compile_s[key],
                    "times_s": times[key],
                    "median_s": med,
                    "min_s": min(times[key]),
                    "steps_per_s": n_steps / med,
                    "ratio": (n_steps / med) / c_sps,
                    "ratio_per_round_median": statistics.median(c / j for c, j in zip(c_loop, times[key])),
                }
            )
        results["jax"] = rows

        print(
            f"\n{'':<34}{'median s':>10}{'min s':>10}{'steps/s':>12}{'us/step':>9}{'JAX/C':>8}"
            f"{'compile s':>11}{'JAX/C per round':>17}"
        )
        print("-" * 111)
        print(_row("C gcc -O2, clock around loop", c_med, min(c_loop), n_steps, c_sps))
        wall = statistics.median(c_wall)
        print(_row("C subprocess wall (incl. exec)", wall, min(c_wall), n_steps, c_sps, ratio=False))
        for r in rows:
            extra = f"{r['compile_s']:>11.2f}{r['ratio_per_round_median']:>17.3f}"
            print(_row(r["program"], r["median_s"], r["min_s"], n_steps, c_sps, extra))

    used = rows[0]
    results["integrate"] = {k: used[k] for k in ("steps_per_s", "ratio", "ratio_per_round_median")}
    chunked_vs_scan = statistics.median(f / c for c, f in zip(times["JAX integrate"], times["JAX integrate_sampled (one scan)"]))
    results["integrate"]["speed_vs_one_scan_per_round"] = chunked_vs_scan
    print(
        f"\nintegrate: {used['steps_per_s']:.4g} steps/s, C {c_sps:.4g} steps/s, ratio {used['ratio']:.3f} "
        f"(per round {used['ratio_per_round_median']:.3f}); speed against one scan, per round: {chunked_vs_scan:.3f}"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=2)
        print(f"wrote {args.json}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
