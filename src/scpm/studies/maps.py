"""Singularity maps: DK and IK determinants and the conditioning over a grid of outputs.

For every output pose x of a grid and every working mode (IK branch per sub-chain),
the active joints come from the closed-form inverse kinematics (eq. (3)),
theta_a = IK(x, mode), and at (x, theta_a):

* det D_x f, the direct-kinematics (DK) determinant: its zero set is the DK locus;
* det D_theta f = prod_i df_i/dtheta_ai (D_theta f is diagonal, Proposition 1): the
  IK locus, which for the five-bar and the 3-RRR is the boundary of a leg's reach;
* cond(D_x f) = sigma_max / sigma_min, large near the DK locus;
* reachability, every sub-chain's ``reach_margin(x) >= 0``.

The whole grid is one compiled, vmapped program over the points (no Python per
point); derivatives come from automatic differentiation of ``mech.constraint``.
Outside the reachable workspace the IK has no solution: there every value is NaN and
``reachable`` is False, so nothing meaningless looks like data.
"""

from __future__ import annotations

import dataclasses
import itertools
from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
from jax import Array

from scpm._arrays import device_array
from scpm._batching import default_batching
from scpm._linalg import symmetric_eigen
from scpm.errors import ArgumentError
from scpm.mechanisms.base import Mechanism
from scpm.mechanisms.legs.robot import LegRobot
from scpm.sc.nullspace import output_jacobian


def working_modes(n: int) -> np.ndarray:
    """Every working mode of an n-leg mechanism, shape (2**n, n), entries +1/-1 (+1 first)."""
    return np.array(list(itertools.product((1, -1), repeat=n)), dtype=int)


def _permutation_sign(perm: tuple[int, ...]) -> int:
    inversions = sum(perm[i] > perm[j] for i in range(len(perm)) for j in range(i + 1, len(perm)))
    return -1 if inversions % 2 else 1


def determinant(matrix: Array) -> Array:
    """det of a small square matrix by the Leibniz sum, unrolled over the static size.

    No division, so it is exact zero-safe where elimination would meet a zero pivot
    (the five-bar's coincident elbows make a whole column of D_x f vanish). n! terms:
    meant for n <= 4.
    """
    size = matrix.shape[0]
    total = jnp.zeros((), dtype=matrix.dtype)
    for perm in itertools.permutations(range(size)):
        term = jnp.asarray(float(_permutation_sign(perm)), dtype=matrix.dtype)
        for row, column in enumerate(perm):
            term = term * matrix[row, column]
        total = total + term
    return total


def gram_eigenvalues(gram: Array) -> Array:
    """Eigenvalues of a symmetric positive semi-definite matrix, descending, clipped at 0.

    Closed form for 2 x 2 and 3 x 3 (the trigonometric solution of the characteristic
    cubic), which compiles far faster than unrolled Jacobi sweeps; Jacobi otherwise.
    """
    size = gram.shape[0]
    if size == 2:
        mean = 0.5 * (gram[0, 0] + gram[1, 1])
        radius = jnp.sqrt((0.5 * (gram[0, 0] - gram[1, 1])) ** 2 + gram[0, 1] ** 2)
        values = jnp.stack([mean + radius, mean - radius])
    elif size == 3:
        q = jnp.trace(gram) / 3.0
        off = gram[0, 1] ** 2 + gram[0, 2] ** 2 + gram[1, 2] ** 2
        p = jnp.sqrt(((gram[0, 0] - q) ** 2 + (gram[1, 1] - q) ** 2 + (gram[2, 2] - q) ** 2 + 2.0 * off) / 6.0)
        scaled = (gram - q * jnp.eye(3, dtype=gram.dtype)) / jnp.maximum(p, jnp.finfo(gram.dtype).tiny)
        angle = jnp.arccos(jnp.clip(0.5 * determinant(scaled), -1.0, 1.0)) / 3.0
        first = q + 2.0 * p * jnp.cos(angle)
        last = q + 2.0 * p * jnp.cos(angle + 2.0 * jnp.pi / 3.0)
        values = jnp.stack([first, 3.0 * q - first - last, last])
    else:
        values = -jnp.sort(-symmetric_eigen(gram)[0])
    return jnp.maximum(values, 0.0)


