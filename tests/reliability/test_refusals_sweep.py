"""Sweep files that scpm must refuse, sizes first: the number of runs is counted from the
parameters' value counts (never built), the chunk's memory estimated from the base
scenario, before any run is set up or compiled."""

from __future__ import annotations

import time

import pytest
from battery import GOOD, assert_refused, leftovers, replace_line

INLINE = GOOD.replace("\n[", "\n[scenario.")
"""The good scenario as the sweep's inline [scenario] table."""

RANGE = '[[parameter]]\nkey = "start.s"\nrange = [-0.8, -0.6]\ncount = 3\n'


def sweep_text(sweep: str = "", parameters: str = RANGE, scenario: str = INLINE) -> str:
    return f"[sweep]\n{sweep}\n{scenario}\n{parameters}"


def _ranges(count: int, keys=("start.s", "motion.b", "mechanism.m")) -> str:
    return "".join(f'[[parameter]]\nkey = "{key}"\nrange = [0.9, 1.1]\ncount = {count}\n' for key in keys)


SWEEPS = {
    "chunk_1000000": (sweep_text("chunk = 1000000"), "sweep.chunk"),
    "chunk_zero": (sweep_text("chunk = 0"), "sweep.chunk"),
    "chunk_text": (sweep_text('chunk = "big"'), "sweep.chunk"),
    "samples_1e8": (sweep_text("samples = 100000000"), "parameter"),
    "samples_fraction": (sweep_text("samples = 1e8"), "sweep.samples"),
    "seed_negative": (sweep_text("seed = -1"), "sweep.seed"),
    "unknown_sweep_key": (sweep_text("speed = 2"), "sweep.speed"),
    "three_ranges_of_100000": (sweep_text(parameters=_ranges(100000)), "parameter"),
    "count_1000000": (sweep_text(parameters=_ranges(1000000, keys=("start.s",))), "parameter[0].count"),
    "count_zero": (sweep_text(parameters=RANGE.replace("count = 3", "count = 0")), "parameter[0].count"),
    "range_inf": (sweep_text(parameters=RANGE.replace("[-0.8, -0.6]", "[-0.8, inf]")), "parameter[0].range"),
    "range_1e300": (sweep_text(parameters=RANGE.replace("[-0.8, -0.6]", "[-1e300, 1e300]")), "parameter[0].range"),
    "range_one_bound": (sweep_text(parameters=RANGE.replace("[-0.8, -0.6]", "[-0.8]")), "parameter[0].range"),
    "uniform_low_above_high": (
        sweep_text(parameters='[[parameter]]\nkey = "motion.b"\nrandom = "uniform"\nlow = 2.0\nhigh = 1.0\n'),
        "parameter[0].high",
    ),
    "uniform_low_nan": (
        sweep_text(parameters='[[parameter]]\nkey = "motion.b"\nrandom = "uniform"\nlow = nan\nhigh = 1.0\n'),
        "parameter[0].low",
    ),
    "normal_std_negative": (
        sweep_text(parameters='[[parameter]]\nkey = "motion.b"\nrandom = "normal"\nmean = 1.0\nstd = -1.0\n'),
        "parameter[0].std",
    ),
    "unknown_random_law": (
        sweep_text(parameters='[[parameter]]\nkey = "motion.b"\nrandom = "gauss"\nlow = 0.0\nhigh = 1.0\n'),
        "parameter[0].random",
    ),
    "no_parameter": (sweep_text(parameters=""), "parameter"),
    "key_twice": (sweep_text(parameters=RANGE + RANGE), "parameter"),
    "key_of_no_section": (sweep_text(parameters=RANGE.replace("start.s", "bogus.s")), "parameter[0].key"),
    "values_empty": (sweep_text(parameters='[[parameter]]\nkey = "motion.b"\nvalues = []\n'), "parameter[0].values"),
    "two_kinds": (sweep_text(parameters=RANGE + "values = [1.0]\n"), "parameter[0]"),
    "scenario_twice": (sweep_text('scenario = "demo"'), "sweep.scenario"),
    "scenario_missing_file": (sweep_text('scenario = "nowhere.toml"', scenario=""), "sweep.scenario"),
    "base_duration_1e9": (sweep_text(scenario=replace_line(INLINE, "duration", "duration = 1e9")), "motion.duration"),
    "base_b_1e300": (sweep_text(scenario=replace_line(INLINE, "b", "b = 1e300")), "motion.b"),
    "chunk_memory": (
        sweep_text(
            "chunk = 4096",
            parameters=RANGE.replace("count = 3", "count = 5000"),
            scenario=replace_line(INLINE, "duration", "duration = 100.0"),
        ),
        "sweep.chunk",
    ),
}


@pytest.mark.parametrize("case", sorted(SWEEPS))
def test_sweep_refused_with_its_field(cli, tmp_path, case):
    text, field = SWEEPS[case]
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(text)
    out = tmp_path / "out"
    line = assert_refused(cli("sweep", sweep, "--out", out, "--no-progress"), field)
    assert not out.exists() and not leftovers(tmp_path)
    if case in ("three_ranges_of_100000", "samples_1e8", "chunk_memory"):
        assert "above the limit" in line


def test_a_sweep_of_1e15_runs_is_refused_within_two_seconds(cli, tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(sweep_text(parameters=_ranges(100000)))
    started = time.perf_counter()
    line = assert_refused(cli("sweep", sweep, "--out", tmp_path / "out"), "parameter")
    assert time.perf_counter() - started < 2.0
    assert "1e+15 runs" in line


@pytest.mark.parametrize("content", [b"[sweep]\nchunk = 4\xff\n", b"[sweep\n"])
def test_unreadable_sweep_file(cli, tmp_path, content):
    sweep = tmp_path / "sweep.toml"
    sweep.write_bytes(content)
    assert_refused(cli("sweep", sweep, "--out", tmp_path / "out"), str(sweep))


def test_missing_sweep_file(cli, tmp_path):
    assert_refused(cli("sweep", tmp_path / "none.toml", "--out", tmp_path / "out"), str(tmp_path / "none.toml"))


def test_runs_with_values_of_the_wrong_type_are_error_rows_and_the_figure_is_drawn(cli, tmp_path):
    # a run's value that is no number (or out of range) fails that run only: its row says why,
    # the others run, and the summary figure plots the runs that have numbers
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(sweep_text(parameters='[[parameter]]\nkey = "motion.b"\nvalues = [1.0, "fast", 0.0, -1.0]\n'))
    out = tmp_path / "out"
    outcome = cli("sweep", sweep, "--out", out, "--no-progress")
    assert outcome.code == 0, outcome.err
    assert (out / "summary.png").stat().st_size > 0
    rows = (out / "summary.csv").read_text().splitlines()[1:]
    assert [row.split(",")[2] for row in rows] == ["completed", "error", "error", "completed"]
    assert "motion.b: expected a number, got 'fast'" in rows[1]
