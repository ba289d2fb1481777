"""Event location on the dense output of bundled models (five-bar, 3-RRR, Gough-Stewart) at
sample steps 1e-4 .. 2e-2 s: the root of the Hermite estimate polished on the flow agrees
with plain bisection (written here) to 1e-12 s on random brackets, in a few passes."""

import jax
import numpy as np
import pytest

import scpm
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.studies import batch

TOL = 1e-12
MODELS = {"demo": 10.0, "fig8": 1.5, "gough_stewart": 2.5}  # scenario: its duration [s]
MAX_SAMPLES = 20_000  # a small step runs the first 20 000 steps only
PER_ROOT = 8  # random brackets about each root
_draw = np.random.default_rng(18)
_DECADES = [(1e-4, 1e-3), (1e-3, 5e-3), (5e-3, 2e-2)]  # one step from each, log-uniform
CASES = [(name, float(np.exp(_draw.uniform(np.log(a), np.log(b))))) for name in MODELS for a, b in _DECADES]


def _target(dense, times, which, derivative):
    d = dense.describe(times)
    rows = np.arange(len(times))
    return np.where(derivative, d["rates"][rows, which], d["values"][rows, which])


def _bisection(dense, lo, hi, which, derivative):
    """Plain bisection on the sign of the dense output's measure (or rate) to TOL / 2; NaN where the ends share a sign."""
    sign_lo = np.sign(_target(dense, lo, which, derivative))
    bracketed = sign_lo * np.sign(_target(dense, hi, which, derivative)) <= 0
    lo, hi = lo.copy(), hi.copy()
    while np.max(hi - lo) > TOL / 2:
        mid = 0.5 * (lo + hi)
        same = np.sign(_target(dense, mid, which, derivative)) == sign_lo
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    return np.where(bracketed, 0.5 * (lo + hi), np.nan)


def _sample_brackets(t, values):
    """Brackets on the samples: sign changes of dk and ik (zeros) and turns of all three measures (zeros of a rate)."""
    lo, hi, which, derivative = [], [], [], []
    for index in range(3):
        m = values[:, index]
        if index < 2:
            k = np.nonzero(np.sign(m[:-1]) * np.sign(m[1:]) < 0)[0]
            lo.append(t[k]), hi.append(t[k + 1]), which.append(np.full(len(k), index)), derivative.append(np.zeros(len(k), bool))
        turn = np.nonzero((m[1:-1] - m[:-2]) * (m[2:] - m[1:-1]) < 0)[0] + 1
        lo.append(t[turn - 1]), hi.append(t[turn + 1])
        which.append(np.full(len(turn), index)), derivative.append(np.ones(len(turn), bool))
    return tuple(np.concatenate(a) for a in (lo, hi, which, derivative))


def _well_conditioned(dense, roots, which, derivative):
    """Roots whose sign change is sharp: the target has one sign at root - d and the other at
    root + d for every d in 1e-12 .. 1e-7 s. Elsewhere (a multiple zero, such as the rate of
    det D_x f at the five-bar's coincident elbows) rounding decides the signs over microseconds,
    and bisection on two brackets of one root gives two answers."""
    offsets = 10.0 ** np.arange(-12.0, -6.5)
    left = np.stack([np.sign(_target(dense, roots - d, which, derivative)) for d in offsets])
    right = np.stack([np.sign(_target(dense, roots + d, which, derivative)) for d in offsets])
    return np.all(left == left[:1], axis=0) & np.all(right == -left[:1], axis=0) & (left[0] != 0)


@pytest.fixture(scope="module", params=CASES, ids=[f"{name}-{step:.1e}" for name, step in CASES])
def trajectory(request):
    name, step = request.param
    scenario = load_scenario(bundled_scenario(name))
    duration = min(MODELS[name], MAX_SAMPLES * step)
    result = scpm.simulate(scenario.mechanism, scenario.path, scenario.law, scenario.q0, duration=duration, step=step)
    return name, step, result


