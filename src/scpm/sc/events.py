"""Singularity events along an SC trajectory: location and classification.

Events are the zero crossings and touchings (zeros without a sign change, such as the
fourth-order zero of det D_x f at the five-bar's coincident elbows) of

* det D_x f, the direct-kinematics (DK) determinant, and
* det D_theta f = v0, the inverse-kinematics (IK) determinant,

plus the approach to a stationary point (n(q) -> 0). Candidates are screened on the
samples, then located on the dense output (:func:`scpm.sc.roots.bracketed_root`: the
sign change of the cubic Hermite interpolant between the bracket's ends, polished by
safeguarded Newton steps on the flow), compiled for all candidates at once. A crossing
clear of zero at both samples of its bracket takes its ends' values and rates from the
samples (the rates of the quintic through six of them), not from two passes of the flow.
A crossing is the root of the (normalised) determinant; a touching is the root of its
time derivative, kept only where the determinant reaches zero there.

Classification follows section 2.2 and Proposition 2 of the paper, on the null vector
normalised by prod_i |row_i of D_q h| (elements in [-1, 1], see ``row_scale``):

* ``trivial_self_motion``: v0 = 0 and exactly one v_i != 0 (the workspace boundary,
  where the output reverses along the path);
* ``dual_self_motion``: v0 != 0, all v_i = 0: the output moves, all active joints
  stand still. Then x' lies in Ker D_x f, so det D_x f = 0 too (Proposition 2). It is
  located where the active-joint velocity vanishes, a simple zero, rather than at the
  zero of det D_x f, which can be of high order (a touching of det D_x f is looked for
  there first, so that its ill-conditioned turn is not polished in vain);
* ``stationary_point``: n = 0;
* ``dk_masked``: det D_x f = 0 with x' outside Ker D_x f: v0 != 0 and some v_i != 0;
* ``ik_dk_simultaneous``: both determinants vanish and n != 0.

:func:`locate_events` is the one implementation, for one run (:func:`find_events`) and
for the many runs of a batch (:mod:`scpm.studies.batch`) alike.
"""

from __future__ import annotations

import dataclasses
import enum
import itertools
from typing import TYPE_CHECKING, Protocol

import numpy as np

from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.sc.dense import DenseOutput
from scpm.sc.timelaw import TimeLaw

if TYPE_CHECKING:  # type only: the dynamics layer fills Event.dynamics
    from scpm.dynamics.analysis import EventDynamics
    from scpm.dynamics.singular_limit import TorqueVerdict


class EventKind(enum.StrEnum):
    """Kinds of singularity event (paper sections 2.2 and 3)."""

    TRIVIAL_SELF_MOTION = "trivial_self_motion"
    DUAL_SELF_MOTION = "dual_self_motion"
    STATIONARY_POINT = "stationary_point"
    DK_MASKED = "dk_masked"
    IK_DK_SIMULTANEOUS = "ik_dk_simultaneous"


class EventSource(enum.StrEnum):
    """Which test found an event: a zero of det D_x f, of det D_theta f, of both, or n -> 0."""

    DK = "dk"
    IK = "ik"
    DK_IK = "dk+ik"
    STATIONARY = "stationary"

    @property
    def is_dk(self) -> bool:
        """Whether det D_x f vanishes there (the events that get a torque verdict)."""
        return self in (EventSource.DK, EventSource.DK_IK)


class Contact(enum.StrEnum):
    """How the trajectory meets the singularity."""

    CROSSING = "crossing"  # the determinant changes sign
    TOUCHING = "touching"  # a zero without sign change (an even-order zero)
    APPROACH = "approach"  # asymptotic approach to a stationary point


@dataclasses.dataclass(frozen=True)
class EventOptions:
    """Tolerances of event detection; all are dimensionless.

    Attributes
    ----------
    zero_tol : float
        An element of the normalised null vector counts as zero below this.
    singular_tol : float
        A normalised determinant counts as zero below this (used to flag the other
        determinant at an event, and to accept a touching).
    screen : float
        A local minimum of a normalised determinant on the samples is refined only if
        it is below this.
    time_tol : float
        Root-finding tolerance on the event time [s].
    """

    zero_tol: float = 1e-6
    singular_tol: float = 1e-6
    screen: float = 0.05
    time_tol: float = 1e-12

    def __post_init__(self):
        # A tolerance <= 0 or NaN silently drops events (nothing is ever "below" it).
        from scpm.sc.arguments import positive_number

        for field in dataclasses.fields(self):
            positive_number(field.name, getattr(self, field.name))


