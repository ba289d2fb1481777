"""The singular-limit verdict: its numerical core on functions with known orders, and
its agreement with the torque on refined grids around real DK events."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from scpm.dynamics import singular_limit as sl
from scpm.dynamics.singular_limit import TorqueVerdict, singular_limit


def _nodes_times(rho: float) -> np.ndarray:
    u = np.cos(np.pi * (np.arange(sl.NODES) + 0.5) / sl.NODES)
    return rho * np.asarray(sl.RADII)[:, None] * u[None, :]


def _samples(offsets, det_of_t, numerator_of_t, n=2):
    """d_x_f, rhs and d_theta_f with det D_x f = det(t) and numerator (N_0, det N_1, ...).

    D_x f = diag(det(t), 1, ...) and D_theta f = 1 give adj(D_x f)^T r = (r_0, det r_1, ...):
    with r = numerator(t) the first element is N_0 and the others vanish with det.
    """
    t = offsets.ravel()
    d_x_f = np.zeros((t.size, n, n))
    d_x_f[:, 0, 0] = det_of_t(t)
    for i in range(1, n):
        d_x_f[:, i, i] = 1.0
    numerator = numerator_of_t(t)  # (T, n): the wanted elements of adj(D_x f)^T r
    rhs = numerator.copy()
    return d_x_f, rhs, np.ones((t.size, n))


@pytest.mark.parametrize("det_order", [1, 2, 3, 4, 6])
@pytest.mark.parametrize("numerator_order", [0, 1, 2, 3, 5, None])
def test_orders_exponent_and_coefficient_of_known_functions(rng, det_order, numerator_order):
    """D = a (t - t*)^d (1 + t), N_0 = c (t - t*)^p (2 - t): the verdict, k = d - p and C = |c / a|."""
    rho = 10.0 ** rng.uniform(-3, -1)
    t_star = rho * rng.uniform(-0.05, 0.05)  # the event found a little off the singular instant
    a, c = rng.uniform(0.5, 2.0) * 10.0 ** rng.uniform(-3, 3), rng.uniform(0.5, 2.0) * 10.0 ** rng.uniform(-3, 3)
    offsets = _nodes_times(rho)
    scale = 1.0 / rho  # functions of t / rho, so the coefficients stay O(1) on the disc

    def det(t):
        return a * ((t - t_star) * scale) ** det_order * (1.0 + t * scale)

    def numerator(t):
        n0 = np.zeros_like(t) if numerator_order is None else c * ((t - t_star) * scale) ** numerator_order * (2.0 - t * scale)
        return np.stack([n0, (0.5 + t * scale) * c], axis=1)

    limit = singular_limit(0.0, offsets, *_samples(offsets, det, numerator))
    assert limit.det_order == det_order
    assert limit.t_singular == pytest.approx(t_star, abs=1e-9 * rho)
    if numerator_order is None or numerator_order >= det_order:
        assert limit.verdict is TorqueVerdict.CONSISTENT
        assert limit.blowup_exponent == 0
    else:
        assert limit.verdict is TorqueVerdict.INFEASIBLE
        assert limit.numerator_order == numerator_order
        assert limit.blowup_exponent == det_order - numerator_order
        # |tau| ~ C |t - t*|^-k with C = |c (2 - t*) / (a (1 + t*))| rho^(d-p) / rho^0... in seconds
        expected = abs(c * (2.0 - t_star * scale) / (a * (1.0 + t_star * scale))) * rho ** (det_order - numerator_order)
        assert limit.blowup_coefficient == pytest.approx(expected, rel=1e-6)


def test_a_numerator_that_is_round_off_only_is_consistent(rng):
    """N = 1e-16-level noise (an exactly consistent singularity computed in float64)."""
    offsets = _nodes_times(0.01)

    def det(t):
        return (t / 0.01) ** 2 - 0.3 * (t / 0.01) ** 3

    def numerator(t):
        return np.stack([1e-17 * rng.standard_normal(t.size), 1e-17 * rng.standard_normal(t.size)], axis=1)

    limit = singular_limit(0.0, offsets, *_samples(offsets, det, numerator))
    assert limit.verdict is TorqueVerdict.CONSISTENT and limit.det_order == 2


def test_a_numerator_zero_near_but_not_at_the_singular_instant_is_infeasible():
    """N vanishes 1e-4 rho away from t*: the torque is unbounded at t* (k = d - 0)."""
    rho = 0.01
    offsets = _nodes_times(rho)

    def det(t):
        return (t / rho) ** 2

    def numerator(t):
        return np.stack([(t / rho - 1e-4), np.zeros_like(t)], axis=1)

    limit = singular_limit(0.0, offsets, *_samples(offsets, det, numerator))
    assert limit.verdict is TorqueVerdict.INFEASIBLE and limit.blowup_exponent == 2


def test_a_determinant_that_does_not_vanish_is_bounded():
    """A near approach, det >= 1e-4 of its scale: no singular instant, torque bounded."""
    offsets = _nodes_times(0.01)

    def det(t):
        return (t / 0.01) ** 2 + 1e-4

    def numerator(t):
        return np.stack([np.ones_like(t), np.ones_like(t)], axis=1)

    limit = singular_limit(0.0, offsets, *_samples(offsets, det, numerator))
    assert limit.verdict is TorqueVerdict.CONSISTENT and limit.det_order == 0


def test_a_determinant_that_vanishes_identically_is_undetermined():
    offsets = _nodes_times(0.01)

    def det(t):
        return np.zeros_like(t)

    def numerator(t):
        return np.stack([np.ones_like(t), np.ones_like(t)], axis=1)

    limit = singular_limit(0.0, offsets, *_samples(offsets, det, numerator))
    assert limit.verdict is TorqueVerdict.UNDETERMINED and "order above" in limit.reason


def test_a_batch_of_events_gives_each_events_own_verdict(rng):
    """singular_limits over a batch mixing every case above (orders 0 to 6, consistent, infeasible,
    a determinant that vanishes identically, one with a constant term of zero) gives each event what
    it gives alone: the same verdict, orders and reason, C and t* to rounding (NumPy's stacked
    products round differently from single ones); no row of the batch leaks into another."""
    cases = []
    for det_order, numerator_order in [(1, 0), (2, None), (4, 1), (6, 5), (3, 3), (0, 0)]:
        rho = 10.0 ** rng.uniform(-3, -1)
        offsets = _nodes_times(rho)
        t_star = rho * rng.uniform(-0.05, 0.05)
        a, c = rng.uniform(0.5, 2.0, 2)

        def det(t, d=det_order, t_star=t_star, a=a, rho=rho):
            return a * ((t - t_star) / rho) ** d * (1.0 + t / rho) + (1e-3 if d == 0 else 0.0)

        def numerator(t, p=numerator_order, t_star=t_star, c=c, rho=rho):
            n0 = np.zeros_like(t) if p is None else c * ((t - t_star) / rho) ** p * (2.0 - t / rho)
            return np.stack([n0, np.full_like(t, c)], axis=1)

        cases.append((offsets, *_samples(offsets, det, numerator)))
    zero = _nodes_times(0.01)
    cases.append((zero, *_samples(zero, np.zeros_like, lambda t: np.ones((t.size, 2)))))
    exact = _nodes_times(0.02)  # det = u^2 exactly at the nodes: a zero constant Taylor term
    cases.append((exact, *_samples(exact, lambda t: (t / 0.02) ** 2, lambda t: np.ones((t.size, 2)))))
    order = rng.permutation(len(cases))
    t_events = rng.uniform(0.0, 10.0, len(cases))
    batch = sl.singular_limits(t_events[order], *(np.stack([cases[i][k] for i in order]) for k in range(4)))
    alone = [singular_limit(t_events[i], *cases[i]) for i in order]
    for b, a in zip(batch, alone):
        assert (b.verdict, b.det_order, b.numerator_order, b.blowup_exponent, b.reason) == (
            a.verdict,
            a.det_order,
            a.numerator_order,
            a.blowup_exponent,
            a.reason,
        )
        assert b.blowup_coefficient == pytest.approx(a.blowup_coefficient, rel=1e-13, abs=0)
        assert b.t_singular == pytest.approx(a.t_singular, rel=0, abs=1e-15 * max(abs(a.t_singular), 1.0))
    verdicts = {b.verdict for b in batch}
    assert verdicts == {TorqueVerdict.CONSISTENT, TorqueVerdict.INFEASIBLE, TorqueVerdict.UNDETERMINED}
    # the sweeps' verdicts alone, from D and N: the same
    offsets, d_x_f, rhs, d_theta_f = (np.stack([cases[i][k] for i in order]) for k in range(4))
    det, numerator = sl.expansion_terms(d_x_f, rhs, d_theta_f)
    codes = sl.verdicts_from_terms(offsets, det, numerator)
    assert [sl.VERDICTS[c] for c in codes] == [b.verdict for b in batch]
    # and compiled (jnp), as the sweeps' expansion program computes them: the same where final
    traced, final = jax.jit(sl.traced_verdicts)(offsets, det.reshape(len(order), -1), numerator.reshape(len(order), -1, 2))
    traced, final = np.asarray(traced), np.asarray(final)
    assert np.array_equal(traced[final], codes[final])
    # not final: D identically zero, and the 6-fold zero (|D| ~ 1e-6 on the contour: its count
    # is off an integer by more than COUNT_TOL); the sweeps give those to verdicts_from_terms
    assert sorted(batch[i].det_order for i in np.nonzero(~final)[0]) == [6, sl.MAX_ORDER + 1]
    assert (
        sl.singular_limits(
            np.zeros(0), np.zeros((0, 2, sl.NODES)), np.zeros((0, 42, 2, 2)), np.zeros((0, 42, 2)), np.zeros((0, 42, 2))
        )
        == []
    )


def _centre_from_eigenvalues(values: np.ndarray) -> float:
    """The roots' mean within CLUSTER by an independent route: all roots of the interpolant as
    the eigenvalues of its companion matrix (``np.roots``)."""
    cheb = np.polynomial.chebyshev.chebfit(np.cos(np.pi * (np.arange(sl.NODES) + 0.5) / sl.NODES), values, sl.NODES - 1)
    roots = np.polynomial.chebyshev.chebroots(np.trim_zeros(cheb, "b")) if np.any(cheb) else np.zeros(0)
    near = roots[np.abs(roots) < sl.CLUSTER]
    return float(np.mean(near.real)) if near.size else 0.0


def test_cluster_centres_by_contour_agree_with_all_roots(rng, monkeypatch):
    """The contour integrals' roots mean equals the mean of the roots found one by one, over random
    clusters of one to four roots (spread from 1e-6 to 0.3 of the radius, some of them complex
    pairs) beside far roots, with round-off noise on the values; the polynomials whose roots lie
    near |u| = CLUSTER (where the rule loses digits) take the roots-one-by-one route and agree too."""
    u = np.cos(np.pi * (np.arange(sl.NODES) + 0.5) / sl.NODES)
    values, wanted, near_circle = [], [], []
    for case in range(400):
        count = rng.integers(1, 5)
        spread = 10.0 ** rng.uniform(-6, np.log10(0.3))
        roots = list(rng.uniform(-spread, spread, count))
        if case % 10 == 0:  # one root within 10 % of the circle
            roots[0] = sl.CLUSTER * rng.uniform(0.9, 1.1) * rng.choice([-1, 1])
        if rng.random() < 0.3:  # a complex pair
            z = complex(rng.uniform(-spread, spread), rng.uniform(0, spread))
            roots += [z, z.conjugate()]
        roots += list(rng.uniform(0.5, 1.5, rng.integers(0, 3)) * rng.choice([-1, 1]))
        poly = np.real(np.prod(u[:, None] - np.asarray(roots)[None, :], axis=1)) * (1.0 + 0.3 * u**2)
        values.append(poly * rng.uniform(0.1, 10.0) + rng.normal(0, 1e-15, sl.NODES))
        wanted.append(_centre_from_eigenvalues(values[-1]))
        near_circle.append(np.any(np.abs(np.log(np.abs(roots) / sl.CLUSTER)) < np.log(1.05)))
    one_by_one = []
    by_roots = sl._centre_by_roots
    monkeypatch.setattr(sl, "_centre_by_roots", lambda v: one_by_one.append(v) or by_roots(v))
    got = sl._cluster_centres(np.array(values))
    # Mean of roots that round-off perturbs by up to eps^(1/4) each (a 4-fold cluster): the two
    # routes agree to what either knows of them.
    np.testing.assert_allclose(got, wanted, rtol=0, atol=1e-9)
    # the roots one by one for (at least) the roots within 5 % of the circle, the contour for most
    assert np.sum(near_circle) >= 20 and np.sum(near_circle) <= len(one_by_one) <= 0.25 * len(values)
    assert sl._cluster_centres(np.zeros((1, sl.NODES)))[0] == 0.0  # D = 0: no cluster
