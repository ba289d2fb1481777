"""Small dense linear algebra, unrolled over static sizes (n <= 6 in scpm).

XLA:CPU sends ``jnp.linalg`` calls to LAPACK one small matrix at a time; the calls cost
more than the arithmetic for 1x1 to 6x6 systems and keep loops from compiling
natively. These versions are plain arithmetic that XLA fuses.
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from jax import Array


def solve_spd(matrix: Array, rhs: Array) -> Array:
    """Solve matrix @ x = rhs for a symmetric positive definite matrix, by LDL^T."""
    size = matrix.shape[0]
    lower: list[list[Any]] = [[None] * size for _ in range(size)]
    diagonal: list[Any] = [None] * size
    for j in range(size):
        diagonal[j] = matrix[j, j] - sum(lower[j][m] ** 2 * diagonal[m] for m in range(j))
        for i in range(j + 1, size):
            lower[i][j] = (matrix[i, j] - sum(lower[i][m] * lower[j][m] * diagonal[m] for m in range(j))) / diagonal[j]
    forward: list[Any] = []
    for i in range(size):
        forward.append(rhs[i] - sum(lower[i][m] * forward[m] for m in range(i)))
    solution: list[Any] = [None] * size
    for i in reversed(range(size)):
        solution[i] = forward[i] / diagonal[i] - sum(lower[m][i] * solution[m] for m in range(i + 1, size))
    return jnp.stack(solution)


def _eliminate(matrix: Array, rhs: Array | None):
    """Gaussian elimination with partial pivoting: (upper rows, reduced rhs, det sign)."""
    size = matrix.shape[0]
    rows = [matrix[i] for i in range(size)]
    values = [rhs[i] for i in range(size)] if rhs is not None else None
    sign = jnp.ones((), dtype=matrix.dtype)
    for j in range(size):
        for i in range(j + 1, size):  # bubble the largest pivot candidate up to row j
            swap = jnp.abs(rows[i][j]) > jnp.abs(rows[j][j])
            rows[i], rows[j] = jnp.where(swap, rows[j], rows[i]), jnp.where(swap, rows[i], rows[j])
            if values is not None:
                values[i], values[j] = jnp.where(swap, values[j], values[i]), jnp.where(swap, values[i], values[j])
            sign = jnp.where(swap, -sign, sign)
        # A zero pivot after pivoting means a zero column below the diagonal: nothing to
        # eliminate (factor 0), where 0 / 0 would turn a singular matrix's det into NaN.
        pivot = jnp.where(rows[j][j] == 0, jnp.ones((), dtype=matrix.dtype), rows[j][j])
        for i in range(j + 1, size):
            factor = rows[i][j] / pivot
            rows[i] = rows[i] - factor * rows[j]
            if values is not None:
                values[i] = values[i] - factor * values[j]
    return rows, values, sign


def solve_small(matrix: Array, rhs: Array) -> Array:
    """Solve matrix @ x = rhs for a small nonsingular square matrix."""
    size = matrix.shape[0]
    rows, values, _ = _eliminate(matrix, rhs)
    solution: list[Any] = [None] * size
    for i in reversed(range(size)):
        solution[i] = (values[i] - sum(rows[i][m] * solution[m] for m in range(i + 1, size))) / rows[i][i]
    return jnp.stack(solution)


def det(matrix: Array) -> Array:
    """Determinant without LAPACK: ``jnp.linalg.det``'s closed forms up to 3 x 3, else
    ``det_small``. Above 3 x 3 ``jnp.linalg.det`` is a LAPACK LU, whose batched kernel can
    deadlock XLA:CPU's thread pool on a 2-core machine (two of them at once, each waiting
    for the pool) and which a stored executable must not call before jaxlib initialises it."""
    return jnp.linalg.det(matrix) if matrix.shape[-1] <= 3 else det_small(matrix)


def det_small(matrix: Array) -> Array:
    """Determinant of a small square matrix (accurate to round-off of the row norms' product)."""
    rows, _, sign = _eliminate(matrix, None)
    out = sign
    for i in range(matrix.shape[0]):
        out = out * rows[i][i]
    return out


def _half_angle_cos_sin(y: Array, x: Array) -> tuple[Array, Array]:
    """(cos, sin) of 0.5 * atan2(y, x) from half-angle formulas: one sqrt, no trigonometry.

    Each branch takes the half-angle root that is >= sqrt(1/2), so neither divides by
    a small number; the floors at 1/2 only touch the branch that is not selected.
    """
    r = jnp.hypot(x, y)
    zero = r == 0
    safe = jnp.where(zero, 1.0, r)
    cos2, sin2 = jnp.where(zero, 1.0, x / safe), y / safe
    c1 = jnp.sqrt(jnp.maximum(0.5 * (1.0 + cos2), 0.5))  # |angle| <= pi / 4
    s2 = jnp.copysign(jnp.sqrt(jnp.maximum(0.5 * (1.0 - cos2), 0.5)), y)  # |angle| > pi / 4
    first = cos2 >= 0
    return jnp.where(first, c1, 0.5 * sin2 / s2), jnp.where(first, 0.5 * sin2 / c1, s2)


def _rotate(a: Array, vectors: Array, p: int, q: int) -> tuple[Array, Array]:
    """One Jacobi rotation that zeroes a[p, q]: rows and columns p, q change, as rank-one
    updates with one-hot vectors (plain arithmetic that fuses; ``.at[].set`` would scatter)."""
    c, s = _half_angle_cos_sin(2.0 * a[p, q], a[q, q] - a[p, p])
    e_p, e_q = (jnp.zeros(a.shape[0], dtype=a.dtype).at[k].set(1.0) for k in (p, q))
    row_p, row_q = a[p], a[q]
    a = a + jnp.outer(e_p, (c - 1.0) * row_p - s * row_q) + jnp.outer(e_q, s * row_p + (c - 1.0) * row_q)
    col_p, col_q = a[:, p], a[:, q]
    a = a + jnp.outer((c - 1.0) * col_p - s * col_q, e_p) + jnp.outer(s * col_p + (c - 1.0) * col_q, e_q)
    vec_p, vec_q = vectors[:, p], vectors[:, q]
    vectors = vectors + jnp.outer((c - 1.0) * vec_p - s * vec_q, e_p) + jnp.outer(s * vec_p + (c - 1.0) * vec_q, e_q)
    return a, vectors


def symmetric_eigen(matrix: Array, sweeps: int | None = None, *, until_converged: bool = False) -> tuple[Array, Array]:
    """Eigenvalues (unsorted) and eigenvectors (columns) of a small symmetric matrix.

    Cyclic Jacobi rotations; one rotation is exact for 2 x 2, and the default number of
    sweeps reaches float64 round-off for the sizes scpm meets. Up to 3 x 3 the sweeps
    are unrolled; above, one sweep (its rotations unrolled) is the body of a
    ``fori_loop``: six unrolled sweeps of a 6 x 6 matrix were two thirds of the HEXA's
    torque program.

    ``until_converged``: above 2 x 2, ``sweeps`` becomes the most sweeps, and a
    ``while_loop`` stops once every off-diagonal element is below the round-off of its
    two diagonal elements, a_pq^2 <= eps^2 |a_pp a_qq| (the test that keeps small
    eigenvalues to high relative accuracy). Inside a compiled per-state loop a
    well-conditioned matrix then stops after the sweeps it needs, where a fixed count
    does every sweep for every matrix; under vmap the batch runs until its slowest matrix
    has converged.
    """
    size = matrix.shape[0]
    sweeps = (1 if size <= 2 else 6) if sweeps is None else sweeps
    pairs = [(p, q) for p in range(size) for q in range(p + 1, size)]

    def sweep(_, carry):
        a, vectors = carry
        for p, q in pairs:
            a, vectors = _rotate(a, vectors, p, q)
        return a, vectors

    carry = (matrix, jnp.eye(size, dtype=matrix.dtype))
    if until_converged and size > 2:
        eps2 = jnp.finfo(matrix.dtype).eps ** 2

        def unconverged(state):
            k, (a, _) = state
            off = jnp.stack([a[p, q] ** 2 - eps2 * jnp.abs(a[p, p] * a[q, q]) for p, q in pairs])
            return (k < sweeps) & jnp.any(off > 0.0)

        _, carry = jax.lax.while_loop(unconverged, lambda state: (state[0] + 1, sweep(0, state[1])), (0, carry))
    elif size <= 3:
        for k in range(sweeps):
            carry = sweep(k, carry)
    else:
        carry = jax.lax.fori_loop(0, sweeps, sweep, carry)
    a, vectors = carry
    return jnp.diagonal(a), vectors