@dataclasses.dataclass(frozen=True)
class Event:
    """One singularity event.

    Attributes
    ----------
    t, s : float
        Time [s] and path parameter.
    kind : EventKind
    source : EventSource
        Which test found it.
    contact : Contact
        Crossing, touching or approach.
    x : ndarray, shape (n,)
    theta_a : ndarray, shape (n,)
    null_vector : ndarray, shape (n+1,)
        n(q) at the event (not normalised).
    dx, dtheta_a : ndarray, shape (n,)
        Output and active-joint velocities at the event.
    dk_measure, ik_measure : float
        det D_x f / prod |rows| and v0 / prod |rows of D_q h| at the event.
    dynamics : EventDynamics, optional
        The torque's behaviour at a DK event (:func:`scpm.dynamics.analysis.with_dynamics`).
    """

    t: float
    s: float
    kind: EventKind
    source: EventSource
    contact: Contact
    x: np.ndarray
    theta_a: np.ndarray
    null_vector: np.ndarray
    dx: np.ndarray
    dtheta_a: np.ndarray
    dk_measure: float
    ik_measure: float
    dynamics: EventDynamics | None = None

    @property
    def q(self) -> np.ndarray:
        """[s, theta_a] at the event, shape (n+1,)."""
        return np.concatenate([[self.s], self.theta_a])

    @property
    def torque_verdict(self) -> TorqueVerdict | None:
        """The torque verdict of a DK event analysed with dynamics, else None."""
        return None if self.dynamics is None else self.dynamics.limit.verdict

    def to_dict(self) -> dict:
        """Plain JSON types; a DK event analysed for torque adds the fields of
        :meth:`scpm.dynamics.analysis.EventDynamics.to_dict`."""
        return {
            "t": self.t,
            "s": self.s,
            "kind": self.kind.value,
            "source": self.source.value,
            "contact": self.contact.value,
            "x": self.x.tolist(),
            "theta_a": self.theta_a.tolist(),
            "null_vector": self.null_vector.tolist(),
            "dx": self.dx.tolist(),
            "dtheta_a": self.dtheta_a.tolist(),
            "dk_measure": self.dk_measure,
            "ik_measure": self.ik_measure,
            **(self.dynamics.to_dict() if self.dynamics is not None else {}),
        }


class RunsDenseOutput(Protocol):
    """Dense output of one or many runs, each query naming its run (see :class:`DenseOutput`)."""

    def describe(self, runs: np.ndarray, times: np.ndarray) -> dict[str, np.ndarray]: ...

    def roots_and_values(self, runs: np.ndarray, lo, hi, which, derivative, ends=None) -> tuple[np.ndarray, np.ndarray]: ...


@dataclasses.dataclass(frozen=True)
class LocatedEvents:
    """The events of one or many runs, flat and in time order within each run.

    Attributes
    ----------
    runs : ndarray of int, shape (M,)
        Run of each event.
    t : ndarray, shape (M,)
        Event times [s].
    kind, source, contact : ndarray of int, shape (M,)
        Each event's :class:`EventKind`, :class:`EventSource` and :class:`Contact`, as
        indices into :data:`EVENT_KINDS`, :data:`EVENT_SOURCES` and :data:`CONTACTS`.
    described : dict of ndarray
        The dense output at each event (keys of :meth:`DenseOutput.describe`, leading size M).
    """

    runs: np.ndarray
    t: np.ndarray
    kind: np.ndarray
    source: np.ndarray
    contact: np.ndarray
    described: dict[str, np.ndarray]

    @property
    def is_dk(self) -> np.ndarray:
        """Whether det D_x f vanishes at each event (:attr:`EventSource.is_dk`), bool (M,)."""
        return _of_sources(self.source, EventSource.DK, EventSource.DK_IK)