def point_measures(mech: Mechanism, x: Array, working_mode: Array) -> dict[str, Array]:
    """Singularity measures at one output pose for one working mode.

    Parameters
    ----------
    x : Array, shape (n,)
        Output coordinates (m, and rad for an orientation).
    working_mode : Array, shape (n,)
        IK branch per sub-chain, +1 or -1.

    Returns
    -------
    dict
        ``det_dk`` () = det D_x f, ``dk_measure`` () = det D_x f / prod |rows of
        D_x f| in [-1, 1], ``det_ik`` () = det D_theta f, ``cond_dk`` () =
        cond(D_x f) (>= 1; inf-free: capped where sigma_min underflows),
        ``reachable`` () bool, ``theta_a`` (n,) [rad or m, ``mech.actuator_units``].
        Non-reachable: NaN values.
    """
    reachable = jnp.all(mech.reach_margin(x) >= 0.0)
    theta_a = mech.inverse_kinematics(x, working_mode)
    d_x_f = output_jacobian(mech, x, theta_a)
    # D_theta f is diagonal: one directional derivative along all of theta_a gives it.
    _, d_theta_f = jax.jvp(lambda th: mech.constraint(x, th), (theta_a,), (jnp.ones_like(theta_a),))
    det_dk = determinant(d_x_f)
    # Singular values of D_x f from the eigenvalues of its Gram matrix, sigma_min from the
    # determinant: float64 resolves it to eps * sigma_max, the eigenvalue only to sqrt(eps).
    descending = gram_eigenvalues(d_x_f.T @ d_x_f)
    tiny = jnp.finfo(x.dtype).tiny
    sigma_max = jnp.sqrt(descending[0])
    sigma_min = jnp.abs(det_dk) / jnp.maximum(jnp.prod(jnp.sqrt(descending[:-1])), tiny)
    cond = sigma_max / jnp.maximum(sigma_min, sigma_max * jnp.finfo(x.dtype).eps ** 2 + tiny)
    nan = jnp.asarray(jnp.nan, dtype=x.dtype)
    row_norms = jnp.prod(jnp.sqrt(jnp.sum(d_x_f**2, axis=1)))
    return {
        "det_dk": jnp.where(reachable, det_dk, nan),
        "dk_measure": jnp.where(reachable, det_dk / jnp.maximum(row_norms, tiny), nan),
        "det_ik": jnp.where(reachable, jnp.prod(d_theta_f), nan),
        "cond_dk": jnp.where(reachable, cond, nan),
        "reachable": reachable,
        "theta_a": jnp.where(reachable, theta_a, nan),
    }


BLOCK = 128
"""Points per vectorised block on a CPU: a block's intermediates stay in cache, where one vmap
over the whole grid would stream every intermediate array of 1e6 points through memory (6x slower)."""

ACCELERATOR_BLOCK = 65536
"""Points per vectorised block on an accelerator (``batching = "vmap"``, :mod:`scpm._batching`):
enough lanes to fill a GPU, a bounded share of its memory."""


@partial(jax.jit, static_argnames=("batching",))
def _grid_measures(mech, axes: tuple, fixed: Array, free: Array, working_mode: Array, batching: str = "map"):
    """point_measures over the Cartesian product of ``axes``; shape (len(axes[-1]), ..., len(axes[0]))."""
    # Meshgrid inside the program: the 1e6 points never cross the host boundary.
    mesh = jnp.meshgrid(*axes[::-1], indexing="ij")[::-1]  # last axis varies fastest
    shape = mesh[0].shape
    coords = jnp.broadcast_to(fixed, shape + fixed.shape)
    for column, values in zip(free, mesh):
        coords = coords.at[..., column].set(values)
    flat = coords.reshape(-1, fixed.shape[0])
    block = ACCELERATOR_BLOCK if batching == "vmap" else BLOCK
    out = jax.lax.map(lambda x: point_measures(mech, x, working_mode), flat, batch_size=block)
    return {k: v.reshape(shape + v.shape[1:]) for k, v in out.items()}


@dataclasses.dataclass(frozen=True)
class SingularityMap:
    """Singularity measures on a grid, per working mode.

    Attributes
    ----------
    axes : tuple of ndarray
        Grid coordinates of each free output coordinate, in the order of ``free``.
    free : tuple of int
        Which output coordinates vary (e.g. (0, 1) for x and y).
    fixed : ndarray, shape (n,)
        The output pose supplying the coordinates that do not vary (e.g. phi).
    working_modes : ndarray, shape (M, n)
    arrays : dict of ndarray
        ``det_dk``, ``dk_measure``, ``det_ik``, ``cond_dk`` (M, *grid) float, ``reachable`` (M, *grid)
        bool, ``theta_a`` (M, *grid, n); grid = (len(axes[-1]), ..., len(axes[0])),
        image order (rows along the second axis, columns along the first).
    """

    axes: tuple
    free: tuple
    fixed: np.ndarray
    working_modes: np.ndarray
    arrays: dict

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    def to_npz_dict(self) -> dict[str, np.ndarray]:
        names = ("x", "y", "phi")
        out = {f"axis_{names[c] if c < len(names) else c}": np.asarray(a) for c, a in zip(self.free, self.axes)}
        out.update(free=np.asarray(self.free), fixed=self.fixed, working_modes=self.working_modes, **self.arrays)
        return out


