"""Roots of a scalar function of time in a bracket, from its values and rates at single times.

Event location (:mod:`scpm.sc.dense`) needs the time where an event measure, or its
rate for a touching, changes sign between two samples. The flow gives the measure and
its exact time derivative at any time, but each evaluation is a dense-output RK4 step
with the measures' Jacobians: the cost is the number of evaluations. The sign change of
the cubic Hermite interpolant of the ends' values and rates (:func:`hermite_root`) is a
first estimate, which safeguarded Newton steps on the true function polish
(:func:`bracketed_root`): a few evaluations a root where bisection to 1e-12 s takes
about 40. Nothing here knows of mechanisms: ``evaluate`` is any traceable function.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from scpm._batching import over_batch


def hermite(va, ra, vb, rb, width, u):
    """The cubic Hermite interpolant p of a measure on [a, a + width] [s] from its values
    va, vb and rates ra, rb [1/s] at the ends, at u = (t - a) / width in [0, 1]:
    (p, p' [1/s], p'' [1/s^2])."""
    dv = (vb - va) / width
    value = va + width * (u * ra + u**2 * (3.0 * dv - 2.0 * ra - rb) + u**3 * (ra + rb - 2.0 * dv))
    rate = ra + u * (6.0 * dv - 4.0 * ra - 2.0 * rb) + u**2 * (3.0 * (ra + rb) - 6.0 * dv)
    curvature = ((6.0 * dv - 4.0 * ra - 2.0 * rb) + 2.0 * u * (3.0 * (ra + rb) - 6.0 * dv)) / width
    return value, rate, curvature


HERMITE_NEWTON = 4
"""Newton steps on the interpolant for the first estimate of a root, from the linear
interpolation of the ends: the estimate needs to be only as good as the interpolant, whose
error the polish on the flow then removes."""


def hermite_root(va, ra, vb, rb, width, derivative):
    """u in [0, 1] where the cubic Hermite interpolant (of :func:`hermite`) vanishes, or its
    derivative (``derivative``): Newton steps on the polynomial from the linear
    interpolation of its values at the ends, each kept in [0, 1]."""

    def target(u):
        value, rate, curvature = hermite(va, ra, vb, rb, width, u)
        return jnp.where(derivative, rate, value), jnp.where(derivative, curvature, rate)

    at_a, at_b = jnp.where(derivative, ra, va), jnp.where(derivative, rb, vb)
    u = jnp.clip(at_a / jnp.where(at_a == at_b, 1.0, at_a - at_b), 0.0, 1.0)
    for _ in range(HERMITE_NEWTON):  # unrolled: a handful of scalar operations each
        f, slope = target(u)
        step = f / (slope * width)
        u = jnp.clip(jnp.where(jnp.isfinite(step), u - step, u), 0.0, 1.0)
    return u


def bracketed_root(evaluate, lo, hi, derivative, locate, time_tol, skip=False, ends=None):
    """The sign change in [lo, hi] of a function or of its rate (``derivative``), from its
    values and rates at single times; and what ``evaluate`` gives at lo.

    ``evaluate(t)`` returns (pytree, value, rate [1/s]) at the time t [s]; its pytree at lo
    is returned. One while loop evaluates once per pass, so ``evaluate`` is traced once:
    pass 0 at lo (with ``locate`` false the loop stops there and the root is lo); pass 1 at
    hi, which decides whether [lo, hi] brackets a sign change (NaN if not; lo if the
    target is zero there). The first estimate is the sign change of the cubic Hermite
    interpolant of the function on [lo, hi] (of its derivative, for a rate) from the
    values and rates at the ends; each later pass takes a Newton step from the point it
    evaluated, safeguarded as Numerical Recipes' ``rtsafe``: a step that would leave the
    bracket, or that is not at most half the step before last, is a bisection instead.
    The bracket keeps a sign change (the update rule of plain bisection), so the root
    never leaves it. For a rate, whose derivative ``evaluate`` does not give, the slope
    of the first step is the interpolant's second derivative at the first estimate, and
    of the later ones the secant slope of the rate between the last two passes. The loop
    ends where the last step bounds the error below ``time_tol`` / 4 (the rules in the
    body; they hold at roots of multiplicity up to three), where the bracket is below
    ``time_tol`` / 2, at an exact zero, or after three passes per bisection that
    bisection alone would need (not reached in the tests); the root is then the step's
    end, which is in the bracket. With ``skip`` it makes no pass (a root of NaN).

    ``ends``, where given, stands for the two end passes: the caller knows a sign change
    is bracketed and has the function's values and rates at lo and hi from elsewhere
    (interpolated on samples, say), as [value at lo, rate at lo, value at hi, rate at hi];
    the first pass is then at the interpolant's estimate, and the ends' signs are those
    of its values (of its rates, for a rate), which must be those of the function there.

    Parameters
    ----------
    lo, hi, time_tol : Array, shape ()
        The bracket and the tolerance [s].
    derivative, locate, skip : Array of bool, shape ()
    ends : Array, shape (4,), optional
        Values and rates at lo and hi; NaN (or None) where not given.

    Returns
    -------
    root : Array, shape ()
        [s]; NaN where [lo, hi] brackets no sign change.
    at_lo : pytree
        ``evaluate``'s pytree at lo.
    passes : Array of int, shape ()
        Evaluations made.
    """
    width = hi - lo
    safe_width = jnp.maximum(width, jnp.finfo(width.dtype).tiny)
    bisections = jnp.ceil(jnp.log2(jnp.maximum(2.0 * width / time_tol, 1.0)))
    cap = 2 + 3 * bisections.astype(int)
    blank = jax.tree_util.tree_map(jnp.zeros_like, jax.eval_shape(evaluate, lo)[0])
    zero = jnp.zeros_like(lo)
    known = jnp.zeros(4, lo.dtype) if ends is None else jnp.nan_to_num(jnp.asarray(ends, lo.dtype))
    given = jnp.zeros((), bool) if ends is None else jnp.all(jnp.isfinite(jnp.asarray(ends)))
    skipped = jnp.where(given, 2, 0)  # the end passes that ``ends`` stands for
    state = {
        "k": skipped,  # passes made
        "time": jnp.where(given, _estimate(known, lo, hi, width, safe_width, derivative), lo),  # where the next pass evaluates
        "done": jnp.asarray(skip),
        "root": jnp.where(skip, jnp.nan, lo),
        "a": lo,  # the bracket, and the target (value or rate) at its ends
        "b": hi,
        "ta": jnp.where(given, jnp.where(derivative, known[1], known[0]), zero),
        "ends": known,  # value and rate at lo, then at hi
        "x_prev": jnp.where(given, hi, lo),  # the point of the pass before, its target
        "t_prev": jnp.where(given, jnp.where(derivative, known[3], known[2]), zero),
        "dx": width,  # the sizes of the last step and the one before [s]
        "dx_old": width,
        "newton": jnp.zeros((), bool),  # whether the last step was a Newton step, its slope [1/s^2]
        "slope": zero,
        "at_lo": blank,
    }

    def body(s):
        k, x = s["k"], s["time"]
        at_x, value, rate = evaluate(x)
        target = jnp.where(derivative, rate, value)
        first, second = k == 0, k == 1
        ends = jnp.where(
            first,
            jnp.stack([value, rate, zero, zero]),
            jnp.where(second, s["ends"].at[2:].set(jnp.stack([value, rate])), s["ends"]),
        )

        # pass 1: is a sign change bracketed; the first estimate, on the interpolant
        bracketed = jnp.sign(s["ta"]) * jnp.sign(target) <= 0
        estimate = _estimate(ends, lo, hi, width, safe_width, derivative)

        # passes 2, ...: a safeguarded Newton step from x
        same = jnp.sign(target) == jnp.sign(s["ta"])
        a, ta = jnp.where(same, x, s["a"]), jnp.where(same, target, s["ta"])
        b = jnp.where(same, s["b"], x)
        _, _, curvature = hermite(ends[0], ends[1], ends[2], ends[3], safe_width, (x - lo) / safe_width)
        secant = (target - s["t_prev"]) / (x - s["x_prev"])
        slope = jnp.where(derivative, jnp.where(k == 2, curvature, secant), rate)
        step = -target / slope
        take = (x + step >= a) & (x + step <= b) & (jnp.abs(step) <= 0.5 * s["dx_old"])
        proposal = jnp.where(take, x + step, 0.5 * (a + b))
        # When to stop (m: the root's multiplicity, where Newton converges linearly and
        # leaves an error of about (m - 1) d after a step of size d):
        # - Newton on a value: a step below tol / 2 that is a quarter of the Newton step
        #   before it or less (superlinear: error below d / 3), a step whose quadratic error
        #   estimate is below tol / 64 (below), or below tol / 16 (error below tol / 4 for m <= 5);
        # - secant on a rate: a step below tol / 2 whose slope agrees with the one before it
        #   to 10 % (where the slope keeps falling, at a multiple root, a slope between
        #   distant points overestimates the slope at the point and the step underestimates
        #   the error), or below tol / 32 from a point within tol / 4 of the one before (an
        #   error below tol / 4 for m <= 3);
        # - a bracket below tol / 2.
        polishing = s["newton"] & (jnp.abs(step) <= 0.5 * time_tol)
        superlinear = polishing & (jnp.abs(step) <= 0.25 * s["dx"])
        # quadratic: the error after the step, |f'' / (2 f')| step^2 near a simple root (f'' the
        # interpolant's), below tol / 64; at a root of multiplicity m <= 8 the estimate is low by
        # 2 m at most, and near one f' vanishes faster than the interpolant's f''
        quadratic = jnp.abs(curvature) * step**2 <= jnp.abs(rate) * time_tol / 32.0
        newton_done = superlinear | quadratic | (jnp.abs(step) <= time_tol / 16.0)
        steady = polishing & (jnp.abs(slope - s["slope"]) <= 0.1 * jnp.abs(slope))
        close = (jnp.abs(step) <= time_tol / 32.0) & (jnp.abs(x - s["x_prev"]) <= 0.25 * time_tol)
        converged = (take & jnp.where(derivative, steady | close, newton_done)) | (b - a <= 0.5 * time_tol)
        exact = target == 0

        passes = k + 1
        done = jnp.where(
            first,
            ~locate,
            jnp.where(second, ~bracketed | (s["ta"] == 0), exact | converged | (passes >= cap)),
        )
        root = jnp.where(
            first,
            lo,
            jnp.where(second, jnp.where(bracketed, lo, jnp.nan), jnp.where(exact, x, proposal)),
        )
        ends_of_bracket = first | second
        return {
            "k": passes,
            "time": jnp.where(first, hi, jnp.where(second, estimate, proposal)),
            "done": done,
            "root": root,
            "a": jnp.where(ends_of_bracket, lo, a),
            "b": jnp.where(ends_of_bracket, hi, b),
            "ta": jnp.where(first, target, jnp.where(second, s["ta"], ta)),
            "ends": ends,
            "x_prev": x,
            "t_prev": target,
            "dx": jnp.where(ends_of_bracket, width, jnp.where(take, jnp.abs(proposal - x), 0.5 * (b - a))),
            "dx_old": jnp.where(ends_of_bracket, width, s["dx"]),
            "newton": ~ends_of_bracket & take,
            "slope": slope,
            "at_lo": jax.tree_util.tree_map(lambda new, old: jnp.where(first, new, old), at_x, s["at_lo"]),
        }

    out = jax.lax.while_loop(lambda s: ~s["done"], body, state)
    return out["root"], out["at_lo"], out["k"] - skipped


def _estimate(ends, lo, hi, width, safe_width, derivative):
    """The first estimate of the root in (lo, hi): the sign change of the interpolant of ``ends``
    (:func:`hermite_root`), or the bracket's middle where that is not inside it."""
    estimate = lo + hermite_root(ends[0], ends[1], ends[2], ends[3], safe_width, derivative) * width
    return jnp.where((estimate > lo) & (estimate < hi), estimate, 0.5 * (lo + hi))


def over_queries(one, queries, row, batching: str = "map"):
    """``one(query, skip)`` over the leading axis of the pytree ``queries``.

    With ``batching = "map"`` (a CPU's, :mod:`scpm._batching`) one query after the other:
    each runs its own loop, so its passes are its own, where vmapped every query would run
    as many passes as the slowest of its chunk (a multiple root, where the polish falls
    back to bisection, takes several times the passes of a simple one). With ``"vmap"``
    (an accelerator's) all at once. ``row`` (int, one per query) numbers the queries:
    ``in_chunks`` pads a chunk by repeating its last row, and a query whose row repeats
    the one before it is padding, skipped.
    """
    skip = jnp.concatenate([jnp.zeros(1, bool), row[1:] == row[:-1]])
    return over_batch(lambda query: one(*query), (queries, skip), batching)


__all__ = ["HERMITE_NEWTON", "bracketed_root", "hermite", "hermite_root", "over_queries"]