EVENT_KINDS = tuple(EventKind)
"""The kinds in the order of the codes of :attr:`LocatedEvents.kind`."""
EVENT_SOURCES = tuple(EventSource)
"""The sources in the order of the codes of :attr:`LocatedEvents.source`."""
CONTACTS = tuple(Contact)
"""The contacts in the order of the codes of :attr:`LocatedEvents.contact`."""
_IK, _DK_IK, _STATIONARY = (EVENT_SOURCES.index(s) for s in (EventSource.IK, EventSource.DK_IK, EventSource.STATIONARY))
_CROSSING, _TOUCHING, _APPROACH = (CONTACTS.index(c) for c in (Contact.CROSSING, Contact.TOUCHING, Contact.APPROACH))


def _of_sources(codes: np.ndarray, *sources: EventSource) -> np.ndarray:
    """Whether each source code (into :data:`EVENT_SOURCES`) is one of ``sources``."""
    return np.isin(codes, [EVENT_SOURCES.index(s) for s in sources])


_MEASURES = (EventSource.DK, EventSource.IK)  # measure index 0 and 1 of the dense output


CANDIDATE_COLUMNS = 65536
"""Samples screened for candidates at once: a long run's temporaries (signs, magnitudes,
masks of every sample) stay a few MB, not several times its measures."""


def _candidates(measures: np.ndarray, n_valid: np.ndarray, screen: float):
    """Sample brackets to refine, for every run at once.

    A sign change in [k, k+1] gives a crossing candidate at k, a small local minimum of
    |measure| at k a touching candidate, an exact zero at an inner sample a crossing.
    Returns (run, sample k, measure index, touching) arrays, one entry per candidate,
    ordered by measure, then by kind of candidate, then by run and sample.
    """
    columns = measures.shape[1]
    # per (measure, kind of candidate): the (runs, samples) found in each part of the samples
    groups: list[list[tuple[np.ndarray, np.ndarray]]] = [[] for _ in range(3 * len(_MEASURES))]
    for start in range(0, columns - 1, CANDIDATE_COLUMNS):
        # the pairs (j, j + 1) and triples (j, j + 1, j + 2) that begin at j in [start, stop)
        stop = min(start + CANDIDATE_COLUMNS, columns - 1)
        part = measures[:, start : stop + 2]
        for index in range(len(_MEASURES)):
            for slot, found in enumerate(_part_candidates(part[:, :, index], start, stop, n_valid, screen)):
                groups[3 * index + slot].append(found)
    runs, ks, which, touching = [np.zeros(0, int)], [np.zeros(0, int)], [np.zeros(0, int)], [np.zeros(0, bool)]
    for group, (index, is_touch) in zip(groups, itertools.product(range(len(_MEASURES)), CANDIDATE_KINDS)):
        r, c = (np.concatenate([found[i] for found in group]) for i in (0, 1))
        if len(group) > 1:  # parts of several runs: one screen's order, by run, then sample
            order = np.lexsort((c, r))
            r, c = r[order], c[order]
        runs.append(r)
        ks.append(c)
        which.append(np.full(len(r), index))
        touching.append(np.full(len(r), is_touch))
    return tuple(np.concatenate(a) for a in (runs, ks, which, touching))


CANDIDATE_KINDS = (False, True, False)
"""Whether each kind of :func:`_part_candidates` (crossings, touchings, exact zeros) is a touching."""


def _part_candidates(values: np.ndarray, start: int, stop: int, n_valid: np.ndarray, screen: float):
    """(runs, samples k) of the crossings, touchings and exact zeros among the
    pairs and triples that begin at samples start .. stop - 1, from ``values`` = the
    measure at samples start .. (at most) stop + 1."""
    found = []
    for mask, offset in zip(_candidate_masks(values, start, stop, n_valid, screen, np), (0, 1, 1)):
        r, c = np.nonzero(mask)
        found.append((r, start + c + offset))
    return found