def singularity_map(
    mech: Mechanism,
    axes,
    *,
    free=(0, 1),
    fixed=None,
    modes=None,
) -> SingularityMap:
    """Evaluate the singularity measures on a grid of output poses.

    Parameters
    ----------
    mech : Mechanism
    axes : sequence of array_like
        One 1-D array of coordinates per free output coordinate (m or rad).
    free : sequence of int
        Indices of the output coordinates that ``axes`` span.
    fixed : array_like, shape (n,), optional
        Values of the other coordinates (default 0), e.g. the plate angle phi of a
        3-RRR slice.
    modes : array_like, shape (M, n), optional
        Working modes to map (default: every distinct one of the 2**n; a mode whose
        inverse kinematics gives the same theta_a everywhere on the grid as an earlier
        one is left out, so a leg-length robot, whose legs have one branch, has one).

    Returns
    -------
    SingularityMap
    """
    n = mech.n
    free = tuple(int(c) for c in free)
    if len(free) != len(axes) or len(set(free)) != len(free) or not all(0 <= c < n for c in free):
        raise ValueError(f"free: expected {len(axes)} distinct coordinate indices below {n}, got {free}")
    axes = tuple(np.asarray(a, dtype=float) for a in axes)
    fixed = np.zeros(n) if fixed is None else np.asarray(fixed, dtype=float)
    distinct = modes is None
    modes = working_modes(n) if modes is None else np.asarray(modes, dtype=int).reshape(-1, n)
    per_mode = [
        jax.device_get(
            _grid_measures(
                mech,
                tuple(device_array(a) for a in axes),
                device_array(fixed),
                device_array(free),
                device_array(mode),
                batching=default_batching(),
            )
        )
        for mode in modes
    ]
    if distinct:
        keep = [
            j
            for j, p in enumerate(per_mode)
            if not (
                np.any(p["reachable"])
                and any(np.array_equal(p["theta_a"], per_mode[i]["theta_a"], equal_nan=True) for i in range(j))
            )
        ]
        modes, per_mode = modes[keep], [per_mode[j] for j in keep]
    arrays = {k: np.stack([np.asarray(p[k]) for p in per_mode]) for k in per_mode[0]}
    return SingularityMap(axes=axes, free=free, fixed=fixed, working_modes=modes, arrays=arrays)


@jax.jit
def _modes_along(mech, x: Array, theta_a: Array) -> Array:
    return jax.vmap(mech.working_mode)(x, theta_a)


def trajectory_working_modes(mech: Mechanism, x, theta_a) -> np.ndarray:
    """The working mode of every state of a trajectory (one compiled, vmapped program).

    Parameters
    ----------
    x : array_like, shape (N, n)
        Output poses along the trajectory (m, and rad for an orientation).
    theta_a : array_like, shape (N, n)
        Active joints there [rad or m, ``mech.actuator_units``].

    Returns
    -------
    ndarray, shape (N, n)
        ``mech.working_mode`` per state: the IK branch of each sub-chain, +1 or -1.
    """
    return np.asarray(_modes_along(mech, device_array(x), device_array(theta_a)))


def default_extent(mech: Mechanism) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) [m] that holds every reachable output position, with a 5 % margin.

    Each leg keeps its platform attachment P_i within a box (its leg type's ``reach_box``:
    A_i -+ (l_i + m_i) for an arm and its rod, the slider's travel along its axis widened by
    the rod, A_i -+ rho_max for a leg of actuated length), and the platform origin lies within
    |c_i| of P_i (at P_i - c_i for a platform that only translates). A reachable pose is
    within reach of every leg, so the window is where the legs' boxes overlap. A coordinate
    that no leg bounds (leg lengths or sliders without a stroke limit) spans the size of the
    base (its diameter) beyond the base points; where the boxes do not overlap, so that no
    pose is reachable, the window is their union.

    Raises
    ------
    ArgumentError
        For a mechanism not built from legs (:class:`scpm.mechanisms.legs.LegRobot`), whose
        reach is unknown here: give the extent.
    """
    if not isinstance(mech, LegRobot):
        raise ArgumentError(f"mech: a {type(mech).__name__} is not built from legs, so its reach is unknown; give the extent")
    lo, hi = mech.leg.reach_box(mech.output, mech.legs)
    plate = np.asarray(mech.legs.plate)
    if mech.output.rotates:
        radius = np.linalg.norm(plate, axis=1)[:, None]
        lo, hi = lo - radius, hi + radius
    else:
        lo, hi = lo - plate, hi - plate
    lo, hi = lo[:, :2], hi[:, :2]
    low, high = lo.max(axis=0), hi.min(axis=0)
    if np.any(low > high):
        low, high = lo.min(axis=0), hi.max(axis=0)
    base = np.asarray(mech.legs.base)[:, :2]
    size = np.linalg.norm(base[:, None, :] - base[None, :, :], axis=-1).max()
    margin = (size if size > 0 else 1.0) + np.linalg.norm(plate, axis=1).max()
    low = np.where(np.isfinite(low), low, base.min(axis=0) - margin)
    high = np.where(np.isfinite(high), high, np.maximum(base.max(axis=0), low) + margin)
    pad = 0.05 * (high - low)
    return float(low[0] - pad[0]), float(high[0] + pad[0]), float(low[1] - pad[1]), float(high[1] + pad[1])


def zero_crossings(values: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Points where a gridded field changes sign between neighbours, by linear interpolation.

    Parameters
    ----------
    values : ndarray, shape (len(ys), len(xs))
        NaN where undefined (such edges are skipped).
    Returns
    -------
    ndarray, shape (k, 2)
        (x, y) of each sign change along a grid row or column.
    """
    points = []
    for axis in (0, 1):
        a = values[:-1, :] if axis == 0 else values[:, :-1]
        b = values[1:, :] if axis == 0 else values[:, 1:]
        rows, cols = np.nonzero((np.sign(a) * np.sign(b) < 0) & np.isfinite(a) & np.isfinite(b))
        w = a[rows, cols] / (a[rows, cols] - b[rows, cols])
        if axis == 0:
            x, y = xs[cols], ys[rows] + w * (ys[rows + 1] - ys[rows])
        else:
            x, y = xs[cols] + w * (xs[cols + 1] - xs[cols]), ys[rows]
        points.append(np.stack([x, y], axis=1))
    return np.concatenate(points)


