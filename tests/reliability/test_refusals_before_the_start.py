"""Oversized requests are refused from their counts before the scenario's start state is
computed: that costs a compiled program (loaded or compiled, with LAPACK set up), which
is most of what a refusal would otherwise take. The start state is made to fail here:
the refusal names the size, so it came first."""

from __future__ import annotations

import sys

import pytest
from battery import GOOD, assert_refused
from test_refusals_sweep import _ranges, sweep_text

from scpm.io.scenario import bundled_scenario


@pytest.fixture
def no_start_state(monkeypatch):
    """A scenario's start state that cannot be computed: any use of it fails the test."""

    def refused(*args, **kwargs):
        raise AssertionError("the start state was computed before the size was checked")

    monkeypatch.setattr(sys.modules["scpm.io.scenario"], "start_state", refused)


def test_a_sweep_of_too_many_runs_is_refused_before_the_start_state(cli, tmp_path, no_start_state):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(sweep_text(parameters=_ranges(10**5, keys=("start.s", "motion.b", "mechanism.m"))))
    line = assert_refused(cli("sweep", sweep, "--out", tmp_path / "out"), "parameter")
    assert "1e+15 runs" in line and not (tmp_path / "out").exists()


def test_an_oversized_map_is_refused_before_the_start_state(cli, tmp_path, no_start_state):
    out = tmp_path / "out"
    outcome = cli("map", bundled_scenario("fig8"), "--out", out, "--resolution", 4000, "--volume", 720)
    line = assert_refused(outcome, "--volume")
    assert "above the limit" in line and not out.exists()


def test_a_map_of_a_bad_mechanism_is_refused_by_the_scenario_load(cli, tmp_path, no_start_state):
    # the early check builds the mechanism alone; where that fails, the load says why
    scenario = tmp_path / "bad.toml"
    scenario.write_text(GOOD.replace('kind = "five_bar"', 'kind = "six_bar"'))
    assert_refused(cli("map", scenario, "--out", tmp_path / "out", "--resolution", 4000), "mechanism.kind")