def _candidate_masks(values, start: int, stop: int, n_valid, screen, xp):
    """The crossing masks of the pairs (B, stop - start), and the touching and exact-zero masks
    of the triples (B, at most stop - start), that begin at samples start .. stop - 1, from
    ``values`` = the measure at samples start .. (at most) stop + 1; ``xp`` np or jnp."""
    k = start + xp.arange(values.shape[1])[None, :]
    sign = xp.sign(values)
    pairs = stop - start
    pair_ok = (k[:, :pairs] + 1) < n_valid[:, None]
    crossing = (sign[:, :pairs] * sign[:, 1 : pairs + 1] < 0) & pair_ok
    mag = xp.abs(values)
    inner = k[:, 1:-1]
    inner_ok = (inner >= 1) & (inner < n_valid[:, None] - 1)
    left, mid, right = mag[:, :-2], mag[:, 1:-1], mag[:, 2:]
    is_min = (mid <= left) & (mid < right) & (mid < screen)
    same = (sign[:, :-2] == sign[:, 1:-1]) & (sign[:, 2:] == sign[:, 1:-1]) & (sign[:, 1:-1] != 0)
    touch = is_min & same & inner_ok
    exact = (sign[:, 1:-1] == 0) & inner_ok
    return crossing, touch, exact


def candidate_bits(measures, n_valid, screen, xp=np):
    """The candidates of :func:`locate_events` as bits, for a caller that screens the samples
    where they are (``xp`` = jnp: in a compiled program, on the device).

    ``measures`` (B, N, 2) and ``n_valid`` (B,) as for :func:`locate_events`. Returns uint8
    (B, N - 1): bit 3 i + j of column c is set where measure i has a candidate of kind j
    (a crossing of the pair c, c + 1; a touching or an exact zero at sample c + 1).
    :func:`candidates_from_bits` reads them back.
    """
    columns = measures.shape[1]
    bits = xp.zeros((measures.shape[0], columns - 1), xp.uint8)
    for index in range(len(_MEASURES)):
        masks = _candidate_masks(measures[:, :, index], 0, columns - 1, n_valid, screen, xp)
        for slot, mask in enumerate(masks):
            mask = xp.concatenate([mask, xp.zeros((mask.shape[0], columns - 1 - mask.shape[1]), bool)], axis=1)
            bits = bits | (mask.astype(xp.uint8) << (3 * index + slot))
    return bits


def candidates_from_bits(bits: np.ndarray):
    """(run, sample k, measure index, touching) of the candidates in ``bits`` (:func:`candidate_bits`),
    in the order of the screen of :func:`locate_events`."""
    rows, columns = np.nonzero(bits)  # few: the bits are read where any is set
    found = bits[rows, columns]
    runs, ks, which, touching = [np.zeros(0, int)], [np.zeros(0, int)], [np.zeros(0, int)], [np.zeros(0, bool)]
    for (index, slot), is_touch in zip(itertools.product(range(len(_MEASURES)), range(3)), CANDIDATE_KINDS * len(_MEASURES)):
        has = (found & np.uint8(1 << (3 * index + slot))) != 0
        r, c = rows[has], columns[has]
        runs.append(r)
        ks.append(c + (slot > 0))
        which.append(np.full(len(r), index))
        touching.append(np.full(len(r), is_touch))
    return tuple(np.concatenate(a) for a in (runs, ks, which, touching))


def _merge(runs, times, sources, contacts, window: float):
    """The located zeros in (run, time) order, a DK and an IK zero within ``window`` [s] of the
    event kept before them merged into one; (runs, times, sources, contacts) arrays in, and out.

    Read in time order, each zero is compared with the last event kept: within the window it
    is dropped, merging into a DK+IK event if their sources differ (at the IK zero's time: IK
    zeros are simple), else it is kept. Zeros whose gap to the one before exceeds the window
    are never merged, so only runs of zeros closer than that are read one by one.
    """
    order = np.lexsort((times, runs))
    runs, times, sources, contacts = runs[order], times[order], sources[order], contacts[order]
    close = np.zeros(len(runs), bool)  # within the window of the zero before, in the same run
    close[1:] = (runs[1:] == runs[:-1]) & (times[1:] - times[:-1] <= window)
    keep = np.ones(len(runs), bool)
    last = 0
    for i in np.nonzero(close)[0].tolist():
        if not close[i - 1]:
            last = i - 1  # the first zero of a close run is kept as it is
        if abs(times[i] - times[last]) <= window:
            if sources[last] != sources[i]:
                times[last] = times[i] if sources[i] == _IK else times[last]
                contacts[last] = contacts[last] if contacts[last] == contacts[i] else _CROSSING
                sources[last] = _DK_IK
            keep[i] = False
        else:
            last = i
    return runs[keep], times[keep], sources[keep], contacts[keep]


