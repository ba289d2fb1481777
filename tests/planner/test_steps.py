"""The planner's numerical steps on their own, against closed forms (no simulation, fast)."""

from __future__ import annotations

import numpy as np
import pytest

from scpm.planner.consistency_ode import solve_side
from scpm.planner.crossing_speeds import SpeedScan, choose_speed


@pytest.mark.parametrize("side", [-1.0, 1.0])
@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_consistency_ode_matches_the_closed_form_for_constant_coefficients(rng, side, sign):
    """A, B, C constant: u_sigma = -2 sign (u B + C) / A along the motion has phi_h = exp(k sigma_m),
    phi_p = (C / B) (phi_h - 1) with k = -2 B / (sign A), sigma_m = side * tracing distance."""
    a, b, c = rng.uniform(1.0, 2.0), rng.choice([-1.0, 1.0]) * rng.uniform(0.2, 1.0), rng.uniform(-1.0, 1.0)
    # a graded mesh like the tracer's: zones of equal half-steps, boundaries on even samples
    sigma = np.concatenate([np.linspace(0.0, 0.01, 65), np.linspace(0.01, 0.1, 65)[1:], np.linspace(0.1, 1.0, 65)[1:]])
    count = len(sigma)
    parts = {"A": np.full(count, a), "B": np.full(count, b), "C": np.full(count, c), "progress": np.ones(count)}
    out = solve_side(sigma, parts, sign, side)
    assert out["count"] == count  # odd: every sample usable, the last a Simpson node
    k = -2.0 * b / (sign * a)
    phi_h = np.exp(k * side * sigma)
    phi_p = (c / b) * (phi_h - 1.0)
    # Simpson's rule is exact for the constant rate; phi_p's integrand is an exponential (h^4 error)
    np.testing.assert_allclose(out["phi_h"], phi_h, rtol=1e-13)
    np.testing.assert_allclose(out["phi_p"], phi_p, rtol=1e-7, atol=1e-10)
    # the derivatives along the motion satisfy the ODE itself
    np.testing.assert_allclose(out["dphi_h"], k * phi_h, rtol=1e-13)
    np.testing.assert_allclose(out["dphi_p"], k * phi_p - 2.0 * c / (sign * a), rtol=1e-7, atol=1e-9)


def test_consistency_ode_stops_where_a_collapses_or_xi_stops_tracking():
    sigma = np.linspace(0.0, 1.0, 101)
    parts = {"A": np.ones(101), "B": np.zeros(101), "C": np.ones(101), "progress": np.ones(101)}
    parts["A"][40:] = 0.01  # below MIN_A of |A| at the crossing
    assert solve_side(sigma, parts, 1.0, 1.0)["count"] == 39  # odd, below the first unusable sample
    parts["A"][:] = 1.0
    parts["progress"][2:] = 0.0
    assert solve_side(sigma, parts, 1.0, 1.0) == {"count": 0}


def _scan(peak, own=None):
    peak = np.asarray(peak, float)
    count = len(peak)
    return SpeedScan(
        speeds=np.geomspace(0.1, 10.0, count),
        u_stars=np.geomspace(0.01, 100.0, count),
        peak=peak,
        own=peak if own is None else np.asarray(own, float),
        blends=[np.array([-1.0, -0.5, 0.5, 1.0])],
        best_back=np.zeros(count, int),
        best_ahead=np.zeros(count, int),
    )


def test_choose_speed_takes_the_largest_margin_or_the_requested_speed():
    scan = _scan([2.0, 0.9, 0.5, 0.8, np.inf])
    assert choose_speed(scan, None) == (2, "")
    j, reason = choose_speed(scan, 3.0)  # nearest scanned speed: 3.16, feasible
    assert (j, reason) == (3, "")
    j, reason = choose_speed(scan, 0.1)
    assert j == 0 and reason.startswith("crossing speed 0.1/s exceeds the limits") and "feasible: 0.316 to 3.16/s" in reason
    j, reason = choose_speed(_scan([3.0, 1.5, 2.0]), None)
    assert j == 1 and reason.startswith("no crossing speed in [0.1, 10] keeps the torques within the limits")
