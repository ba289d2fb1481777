"""Start states on the closure: q0 = [s, theta_a] from explicit angles or a working mode."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from scpm._arrays import device_array
from scpm._cache import cached_jit
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path

ANGLE_MATCH = 1e-3
"""Explicit start angles must lie this close to an inverse-kinematics solution [rad]."""


class StartStateError(ValueError):
    """No start state on the closure; ``argument`` names the offending argument of :func:`start_state`."""

    def __init__(self, argument: str, message: str):
        super().__init__(message)
        self.argument = argument


@cached_jit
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
        Active joint angles [rad]; each must lie within ``ANGLE_MATCH`` of an
        inverse-kinematics solution and is replaced by it, so that h(q0) = 0 to round-off.
    working_mode : array_like of +1/-1, shape (n,), optional
        Branch of each sub-chain's inverse kinematics, instead of ``theta_a``.

    Raises
    ------
    StartStateError
        x = g(s) out of reach, or angles / modes that match no solution.
    """
    branches = (np.asarray(v) for v in inverse_kinematics_branches(mechanism, path, device_array(float(s))))
    theta = start_angles(*branches, s=s, theta_a=theta_a, working_mode=working_mode)
    return np.concatenate([[s], theta])


def start_angles(x, margin, branch_plus, branch_minus, *, s: float, theta_a=None, working_mode=None) -> np.ndarray:
    """theta_a of the start on the closure, shape (n,), from the output of :func:`inverse_kinematics_branches`.

    The acceptance rule of :func:`start_state`, for callers that compute the branches
    of many starts at once (``jax.vmap(inverse_kinematics_branches)``) and pass each
    start's slice here.

    Parameters
    ----------
    x, margin, branch_plus, branch_minus : ndarray, shape (n,)
        x = g(s) [m], the reach margins and both IK branches [rad] at the start.
    s : float
        Path parameter of the start (named in the messages).
    theta_a, working_mode
        As for :func:`start_state`: exactly one of them.

    Raises
    ------
    StartStateError
        x out of reach, or angles / modes that match no solution.
    """
    n = np.shape(branch_plus)[0]
    for leg in np.nonzero(~(margin >= 0))[0]:
        raise StartStateError(
            "s",
            f"output point x = {x.round(6).tolist()} is out of reach of sub-chain {leg + 1}: no inverse-kinematics solution",
        )
    if (theta_a is None) == (working_mode is None):
        raise StartStateError("theta_a", "give exactly one of theta_a and working_mode")
    if working_mode is not None:
        modes = np.asarray(working_mode)
        if modes.shape != (n,) or not np.all(np.isin(modes, (-1, 1))):
            raise StartStateError("working_mode", f"expected {n} values, each +1 or -1, got {working_mode!r}")
        return np.where(modes > 0, branch_plus, branch_minus)
    wanted = np.asarray(theta_a, dtype=float)
    if wanted.shape != (n,):
        raise StartStateError("theta_a", f"expected {n} angles, got {theta_a!r}")
    gaps = [np.abs(np.angle(np.exp(1j * (branch - wanted)))) for branch in (branch_plus, branch_minus)]
    theta = np.where(gaps[0] <= gaps[1], branch_plus, branch_minus)
    for leg in np.nonzero(np.minimum(*gaps) > ANGLE_MATCH)[0]:
        raise StartStateError(
            "theta_a",
            f"angle {wanted[leg]:.6g} rad of sub-chain {leg + 1} is no inverse-kinematics solution "
            f"at s = {s} (nearest: {theta[leg]:.6g} rad)",
        )
    return wanted + np.angle(np.exp(1j * (theta - wanted)))


__all__ = ["ANGLE_MATCH", "StartStateError", "inverse_kinematics_branches", "start_angles", "start_state"]
