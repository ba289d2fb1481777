"""``summary.csv``: the sweep's table, one row per run, written with :mod:`csv`.

Columns: ``run``, the parameter columns (:func:`scpm.pipeline.sweep.parameter_columns`),
then :data:`scpm.studies.sweep_rows.COLUMNS`. Floats are written as ``repr`` (exact
round trip), empty values as empty fields.
"""

from __future__ import annotations

import csv
from pathlib import Path as FilePath

from scpm._files import atomic_write
from scpm.pipeline.sweep import SweepPlan, parameter_columns
from scpm.studies.sweep_rows import COLUMNS


def table_columns(sweep: SweepPlan) -> list[str]:
    """Header of ``summary.csv``."""
    return ["run"] + parameter_columns(sweep) + [c for c in COLUMNS if c != "run"]


def write_table(file: str | FilePath, sweep: SweepPlan, rows: list[dict]) -> FilePath:
    """Write ``rows`` (run order) to ``file`` atomically; a missing value is an empty field."""

    def write(tmp: FilePath) -> None:
        with open(tmp, "w", newline="", encoding="utf-8") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            columns = table_columns(sweep)
            writer.writerow(columns)
            writer.writerows([row.get(c, "") for c in columns] for row in rows)

    return atomic_write(file, write)


def read_table(file: str | FilePath) -> list[dict[str, str]]:
    """summary.csv as a list of dicts of strings (the CSV's exact text)."""
    with open(file, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


__all__ = ["read_table", "table_columns", "write_table"]