def _classify(described: dict[str, np.ndarray], sources: np.ndarray, options: EventOptions) -> np.ndarray:
    """Paper section 2.2 and Proposition 2, on the normalised null vector at each event; codes
    into :data:`EVENT_KINDS`."""
    nu, values = described["normalized"], described["values"]
    dk = _of_sources(sources, EventSource.DK, EventSource.DK_IK)
    ik = _of_sources(sources, EventSource.IK, EventSource.DK_IK)
    zero = np.abs(nu) <= options.zero_tol
    dk_singular = (np.abs(values[:, 0]) <= options.singular_tol) | dk
    ik_singular = (np.abs(values[:, 1]) <= options.singular_tol) | ik
    choices = [
        (np.all(zero, axis=1), EventKind.STATIONARY_POINT),
        (ik_singular & dk_singular, EventKind.IK_DK_SIMULTANEOUS),
        (ik_singular, EventKind.TRIVIAL_SELF_MOTION),
        (np.all(zero[:, 1:], axis=1), EventKind.DUAL_SELF_MOTION),
    ]
    # the first condition that holds decides, as an if-elif chain would
    return np.select([c for c, _ in choices], [EVENT_KINDS.index(k) for _, k in choices], EVENT_KINDS.index(EventKind.DK_MASKED))


SAMPLE_ENDS = 1e-9
"""|measure| at both samples of a crossing's bracket above which the root finder takes the
bracket's ends from the samples, not from two passes of the dense output: far above the
rounding by which the dense output's measure at a sample time differs from the sample's
(its state is the sample projected once more), so that the signs are the same."""


_RATE_AT_K = np.array([3.0, -30.0, -20.0, 60.0, -15.0, 2.0]) / 60.0
_RATE_AT_K1 = np.array([-2.0, 15.0, -60.0, 20.0, 30.0, -3.0]) / 60.0
"""Weights of samples k - 2 .. k + 3 for the rate at sample k and at k + 1 (times the step):
those of the quintic through them, exact to fifth degree."""


def _ends_from_samples(measures, t, runs, ks, which, touching, last) -> np.ndarray:
    """(M, 4): the value and rate of each candidate's measure at the ends t_k, t_k+1 of its
    bracket, the rates those of the quintic through its samples k - 2 .. k + 3 (so the first
    estimate of the root is about as good as from the flow's own rates); NaN rows for
    touchings, brackets within two samples of a run's ends, and ends below SAMPLE_ENDS."""
    ends = np.full((len(runs), 4), np.nan)
    take = np.nonzero(~touching & (ks >= 2) & (ks + 3 <= last[runs]))[0]
    r, k, w = runs[take], ks[take], which[take]
    near = np.stack([measures[r, k + d, w] for d in range(-2, 4)], axis=1)  # samples k - 2 .. k + 3
    h = t[r, 1] - t[r, 0]
    a, b = near[:, 2], near[:, 3]
    safe = (np.abs(a) >= SAMPLE_ENDS) & (np.abs(b) >= SAMPLE_ENDS) & (np.sign(a) != np.sign(b))
    ends[take[safe]] = np.stack([a, near @ _RATE_AT_K / h, b, near @ _RATE_AT_K1 / h], axis=1)[safe]
    return ends


DUAL_SCREEN = 0.25
"""joint_share at the samples about a touching of det D_x f below which :func:`locate_events`
looks for a dual self-motion there first (it vanishes quadratically in time at one: at the
demo's, below 2e-3 at the nearest sample, against 0.67 at its other touchings)."""


