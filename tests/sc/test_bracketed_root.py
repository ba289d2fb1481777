"""The root finder of event location on analytic functions: Hermite estimate, safeguarded
Newton polish, against plain bisection written here, and its fallbacks (jumps, multiple
roots, no sign change)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from scpm.sc.roots import bracketed_root, hermite, hermite_root, over_queries

TOL = 1e-12


def _solver(fun):
    """bracketed_root of fun (a scalar function of t [s]) vmapped over queries, with its exact rate."""

    def evaluate(t):
        value, rate = jax.jvp(fun, (t,), (jnp.ones_like(t),))
        return {"t": t}, value, rate

    @jax.jit
    def solve(lo, hi, derivative, locate):
        one = lambda lo, hi, d, loc: bracketed_root(evaluate, lo, hi, d, loc, jnp.asarray(TOL))  # noqa: E731
        return jax.vmap(one)(lo, hi, derivative, locate)

    def run(lo, hi, derivative, locate=None):
        locate = np.ones(len(lo), bool) if locate is None else locate
        root, at_lo, passes = solve(jnp.asarray(lo), jnp.asarray(hi), jnp.asarray(derivative), jnp.asarray(locate))
        return np.asarray(root), np.asarray(at_lo["t"]), np.asarray(passes)

    return run


def _bisection(fun, lo, hi, derivative):
    """Plain bisection to TOL / 2 on the sign of fun (or its rate), NaN where the ends have one sign."""
    value = jax.jit(jax.vmap(lambda t, d: jnp.where(d, jax.grad(fun)(t), fun(t))))
    target = lambda t: np.asarray(value(jnp.asarray(t), jnp.asarray(derivative)))  # noqa: E731
    sign_lo = np.sign(target(lo))
    bracketed = sign_lo * np.sign(target(hi)) <= 0
    lo, hi = lo.copy(), hi.copy()
    while np.max(hi - lo) > TOL / 2:
        mid = 0.5 * (lo + hi)
        same = np.sign(target(mid)) == sign_lo
        lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
    return np.where(bracketed, 0.5 * (lo + hi), np.nan)


def _brackets(rng, roots, per_root=4):
    """Brackets of widths 2e-4 .. 4e-2 s (two sample steps of 1e-4 .. 2e-2 s), each about one
    of ``roots`` (not necessarily holding only that one), and as many beside them."""
    centre = np.repeat(roots, per_root)
    width = 2.0 * 10.0 ** rng.uniform(-4.0, np.log10(2e-2), len(centre))
    lo = centre - rng.uniform(0.0, 1.0, len(centre)) * width
    beside = lo + rng.choice([-1.0, 1.0], len(centre)) * width * rng.uniform(1.0, 3.0, len(centre))
    lo = np.concatenate([lo, beside])
    return lo, lo + np.concatenate([width, width])


def _sign_changes(fun, derivative, span=(-4.0, 4.0), samples=800_001):
    """The sign changes of fun (or of its rate) on a fine grid over span: roots to 1e-5 s."""
    t = np.linspace(*span, samples)
    target = jax.jit(jax.vmap(jax.grad(fun) if derivative else fun))
    f = np.sign(np.asarray(target(jnp.asarray(t))))
    k = np.nonzero(f[:-1] * f[1:] <= 0)[0]
    return 0.5 * (t[k] + t[k + 1])


def test_hermite_interpolant_reproduces_a_cubic_and_its_derivatives(rng):
    coefficients = rng.normal(size=(20, 4))
    a, width = rng.uniform(-1.0, 1.0, 20), 10.0 ** rng.uniform(-4.0, -1.0, 20)
    u = rng.uniform(0.0, 1.0, 20)
    poly = [np.polynomial.Polynomial(c) for c in coefficients]
    ends = [(p(x), p.deriv()(x), p(x + w), p.deriv()(x + w)) for p, x, w in zip(poly, a, width)]
    va, ra, vb, rb = (np.array(column) for column in zip(*ends))
    value, rate, curvature = (np.asarray(x) for x in hermite(va, ra, vb, rb, width, u))
    t = a + u * width
    np.testing.assert_allclose(value, [p(x) for p, x in zip(poly, t)], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(rate, [p.deriv()(x) for p, x in zip(poly, t)], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(curvature, [p.deriv(2)(x) for p, x in zip(poly, t)], rtol=1e-5, atol=1e-6)


def testhermite_root_is_the_interpolants_sign_change(rng):
    roots = rng.uniform(0.05, 0.95, 50)
    width = 10.0 ** rng.uniform(-4.0, -1.0, 50)
    # f(t) = (u - root) (1 + u^2) in u = t / width: a cubic, reproduced by the interpolant
    va, vb = -roots, 2.0 * (1.0 - roots)
    ra, rb = 1.0 / width, (4.0 - 2.0 * roots) / width
    u = np.asarray(hermite_root(va, ra, vb, rb, width, np.zeros(50, bool)))
    np.testing.assert_allclose(u, roots, atol=1e-11)
    # its derivative 1 + 3 u^2 - 2 root u > 0 has no sign change: any u, but in [0, 1]
    u_rate = np.asarray(hermite_root(va, ra, vb, rb, width, np.ones(50, bool)))
    assert np.all((u_rate >= 0.0) & (u_rate <= 1.0))


SMOOTH = [
    pytest.param(lambda t: jnp.sin(3.0 * (t - 0.3)) + 0.2 * jnp.sin(40.0 * t), id="two-sines"),
    pytest.param(lambda t: jnp.exp(t) - 1.5 + 0.3 * jnp.cos(25.0 * t), id="exp-cos"),
    pytest.param(lambda t: jnp.tanh(50.0 * jnp.sin(t - 0.2)) * (1.0 + t**2) + 0.1 * jnp.sin(9.0 * t), id="steep-tanh"),
]


@pytest.mark.parametrize("fun", SMOOTH)
@pytest.mark.parametrize("derivative", [False, True], ids=["zero", "zero-of-rate"])
def test_agrees_with_bisection_on_random_brackets(fun, derivative, rng):
    roots = _sign_changes(fun, derivative)
    assert len(roots) >= 3, "the function must have roots to locate"
    lo, hi = _brackets(rng, roots)
    flags = np.full(len(lo), derivative)
    root, at_lo, passes = _solver(fun)(lo, hi, flags)
    reference = _bisection(fun, lo, hi, flags)
    np.testing.assert_array_equal(np.isnan(root), np.isnan(reference))
    found = np.isfinite(root)
    assert found.sum() >= 4 * len(roots) and (~found).sum() >= len(roots)
    assert np.max(np.abs(root - reference)[found]) <= TOL
    assert np.all((root[found] >= lo[found]) & (root[found] <= hi[found]))
    np.testing.assert_array_equal(at_lo, lo)
    # no sign change: decided at the two ends; simple roots: a few passes
    assert np.all(passes[~found] == 2)
    assert np.median(passes[found]) <= 6 and np.max(passes[found]) <= 9


def test_a_jump_across_zero_is_located_at_the_jump():
    # the dense output jumps by RK4's local error where the nearest sample changes; a sign
    # change at a jump is where bisection ends, and Newton cannot converge there
    jump = 0.123456789
    fun = lambda t: jnp.where(t < jump, -1e-9, 1e-9) + 1e-12 * (t - jump)  # noqa: E731
    lo, hi = _brackets(np.random.default_rng(3), np.array([jump]), per_root=50)
    lo, hi = lo[:50], hi[:50]
    root, _, passes = _solver(fun)(lo, hi, np.zeros(50, bool))
    np.testing.assert_allclose(root, _bisection(fun, lo, hi, np.zeros(50, bool)), atol=TOL, rtol=0)
    assert np.all(np.abs(root - jump) <= TOL) and np.all((root >= lo) & (root <= hi))
    assert np.all(passes <= 2 + 3 * np.ceil(np.log2(2.0 * (hi - lo) / TOL)))


@pytest.mark.parametrize("derivative", [False, True], ids=["triple-zero", "triple-zero-of-rate"])
def test_a_multiple_root_converges_within_the_cap(derivative):
    # (t - c)^3 (or the rate of (t - c)^4): Newton converges only linearly, the safeguard
    # bisects; t - c is exact near c, so the sign change is exactly at c
    c = 0.3
    fun = (lambda t: (t - c) ** 4) if derivative else (lambda t: (t - c) ** 3)
    lo, hi = _brackets(np.random.default_rng(4), np.array([c]), per_root=50)
    lo, hi = lo[:50], hi[:50]
    flags = np.full(50, derivative)
    root, _, passes = _solver(fun)(lo, hi, flags)
    assert np.all(np.abs(root - c) <= TOL)
    np.testing.assert_allclose(root, _bisection(fun, lo, hi, flags), atol=TOL, rtol=0)
    assert np.all(passes < 2 + 3 * np.ceil(np.log2(2.0 * (hi - lo) / TOL)))


def test_ends_decide_no_root_an_exact_zero_and_describe_only():
    fun = lambda t: t - 0.5  # noqa: E731
    run = _solver(fun)
    lo = np.array([0.1, 0.5, 0.49, 0.2])
    hi = np.array([0.11, 0.51, 0.5, 0.2])
    root, at_lo, passes = run(lo, hi, np.zeros(4, bool), np.array([True, True, True, False]))
    assert np.isnan(root[0]) and passes[0] == 2  # one sign: no root
    assert root[1] == 0.5 and passes[1] == 2  # zero at lo: lo
    assert abs(root[2] - 0.5) <= TOL  # zero at hi: in the bracket
    assert root[3] == 0.2 and passes[3] == 1  # not locating: the state at lo only
    np.testing.assert_array_equal(at_lo, lo)


def test_padding_rows_of_a_chunk_make_no_pass():
    # in_chunks pads a chunk by repeating its last row: those rows are skipped, so a chunk
    # with one query costs that query's passes only
    fun = lambda t: t - 0.5  # noqa: E731

    def evaluate(t):
        return {"t": t}, fun(t), jnp.ones_like(t)

    def one(query, skip):
        lo, hi = query
        return bracketed_root(evaluate, lo, hi, jnp.bool_(False), jnp.bool_(True), jnp.asarray(TOL), skip)

    lo, hi = jnp.array([0.4, 0.45, 0.45, 0.45]), jnp.array([0.6, 0.55, 0.55, 0.55])
    root, _, passes = jax.jit(lambda lo, hi, row: over_queries(one, (lo, hi), row))(lo, hi, jnp.array([0, 1, 1, 1]))
    np.testing.assert_allclose(np.asarray(root[:2]), 0.5, atol=TOL)
    assert np.all(np.isnan(np.asarray(root[2:]))) and np.all(np.asarray(passes[2:]) == 0)
    assert np.all(np.asarray(passes[:2]) >= 3)


@pytest.mark.parametrize("fun", SMOOTH)
@pytest.mark.parametrize("derivative", [False, True], ids=["zero", "zero-of-rate"])
def test_ends_given_stand_for_the_two_end_passes(fun, derivative, rng):
    # a caller that knows the ends (values and rates, here exact) and that they bracket a sign
    # change: the same roots, two passes fewer; NaN ends: the two passes as before
    roots = _sign_changes(fun, derivative)
    lo, hi = _brackets(rng, roots)
    flags = np.full(len(lo), derivative)
    root, _, passes = _solver(fun)(lo, hi, flags)
    found = np.isfinite(root)
    lo, hi, root, passes, flags = lo[found], hi[found], root[found], passes[found], flags[found]

    def ends(t):  # the function's value and rate, also for the zero of its rate
        return jax.vmap(lambda x: jax.jvp(fun, (x,), (jnp.ones_like(x),)))(t)

    (va, ra), (vb, rb) = ends(jnp.asarray(lo)), ends(jnp.asarray(hi))
    known = jnp.stack([va, ra, vb, rb], axis=1)
    known = known.at[::5].set(jnp.nan)  # every fifth: not given

    def evaluate(t):
        value, rate = jax.jvp(fun, (t,), (jnp.ones_like(t),))
        return {}, value, rate

    solve = jax.jit(jax.vmap(lambda lo, hi, d, e: bracketed_root(evaluate, lo, hi, d, jnp.bool_(True), jnp.asarray(TOL), ends=e)))
    given_root, _, given_passes = (np.asarray(v) for v in solve(jnp.asarray(lo), jnp.asarray(hi), jnp.asarray(flags), known))
    assert np.max(np.abs(given_root - root)) <= TOL
    skipped = np.zeros(len(lo), bool)
    skipped[::5] = True
    np.testing.assert_array_equal(given_passes[skipped], passes[skipped])
    assert np.median(passes[~skipped] - given_passes[~skipped]) == 2
    assert np.all(given_passes[~skipped] >= 1)
