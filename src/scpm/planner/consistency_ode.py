"""The consistency ODE on one traced side of a DK singularity, by Simpson's rule.

With u = b^2 along the traced path, t^T r = 0 reads u_sigma = -2 sign (u B + C) / A
(``scpm.planner.consistency``). Its solutions are u = u* phi_h + phi_p: phi_h = exp of
the integral of the rate -2 B / (sign A), phi_p the particular solution with
phi_p(0) = 0, both integrated on the traced mesh (Simpson panels over the even
samples, the quadratic through a panel for its midpoint).
"""

from __future__ import annotations

import numpy as np

MIN_A = 0.05
"""|A| / |A at the crossing| below which the consistency ODE is too stiff to use."""
MIN_PROGRESS = 0.2
"""c . n / |n| below which xi no longer tracks the motion."""


def _simpson_cumulative(sigma: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Integral of ``values`` from sigma[0] to every even sample (Simpson panels), shape (M // 2 + 1,)."""
    h = sigma[2::2] - sigma[:-2:2]
    panels = h / 6.0 * (values[:-2:2] + 4.0 * values[1::2] + values[2::2])
    return np.concatenate([[0.0], np.cumsum(panels)])


def _half_panels(sigma: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Integral of ``values`` from each even sample to the next midpoint (the quadratic through the panel)."""
    h = sigma[2::2] - sigma[:-2:2]
    return h / 24.0 * (5.0 * values[:-2:2] + 8.0 * values[1::2] - values[2::2])


def solve_side(sigma, parts, sign, side):
    """phi_h, phi_p and their sigma-derivatives at every sample of one side; the usable length.

    ``sigma`` is the tracing distance (>= 0) from the singularity, ``side`` -1 when it
    runs against the motion; the derivatives returned are along the motion.

    Returns a dict of arrays of shape (M,) and ``count`` (int): the samples [0, count)
    where the ODE is usable (A away from zero, xi tracking the motion, finite values),
    an odd number so that the last one is a Simpson node; ``count`` 0 alone when fewer
    than three samples are usable.
    """
    a_signed = sign * parts["A"]
    rate = -2.0 * parts["B"] / a_signed  # d ln phi_h / d sigma
    forcing = -2.0 * parts["C"] / a_signed
    usable = (np.abs(parts["A"]) >= MIN_A * abs(parts["A"][0])) & np.isfinite(rate) & np.isfinite(forcing)
    usable &= parts["progress"] >= MIN_PROGRESS
    valid = len(sigma) if usable.all() else int(np.argmin(usable))
    m = valid if valid % 2 == 1 else valid - 1  # odd: the last kept sample is a Simpson node
    if m < 3:
        return {"count": 0}
    sig, r, f = sigma[:m], side * rate[:m], side * forcing[:m]  # d/d(tracing distance)
    log_h_nodes = _simpson_cumulative(sig, r)
    log_h_mid = log_h_nodes[:-1] + _half_panels(sig, r)
    log_h = np.empty(m)
    log_h[0::2], log_h[1::2] = log_h_nodes, log_h_mid
    phi_h = np.exp(log_h)
    g = f / phi_h
    int_nodes = _simpson_cumulative(sig, g)
    int_mid = int_nodes[:-1] + _half_panels(sig, g)
    integral = np.empty(m)
    integral[0::2], integral[1::2] = int_nodes, int_mid
    phi_p = phi_h * integral
    return {
        "phi_h": phi_h,
        "phi_p": phi_p,
        "dphi_h": rate[:m] * phi_h,
        "dphi_p": rate[:m] * phi_p + forcing[:m],
        "count": m,
    }
