"""The runs of a sweep to summary rows, one chunk at a time.

A sweep is a list of runs, each a set of overrides of a base scenario
(``{"start.s": -0.7, "mechanism.m": [1.0, 1.1]}``), cut into chunks of ``chunk`` runs
in run order. :func:`run_chunk` sets up the runs of one chunk with the sweep's own run
set-up (for a sweep file, :meth:`scpm.io.sweep_file.Sweep.run_setup`, which validates
like the scenario parser), groups them by compiled structure and computes each group's
rows in one batch (:mod:`scpm.studies.sweep_rows`). A run that cannot be set up or
started is a row with its error.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import jax

from scpm.pipeline.scenario import ScenarioError
from scpm.studies.sweep_rows import SweepRun, error_row, start_states, summary_rows_later


class VariedKey(Protocol):
    @property
    def key(self) -> str: ...


class SweepPlan(Protocol):
    """What the pipeline needs of a sweep; :class:`scpm.io.sweep_file.Sweep` is one."""

    @property
    def runs(self) -> list[dict]:
        """Per run, ``{key: value}`` of the varied parameters."""

    @property
    def parameters(self) -> Sequence[VariedKey]:
        """The varied parameters, in the order of their columns."""

    @property
    def chunk(self) -> int:
        """Runs per chunk (the compiled batch size)."""

    @property
    def fingerprint(self) -> str:
        """Digest of the sweep: equal for the same runs of the same base."""

    def chunk_runs(self, index: int) -> range:
        """Indices of the runs of chunk ``index``."""

    def run_setup(self) -> Callable[[dict], SweepRun]:
        """A function of a run's overrides to its :class:`SweepRun`; raises :class:`ScenarioError`."""


def run_chunk(sweep: SweepPlan, index: int) -> list[dict]:
    """Simulate chunk ``index`` of the sweep and return its summary rows (run order).

    Pure function of (sweep, index): the in-process and the distributed runs call it
    alike. Each row holds the run's parameter columns (:func:`parameter_columns`), then
    :data:`scpm.studies.sweep_rows.COLUMNS`.
    """
    return run_chunk_later(sweep, index)()


def run_chunk_later(sweep: SweepPlan, index: int) -> Callable[[], list[dict]]:
    """:func:`run_chunk` in two steps: this call sets up the chunk's runs and starts their
    compiled simulations; calling the result computes the events and returns the rows
    (:func:`scpm.studies.sweep_rows.summary_rows_later`)."""
    run_ids = list(sweep.chunk_runs(index))
    setup = sweep.run_setup()
    rows: dict[int, dict] = {}
    groups: dict = {}
    for run in run_ids:
        try:
            prepared = setup(sweep.runs[run])
        except ScenarioError as exc:
            rows[run] = error_row(run, str(exc))
            continue
        layout = jax.tree_util.tree_structure((prepared.mechanism, prepared.path, prepared.law, prepared.dynamics))
        groups.setdefault((layout, prepared.structure), []).append((run, prepared))
    started = [
        _group_rows_later([run for run, _ in members], [p for _, p in members], rows, size=sweep.chunk)
        for members in groups.values()
    ]

    def finish() -> list[dict]:
        for group_rows in started:
            rows.update({row["run"]: row for row in group_rows()})
        return [_with_parameters(rows[run], sweep.runs[run]) for run in run_ids]

    return finish


def _group_rows_later(run_ids: list[int], runs: list[SweepRun], rows: dict[int, dict], *, size: int) -> Callable[[], list[dict]]:
    """Rows of runs of one compiled structure: the start states now (those that cannot start
    go to ``rows`` as errors), the batch of those that start dispatched; the result gives
    their rows."""
    q0, errors = start_states(runs)
    rows.update({run: error_row(run, f"start.{exc.argument}: {exc}") for run, exc in zip(run_ids, errors) if exc is not None})
    good = [i for i, exc in enumerate(errors) if exc is None]
    if not good:
        return list
    return summary_rows_later([runs[i] for i in good], q0[good], [run_ids[i] for i in good], size=size)


def parameter_columns(sweep: SweepPlan) -> list[str]:
    """CSV columns of the varied parameters: ``key`` for a number, ``key_0``, ``key_1``, ... for a vector."""
    columns = []
    for p in sweep.parameters:
        sample = sweep.runs[0][p.key]
        columns += [f"{p.key}_{i}" for i in range(len(sample))] if isinstance(sample, list) else [p.key]
    return columns


def _with_parameters(row: dict, run: dict) -> dict:
    """``row`` after the run's parameter values, a vector spread over ``key_0``, ``key_1``, ..."""
    out = {}
    for key, value in run.items():
        if isinstance(value, list):
            out.update({f"{key}_{i}": v for i, v in enumerate(value)})
        else:
            out[key] = value
    out.update(row)
    return out


__all__ = ["SweepPlan", "parameter_columns", "run_chunk", "run_chunk_later"]
