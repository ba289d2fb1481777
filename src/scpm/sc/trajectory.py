"""The samples of a simulated SC motion, as named arrays with shapes and units."""

from __future__ import annotations

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Trajectory:
    """Samples of an SC motion every ``step`` seconds; every array is time-major, leading size N.

    Units: output coordinates x in the path's units (m for positions, rad for planar
    angles; a spatial pose is [p (m), R.ravel()]), active joints in rad (revolute)
    and their rates per second, torques in N m.

    Attributes
    ----------
    t : (N,)
        Time [s].
    q : (N, n+1)
        Augmented coordinates [s, theta_a].
    s, ds, dds : (N,)
        Path parameter and its first two time derivatives.
    x, dx, ddx : (N, n)
        Output x = g(s) and its time derivatives.
    theta_a, dtheta_a, ddtheta_a : (N, n)
        Active joints [rad, rad/s, rad/s^2].
    theta_p : (N, n_p)
        Passive joints [rad].
    null_vector : (N, n+1)
        n(q) of eq. (10).
    null_normalized : (N, n+1)
        n(q) / prod_i |row_i of D_q h|, elements in [-1, 1].
    b : (N,)
        The time law's scale, q' = b n(q).
    det_dk, det_ik : (N,)
        det D_x f and det D_theta f.
    dk_measure, ik_measure : (N,)
        The determinants normalised to [-1, 1] (det / prod of row norms).
    residual : (N,)
        max_i |f_i(g(s), theta_a)|, the closure residual.
    tau, w_a : (N, n), optional
        Actuator torques [N m] and the multipliers of (20) (with dynamics).
    cond_dk : (N,), optional
        cond(D_x f).
    ill_conditioned : (N,) bool, optional
        cond(D_x f) above :data:`scpm.dynamics.reduced.ILL_CONDITIONED`.
    consistency : (N,), optional
        t^T (d_x - h), the consistency of (20) along the kernel t of D_x f.
    dtheta_p, ddtheta_p : (N, n_p), optional
        Passive-joint rates [rad/s, rad/s^2].
    """

    t: np.ndarray
    q: np.ndarray
    s: np.ndarray
    ds: np.ndarray
    dds: np.ndarray
    x: np.ndarray
    dx: np.ndarray
    ddx: np.ndarray
    theta_a: np.ndarray
    dtheta_a: np.ndarray
    ddtheta_a: np.ndarray
    theta_p: np.ndarray
    null_vector: np.ndarray
    null_normalized: np.ndarray
    b: np.ndarray
    det_dk: np.ndarray
    det_ik: np.ndarray
    dk_measure: np.ndarray
    ik_measure: np.ndarray
    residual: np.ndarray
    tau: np.ndarray | None = None
    w_a: np.ndarray | None = None
    cond_dk: np.ndarray | None = None
    ill_conditioned: np.ndarray | None = None
    consistency: np.ndarray | None = None
    dtheta_p: np.ndarray | None = None
    ddtheta_p: np.ndarray | None = None

    DYNAMICS = ("tau", "w_a", "cond_dk", "ill_conditioned", "consistency", "dtheta_p", "ddtheta_p")
    """The fields that only a motion with dynamics has."""

    def __len__(self) -> int:
        return len(self.t)

    @property
    def has_dynamics(self) -> bool:
        return self.tau is not None

    def arrays(self) -> dict[str, np.ndarray]:
        """Every field that is present, by name (``t`` and ``q`` included)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if getattr(self, f.name) is not None}


__all__ = ["Trajectory"]