def touching_points(measure: np.ndarray, xs: np.ndarray, ys: np.ndarray, *, screen: float = 0.05) -> np.ndarray:
    """Zeros without a sign change (even order) of a gridded normalised determinant.

    A contour at level 0 misses them: along the five-bar's coincident-elbow curve
    det D_x f touches zero without changing sign. Along every grid row and column, a
    local minimum of |measure| below ``screen`` between two samples of the same sign is
    kept when the parabola through the three samples reaches zero (to 1e-3 of the
    neighbours' size): a double zero fits a parabola exactly, a positive minimum does not.

    Returns
    -------
    ndarray, shape (k, 2)
        (x, y) of the parabola's vertex for each accepted minimum.
    """
    points = []
    for axis in (0, 1):
        v = measure if axis == 1 else measure.T
        left, mid, right = v[:, :-2], v[:, 1:-1], v[:, 2:]
        mag = np.abs(mid)
        same = (np.sign(left) == np.sign(mid)) & (np.sign(right) == np.sign(mid)) & np.isfinite(left + mid + right)
        is_min = same & (mag <= np.abs(left)) & (mag < np.abs(right)) & (mag < screen)
        curvature = left - 2.0 * mid + right
        with np.errstate(divide="ignore", invalid="ignore"):
            shift = np.where(curvature != 0, 0.5 * (left - right) / curvature, 0.0)
            vertex = mid - 0.25 * (left - right) * shift
        neighbours = np.maximum(np.abs(left), np.abs(right))
        accept = is_min & (np.abs(vertex) <= 1e-3 * neighbours + 1e-12) & (np.abs(shift) <= 1.0)
        rows, cols = np.nonzero(accept)
        along = xs if axis == 1 else ys
        across = ys if axis == 1 else xs
        step = along[1] - along[0]
        position = along[cols + 1] + shift[rows, cols] * step
        pair = (position, across[rows]) if axis == 1 else (across[rows], position)
        points.append(np.stack(pair, axis=1))
    return np.concatenate(points)


def reachable_extent(mech: Mechanism, extent=None, *, resolution: int = 200) -> tuple[float, float, float, float]:
    """The bounding box of the reachable points of ``extent`` (default :func:`default_extent`), 5 % margin."""
    xmin, xmax, ymin, ymax = default_extent(mech) if extent is None else extent
    xs, ys = np.linspace(xmin, xmax, resolution), np.linspace(ymin, ymax, resolution)
    reach = singularity_map(mech, (xs, ys), modes=np.ones((1, mech.n)))["reachable"][0]
    if not reach.any():
        return xmin, xmax, ymin, ymax
    cols, rows = np.nonzero(reach.any(axis=0))[0], np.nonzero(reach.any(axis=1))[0]
    lo = np.array([xs[max(cols[0] - 1, 0)], ys[max(rows[0] - 1, 0)]])
    hi = np.array([xs[min(cols[-1] + 1, resolution - 1)], ys[min(rows[-1] + 1, resolution - 1)]])
    pad = 0.05 * (hi - lo)
    return float(lo[0] - pad[0]), float(hi[0] + pad[0]), float(lo[1] - pad[1]), float(hi[1] + pad[1])
