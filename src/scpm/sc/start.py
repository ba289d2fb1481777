"""Start states on the closure: q0 = [s, theta_a] from explicit coordinates or a working mode.

An actuated coordinate is an angle [rad] or a length [m] (``Mechanism.actuator_units``):
an explicit angle matches a solution modulo 2 pi and keeps its turn, a length matches
as it is.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from scpm._arrays import device_array
from scpm._cache import QUICK, cached_jit
from scpm.errors import ScpmError
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path

ANGLE_MATCH = 1e-3
"""Explicit start coordinates must lie this close to an inverse-kinematics solution [rad
for an angle, modulo 2 pi; m for a length]."""


class StartStateError(ScpmError, ValueError):
    """No start state on the closure; ``argument`` names the offending argument of :func:`start_state`."""

    def __init__(self, argument: str, message: str):
        super().__init__(message)
        self.argument = argument


@cached_jit(compiler_options=QUICK)
def inverse_kinematics_branches(mechanism: Mechanism, path: Path, s):
    """x = g(s), the reach margins and both IK branches of every sub-chain, compiled once.

    Arrays of shapes (n,), (n,), (n,), (n,); ``s`` may carry leading batch axes under vmap.
    """
    x = path.point(s)
    ones = jnp.ones(mechanism.n, dtype=int)
    return x, mechanism.reach_margin(x), mechanism.inverse_kinematics(x, ones), mechanism.inverse_kinematics(x, -ones)


def start_state(mechanism: Mechanism, path: Path, s: float, *, theta_a=None, working_mode=None) -> np.ndarray:
    """q0 = [s, theta_a] on the closure, shape (n+1,), from explicit angles or a working mode.

    Parameters
    ----------
    s : float
        Path parameter of the start.
    theta_a : array_like, shape (n,), optional
        Active joint coordinates [rad for an angle, m for a length]; each must lie within
        ``ANGLE_MATCH`` of an inverse-kinematics solution (an angle modulo 2 pi) and is
        replaced by it, so that h(q0) = 0 to round-off.
    working_mode : array_like of +1/-1, shape (n,), optional
        Branch of each sub-chain's inverse kinematics, instead of ``theta_a``. Neither is
        needed where both branches give the same solution at x = g(s) (every leg-length
        robot: a leg length has one positive solution).

    Raises
    ------
    StartStateError
        x = g(s) out of reach, or coordinates / modes that match no solution.
    """
    branches = (np.asarray(v) for v in inverse_kinematics_branches(mechanism, path, device_array(float(s))))
    theta = start_angles(*branches, s=s, theta_a=theta_a, working_mode=working_mode, units=mechanism.actuator_units)
    return np.concatenate([[s], theta])


def start_angles(x, margin, branch_plus, branch_minus, *, s: float, theta_a=None, working_mode=None, units=None) -> np.ndarray:
    """theta_a of the start on the closure, shape (n,), from the output of :func:`inverse_kinematics_branches`.

    The acceptance rule of :func:`start_state`, for callers that compute the branches
    of many starts at once (``jax.vmap(inverse_kinematics_branches)``) and pass each
    start's slice here, or a batch of starts that share ``theta_a`` or ``working_mode``:
    a batch's angles have shape (B, n), and it raises where any of its starts fails (its
    message names one of them; call it per start for each one's error).

    Parameters
    ----------
    x, margin, branch_plus, branch_minus : ndarray, shape (n,) or (B, n)
        x = g(s) [m], the reach margins and both IK branches [rad or m] at the start.
    s : float
        Path parameter of the start (named in the messages).
    theta_a, working_mode
        As for :func:`start_state`: one of them, or neither where the branches agree.
    units : sequence of str, length n, optional
        ``Mechanism.actuator_units``: ``"rad"`` (an angle, matched modulo 2 pi) or ``"m"``
        (a length, matched as it is) per actuator; all angles by default.

    Raises
    ------
    StartStateError
        x out of reach, or coordinates / modes that match no solution.
    """
    n = np.shape(branch_plus)[-1]
    for leg in np.nonzero(~(margin >= 0))[-1]:
        raise StartStateError(
            "s",
            f"output point x = {x.round(6).tolist()} is out of reach of sub-chain {leg + 1}: no inverse-kinematics solution",
        )
    if theta_a is not None and working_mode is not None:
        raise StartStateError("theta_a", "give exactly one of theta_a and working_mode")
    if theta_a is None and working_mode is None:
        # One inverse-kinematics solution at x (every leg of a leg-length robot: rho = |P - A|):
        # the start needs no branch.
        if np.array_equal(branch_plus, branch_minus):
            return np.asarray(branch_plus, dtype=float)
        raise StartStateError("theta_a", "give exactly one of theta_a and working_mode")
    if working_mode is not None:
        modes = np.asarray(working_mode)
        if modes.shape != (n,) or not np.all((modes == 1) | (modes == -1)):
            raise StartStateError("working_mode", f"expected {n} values, each +1 or -1, got {working_mode!r}")
        return np.where(modes > 0, branch_plus, branch_minus)
    units = ("rad",) * n if units is None else tuple(units)
    angular = np.array([unit == "rad" for unit in units])
    wanted = np.asarray(theta_a, dtype=float)
    if wanted.shape != (n,):
        what = "angles" if angular.all() else "values"
        raise StartStateError("theta_a", f"expected {n} {what}, got {theta_a!r}")

    def offset(branch):
        """branch - wanted, angles reduced modulo 2 pi to (-pi, pi]."""
        return np.where(angular, np.angle(np.exp(1j * (branch - wanted))), branch - wanted)

    offsets = [offset(branch) for branch in (branch_plus, branch_minus)]
    gaps = [np.abs(o) for o in offsets]
    nearer = gaps[0] <= gaps[1]
    theta = np.where(nearer, branch_plus, branch_minus)
    for leg in np.nonzero(np.minimum(*gaps) > ANGLE_MATCH)[-1]:
        what = "angle" if angular[leg] else "length" if units[leg] == "m" else "coordinate"
        nearest = theta[..., leg].flat[0]
        raise StartStateError(
            "theta_a",
            f"{what} {wanted[leg]:.6g} {units[leg]} of sub-chain {leg + 1} is no inverse-kinematics solution "
            f"at s = {s} (nearest: {nearest:.6g} {units[leg]})",
        )
    # An angle keeps the caller's turn (the solution plus the multiple of 2 pi nearest theta_a);
    # a length is the solution itself.
    return np.where(angular, wanted + np.where(nearer, offsets[0], offsets[1]), theta)


__all__ = ["ANGLE_MATCH", "StartStateError", "inverse_kinematics_branches", "start_angles", "start_state"]
