"""How accurate a simulated run is: its integration error and its distance from the closure.

Both are estimated from what a run already has, at the cost of a few dense-output
evaluations, and both are stated relative to the run's size: the largest range any
coordinate of q = [s, theta_a] covers (path units, rad or m).

* **Integration error.** At the midpoint of a step the dense output can be reached from
  either end: one RK4 half step forward from sample k, or back from sample k+1. The
  exact flow would give one state; their gap is the step's local error (the error sample
  k+1 carries, seen through a half step back). The run's global error is estimated as
  the mean gap over up to :data:`CHECKS` steps spread over the run, times the number of
  steps.
* **Closure error.** The largest residual max |h(q)| of the samples, divided by the size
  of the rows of D_q h there (their geometric mean): how far in q the samples are from
  h(q) = 0.

RK4's error shrinks as step^4, so a run whose error exceeds its tolerance by a factor r
would need a step about r^(-1/4) times its own: :func:`suggested_step`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from scpm.sc.dense import DenseOutput

TOLERANCE = 1e-4
"""Default tolerance of both errors, relative to the run's largest coordinate range: every
bundled scenario meets it at its step and at twice that (the paper's fig6, the largest,
3.6e-5 at 0.02 s), while a step of 0.1 s on the demo (2.6e-3) does not."""

CHECKS = 64
"""Steps whose local error is measured (one compiled call of the dense output, each way)."""

_OFFSET = 1e-6
"""The two midpoint queries sit this fraction of a step either side of the midpoint, so
that each rounds to its own end of the step; the gap is corrected by the velocity."""


@dataclasses.dataclass(frozen=True)
class Accuracy:
    """Error estimates of a run, relative to its largest coordinate range.

    Attributes
    ----------
    integration_error : float
        Estimated global RK4 error.
    closure_error : float
        Largest distance of a sample from h(q) = 0.
    tolerance : float
        What both must stay within.
    step : float
        The run's step [s].
    """

    integration_error: float
    closure_error: float
    tolerance: float
    step: float

    @property
    def accurate(self) -> bool:
        return self.integration_error <= self.tolerance and self.closure_error <= self.tolerance

    def suggested_step(self) -> float:
        """A step [s] whose error should meet the tolerance (the run's own when it does)."""
        return self.step if self.accurate else self.step_for_tolerance()

    def step_for_tolerance(self) -> float:
        """The step [s] whose integration error should be 0.8^4 of the tolerance (RK4: error
        ~ step^4), at most 4 times this one; a quarter of it where the closure is off."""
        if not self.closure_error <= self.tolerance:
            return 0.25 * self.step  # the closure projection did not converge: much smaller steps
        if self.integration_error <= 0.0:
            return 4.0 * self.step
        return self.step * min(0.8 * (self.tolerance / self.integration_error) ** 0.25, 4.0)

    def message(self) -> str:
        return (
            f"The run is inaccurate: estimated integration error {self.integration_error:.2g} and closure error "
            f"{self.closure_error:.2g} (relative to the run's size), tolerance {self.tolerance:g}; "
            f"a step of about {self.suggested_step():.3g} s would do."
        )

    def to_dict(self) -> dict:
        return {
            "integration_error": self.integration_error,
            "closure_error": self.closure_error,
            "tolerance": self.tolerance,
            "accurate": self.accurate,
        }


def run_size(q: np.ndarray) -> float:
    """The largest range of any coordinate of q (N, n+1) over the run, at least 1e-3 of its
    largest magnitude (a run that hardly moves is measured against where it is)."""
    if not len(q):
        return 0.0
    return float(max(np.max(np.ptp(q, axis=0)), 1e-3 * np.max(np.abs(q))))


def integration_error(dense: DenseOutput | None, q: np.ndarray, step: float) -> float:
    """Estimated global error of the samples q (N, n+1), absolute (units of q)."""
    steps = len(q) - 1
    if dense is None or steps < 1:
        return 0.0
    k = np.unique(np.linspace(0, steps - 1, min(CHECKS, steps)).astype(int))
    middle = dense.t_span[0] + (k + 0.5) * step
    forward, backward = middle - _OFFSET * step, middle + _OFFSET * step
    ends = dense.describe(np.concatenate([forward, backward]))
    q_f, q_b, dq_b = ends["q"][: len(k)], ends["q"][len(k) :], ends["dq"][len(k) :]
    gap = np.abs(q_f - (q_b - dq_b * (backward - forward)[:, None]))
    return float(np.max(np.mean(gap, axis=0)) * steps)


def closure_error(residual: np.ndarray, null: np.ndarray, null_normalized: np.ndarray) -> float:
    """Largest distance of a sample from the closure, absolute (units of q).

    ``residual`` (N,) = max |h(q)|; ``null`` and ``null_normalized`` (N, n+1) give the
    rows' product |n| / |n / prod_i |row_i||, whose n-th root is their geometric mean.
    """
    n = null.shape[1] - 1
    product = np.linalg.norm(null, axis=1) / np.maximum(np.linalg.norm(null_normalized, axis=1), np.finfo(float).tiny)
    rows = product ** (1.0 / n)
    usable = np.isfinite(rows) & (rows > 0.0)  # a stationary point: no null vector to read the rows from
    if not usable.any():
        return 0.0
    return float(np.max(residual[usable] / rows[usable]))


def accuracy(dense: DenseOutput | None, q: np.ndarray, closure: float, step: float, tolerance: float) -> Accuracy:
    """Both estimates of a run, relative to its size: samples q (N, n+1), ``closure`` the
    largest :func:`closure_error` of its samples (absolute, units of q)."""
    # Magnitudes near float64's limits overflow in the norms: such a run is not accurate.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        size = max(run_size(q), np.finfo(float).tiny)
        errors = (integration_error(dense, q, step) / size, closure / size)
    integration, distance = (e if np.isfinite(e) else np.inf for e in errors)
    return Accuracy(integration_error=integration, closure_error=distance, tolerance=tolerance, step=step)