def locate_events(
    dense: RunsDenseOutput,
    t: np.ndarray,
    measures: np.ndarray,
    n_valid: np.ndarray,
    stationary: np.ndarray,
    options: EventOptions,
    candidates: tuple[np.ndarray, ...] | None = None,
) -> LocatedEvents:
    """Locate and classify the singularity events of one or many sampled runs.

    Parameters
    ----------
    dense : RunsDenseOutput
        The runs' dense output.
    t : ndarray, shape (B, N)
        Sample times of each run [s], uniformly spaced; rows past ``n_valid`` are ignored.
    measures : ndarray, shape (B, N, 2) or (B, N, 3)
        ``dk_measure`` and ``ik_measure`` at the samples, and ``joint_share`` if known
        (:func:`scpm.sc.dense.event_measures`): then a touching of det D_x f is looked for
        as a dual self-motion first only where joint_share is below :data:`DUAL_SCREEN`
        at a sample of its bracket, which spares the others a search (the events are the
        same either way).
    n_valid : ndarray of int, shape (B,)
        Valid samples of each run.
    stationary : ndarray of bool, shape (B,)
        Runs that ended at the approach to a stationary point (an event at their last sample).
    candidates : tuple of ndarray, optional
        The samples' candidates, if screened already (:func:`candidates_from_bits`).
    """
    if candidates is None:
        candidates = _candidates(measures, n_valid, options.screen)
    runs, ks, which, touching = candidates
    enough = n_valid[runs] >= 3
    runs, ks, which, touching = runs[enough], ks[enough], which[enough], touching[enough]
    last = n_valid - 1
    lo = t[runs, ks - touching]
    hi = t[runs, np.minimum(ks + 1, last[runs])]
    times = np.full(len(runs), np.nan)
    reached = np.full(len(runs), np.nan)  # |measure| at the root of a touching's rate

    # A dual self-motion is where the active joints stand still: a simple zero of the rate of
    # joint_share, located far more sharply than the zero of det D_x f there, which can be of
    # high order (fourth at the five-bar's coincident elbows: rounding then decides its rate's
    # sign over microseconds, and polishing it takes tens of passes). So a touching of det D_x f
    # is first looked for there; the others are located on their own measure.
    dual = np.zeros(len(runs), bool)
    first = np.nonzero((which == 0) & touching)[0]
    if measures.shape[2] > 2 and first.size:
        k = ks[first]
        share = np.min([measures[runs[first], np.clip(k + d, 0, last[runs[first]]), 2] for d in (-1, 0, 1)], axis=0)
        first = first[np.asarray(share) <= DUAL_SCREEN]
    if first.size:
        near, at = dense.roots_and_values(runs[first], lo[first], hi[first], np.full(first.size, 2), np.ones(first.size, bool))
        still = np.isfinite(near) & (at[:, 2] <= options.zero_tol**2) & (np.abs(at[:, 0]) <= options.singular_tol)
        dual[first[still]] = True
        times[first[still]] = near[still]
    rest = np.nonzero(~dual)[0]
    ends = _ends_from_samples(measures, t, runs[rest], ks[rest], which[rest], touching[rest], last)
    times[rest], at = dense.roots_and_values(runs[rest], lo[rest], hi[rest], which[rest], touching[rest], ends)
    reached[rest] = np.abs(at[np.arange(rest.size), which[rest]])
    # A crossing candidate is a sign change of the samples' measure (or a sample at zero). Where the
    # dense output's values at the two ends share one sign all the same, both are round-off (at a
    # high-order zero of det D_x f, e.g. the five-bar's coincident elbows), whose signs two programs
    # computing the same measure need not agree on: the zero is then at the end where the samples'
    # measure is nearer zero, not missing.
    lost = ~np.isfinite(times) & ~touching
    if lost.any():
        near_lo = np.abs(measures[runs[lost], (ks - touching)[lost], which[lost]])
        near_hi = np.abs(measures[runs[lost], np.minimum(ks + 1, last[runs])[lost], which[lost]])
        times[lost] = np.where(near_lo <= near_hi, lo[lost], hi[lost])
    # A touching is an extremum of the determinant: an event only where it reaches zero.
    keep = np.isfinite(times) & ~(touching & ~dual & (reached > options.singular_tol))
    runs, times, which, touching, dual = runs[keep], times[keep], which[keep], touching[keep], dual[keep]

    # The other zeros of det D_x f: a dual self-motion too where joint_share reaches zero within a step.
    dk = np.nonzero((which == 0) & ~dual)[0]
    if dk.size:
        r, centre = runs[dk], times[dk]
        step = t[r, 1] - t[r, 0]
        near, at = dense.roots_and_values(
            r,
            np.maximum(t[r, 0], centre - step),
            np.minimum(t[r, last[r]], centre + step),
            np.full(dk.size, 2),
            np.ones(dk.size, bool),
        )
        moved = np.isfinite(near) & (at[:, 2] <= options.zero_tol**2)
        times[dk[moved]] = near[moved]

    sources = np.asarray([EVENT_SOURCES.index(m) for m in _MEASURES])[which]
    contacts = np.where(touching, _TOUCHING, _CROSSING)
    runs, times, sources, contacts = _merge(runs, times, sources, contacts, max(1e3 * options.time_tol, 1e-9))
    stopped = np.nonzero(stationary)[0]
    runs, times = np.concatenate([runs, stopped]), np.concatenate([times, t[stopped, last[stopped]]])
    sources = np.concatenate([sources, np.full(stopped.size, _STATIONARY)])
    contacts = np.concatenate([contacts, np.full(stopped.size, _APPROACH)])
    order = np.lexsort((times, runs))  # stable: at one time, the zero before the end's approach
    runs, times, sources, contacts = runs[order], times[order], sources[order], contacts[order]
    if not runs.size:
        return LocatedEvents(runs, times, np.zeros(0, int), sources, contacts, {})
    described = dense.describe(runs, times)
    return LocatedEvents(
        runs=runs,
        t=times,
        kind=_classify(described, sources, options),
        source=sources,
        contact=contacts,
        described=described,
    )


