"""The SC path through a DK singularity, traced on a mesh graded towards it."""

from __future__ import annotations

import numpy as np

from scpm._arrays import device_array
from scpm.sc.integrator import integrate
from scpm.sc.timelaw import NaturalMotion

ZONES = (0.01, 0.1, 1.0)
"""Outer ends of the mesh zones, as fractions of the traced length."""


def trace_sc_path(mech, path, q_c, sign, length, steps, correction_iterations):
    """Samples of the SC path from q_c over sigma in [0, length] along sign n: (sigma (M,), q (M, n+1)).

    Three zones (:data:`ZONES`), graded towards q_c, of ``steps`` RK4 half-steps each;
    every zone boundary falls on an even sample, so even samples are Simpson nodes and
    odd ones midpoints.
    """
    law = NaturalMotion(b0=device_array(float(sign)))
    q, sigma0, qs, sigmas = device_array(q_c), 0.0, [np.asarray(q_c)[None]], [np.zeros(1)]
    for start, end in zip((0.0,) + ZONES[:-1], ZONES):
        h = (end - start) * length / steps
        out, _, _ = integrate(
            mech,
            path,
            law,
            q,
            device_array(h),
            n_steps=steps,
            correction_iterations=correction_iterations,
            stop_at_stationary=False,
        )
        out = np.asarray(out)
        qs.append(out[1:])
        sigmas.append(sigma0 + h * np.arange(1, steps + 1))
        sigma0 += h * steps
        q = device_array(out[-1])
    return np.concatenate(sigmas), np.concatenate(qs)
