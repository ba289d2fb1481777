"""A claim of the paper, what a run measured for it, and shared measurements."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike

DK_KINDS = ("dual_self_motion", "dk_masked", "ik_dk_simultaneous")
"""Event kinds at which det D_x f vanishes."""


@dataclasses.dataclass(frozen=True)
class Claim:
    """One statement of the paper about an example, checked against a run.

    Attributes
    ----------
    key : str
        Short identifier, stable across runs (tests refer to it).
    statement : str
        What the paper says.
    measured : str
        What this run measured, with numbers.
    holds : bool
        Whether the measurement supports the statement.
    note : str
        Where the software shows something the paper does not say, or contradicts it:
        the explanation.
    """

    key: str
    statement: str
    measured: str
    holds: bool
    note: str = ""


def sign_changes(values: np.ndarray, *, floor: float = 1e-9) -> int:
    """Number of sign changes of a sampled signal, ignoring values below ``floor`` * max |values|."""
    values = np.asarray(values, dtype=float)
    big = np.abs(values) > floor * np.max(np.abs(values), initial=0.0)
    signs = np.sign(values[big])
    return int(np.count_nonzero(signs[1:] != signs[:-1]))


def direction_reversals(values: np.ndarray) -> int:
    """Number of local extrema of a sampled signal: a smooth peak has 1, chattering many."""
    slope = np.sign(np.diff(np.asarray(values, dtype=float)))
    slope = slope[slope != 0]
    return int(np.count_nonzero(slope[1:] != slope[:-1]))


def angle_distance(a: ArrayLike, b: ArrayLike) -> float:
    """Largest difference between two sets of angles modulo 2 pi [rad]."""
    d = np.angle(np.exp(1j * (np.asarray(a, dtype=float) - np.asarray(b, dtype=float))))
    return float(np.max(np.abs(d)))