class _OneRun:
    """A :class:`DenseOutput` seen as the dense output of run 0 of a batch of one."""

    def __init__(self, dense: DenseOutput):
        self.dense = dense

    def describe(self, runs, times):
        return self.dense.describe(times)

    def roots_and_values(self, runs, lo, hi, which, derivative, ends=None):
        return self.dense.roots_and_values(lo, hi, which, derivative, ends)


def find_events(
    mech: Mechanism,
    path: Path,
    law: TimeLaw,
    t: np.ndarray,
    q: np.ndarray,
    *,
    measures: dict[str, np.ndarray],
    stationary_index: int | None = None,
    correction_iterations: int = 1,
    options: EventOptions = EventOptions(),
    dense: DenseOutput | None = None,
) -> list[Event]:
    """Locate and classify the singularity events of a sampled trajectory.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times [s], uniformly spaced.
    q : ndarray, shape (N, n+1)
        Samples of [s, theta_a].
    measures : dict
        ``dk_measure`` (N,) and ``ik_measure`` (N,) at the samples (normalised
        determinants, see :func:`scpm.sc.nullspace.dk_measure`).
    stationary_index : int, optional
        Sample at which the integrator detected the approach to a stationary point.
    dense : DenseOutput, optional
        The trajectory's dense output, if already built.

    Returns
    -------
    list of Event, in time order.
    """
    t = np.asarray(t, dtype=float)
    if len(t) < 3:
        return []
    if dense is None:
        dense = DenseOutput(mech, path, law, t, q, correction_iterations, options.time_tol)
    stacked = np.stack([np.asarray(measures["dk_measure"]), np.asarray(measures["ik_measure"])], axis=-1)
    stationary = stationary_index is not None
    if stationary and stationary_index != len(t) - 1:
        raise ValueError(f"stationary_index: the approach to a stationary point ends the run, got {stationary_index}")
    found = locate_events(_OneRun(dense), t[None], stacked[None], np.array([len(t)]), np.array([stationary]), options)
    d = found.described
    return [
        Event(
            t=float(found.t[i]),
            s=float(d["q"][i, 0]),
            kind=EVENT_KINDS[found.kind[i]],
            source=EVENT_SOURCES[found.source[i]],
            contact=CONTACTS[found.contact[i]],
            x=d["x"][i].copy(),
            theta_a=d["q"][i, 1:].copy(),
            null_vector=d["null"][i].copy(),
            dx=d["dx"][i].copy(),
            dtheta_a=d["dq"][i, 1:].copy(),
            dk_measure=float(d["values"][i, 0]),
            ik_measure=float(d["values"][i, 1]),
        )
        for i in range(len(found.t))
    ]