def test_roots_agree_with_bisection_on_random_brackets(trajectory):
    name, step, result = trajectory
    dense = result.sol
    rng = np.random.default_rng(int(step * 1e9) % 2**32)
    values = dense.describe(result.t)["values"]
    lo, hi, which, derivative = _sample_brackets(result.t, values)
    roots = _bisection(dense, lo, hi, which, derivative)
    keep = np.isfinite(roots)
    assert np.count_nonzero(keep & derivative) >= 2, "the measures must turn along the run"
    roots, which, derivative = (np.repeat(a[keep], PER_ROOT) for a in (roots, which, derivative))

    # random brackets about each root, at most two steps wide, and as many beside it
    n = len(roots)
    width = rng.uniform(0.05, 2.0, n) * step
    lo = np.clip(roots - rng.uniform(0.0, 1.0, n) * width, result.t[0], result.t[-1] - width)
    beside = np.clip(lo + rng.choice([-1.0, 1.0], n) * width * rng.uniform(1.0, 3.0, n), result.t[0], result.t[-1] - width)
    lo, which, derivative = np.concatenate([lo, beside]), np.tile(which, 2), np.tile(derivative, 2)
    hi = lo + np.tile(width, 2)

    found, passes = dense.roots_and_passes(lo, hi, which, derivative)
    reference = _bisection(dense, lo, hi, which, derivative)
    np.testing.assert_array_equal(np.isnan(found), np.isnan(reference))
    located = np.isfinite(found)
    assert np.all((found[located] >= lo[located]) & (found[located] <= hi[located]))
    sharp = np.zeros(len(lo), bool)
    sharp[located] = _well_conditioned(dense, reference[located], which[located], derivative[located])
    assert np.count_nonzero(sharp) >= 0.8 * np.count_nonzero(located)
    np.testing.assert_allclose(found[sharp], reference[sharp], atol=TOL, rtol=0)
    # where rounding decides the sign over microseconds, both are in that range
    np.testing.assert_allclose(found[located], reference[located], atol=1e-5, rtol=0)

    # cost: two passes decide a bracket; a simple root takes one to three more (bisection: ~40),
    # a value's root mostly one (the interpolant's estimate, whose Newton step ends the polish)
    assert np.all(passes[~located] == 2)
    for kind, most in ((sharp & ~derivative, 3), (sharp & derivative, 5)):
        if kind.any():
            assert np.median(passes[kind]) <= most
    assert np.max(passes[sharp]) <= 8


def test_batches_locate_as_single_runs():
    # the sweep's dense output of many runs (one here) runs the same root finder
    scenario = load_scenario(bundled_scenario("demo"))
    result = scpm.simulate(scenario.mechanism, scenario.path, scenario.law, scenario.q0, duration=4.0, step=0.01)
    dense = result.sol
    lo, hi, which, derivative = _sample_brackets(result.t, dense.describe(result.t)["values"])
    assert len(lo) >= 10
    models = jax.tree_util.tree_map(lambda leaf: np.asarray(leaf)[None], (scenario.mechanism, scenario.path, scenario.law))
    many = batch._Dense(models, result.q[None], np.array([len(result.t)]), np.array([0.01]), 1, TOL)
    found, passes = many.roots_and_passes(np.zeros(len(lo), int), lo, hi, which, derivative)
    single, single_passes = dense.roots_and_passes(lo, hi, which, derivative)
    np.testing.assert_array_equal(np.isnan(found), np.isnan(single))
    sharp = np.isfinite(single)
    sharp[sharp] = _well_conditioned(dense, single[sharp], which[sharp], derivative[sharp])
    np.testing.assert_allclose(found[sharp], single[sharp], atol=TOL, rtol=0)
    np.testing.assert_array_equal(passes[sharp], single_passes[sharp])


def test_ends_from_the_samples_give_the_same_roots_in_fewer_passes(trajectory):
    # a sweep's crossing brackets take their ends from the samples (values, and the rates of the
    # quintic through six samples about them) instead of two passes of the dense output: the
    # roots are the same, to 1e-12 s where the sign change is sharp
    name, step, result = trajectory
    dense = result.sol
    values = dense.describe(result.t)["values"]
    lo, hi, which, derivative = _sample_brackets(result.t, values)
    k = np.rint((lo - result.t[0]) / step).astype(int)
    keep = ~derivative & (k >= 2) & (k + 3 < len(result.t))
    lo, hi, which, k = lo[keep], hi[keep], which[keep], k[keep]
    assert len(lo) >= 1, "the measures must change sign along the run"
    ends = np.empty((len(lo), 4))
    for i in range(len(lo)):
        u = np.arange(-2, 4)
        cubic = np.polynomial.Polynomial.fit(u, values[k[i] + u, which[i]], 5).convert()
        rate = cubic.deriv()
        ends[i] = [values[k[i], which[i]], rate(0.0) / step, values[k[i] + 1, which[i]], rate(1.0) / step]
    derivative = np.zeros(len(lo), bool)
    found, passes = dense.roots_and_passes(lo, hi, which, derivative)
    given, given_passes = dense.roots_and_passes(lo, hi, which, derivative, ends)
    sharp = np.isfinite(found)
    sharp[sharp] = _well_conditioned(dense, found[sharp], which[sharp], derivative[sharp])
    assert np.count_nonzero(sharp) >= 0.8 * len(lo)
    np.testing.assert_allclose(given[sharp], found[sharp], atol=TOL, rtol=0)
    np.testing.assert_allclose(given, found, atol=1e-5, rtol=0)
    # two passes fewer: a sharp crossing then takes one or two
    assert np.all(given_passes <= passes - 1) and np.median(given_passes[sharp]) <= 1.5
