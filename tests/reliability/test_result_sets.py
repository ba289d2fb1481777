"""Result folders are written as sets: a new run replaces the old folder in one step (no
stale file of an older run survives), a failure (a full disk, a failed rename, a result
that turned non-finite) leaves the previous folder exactly as it was, and nothing
temporary stays behind. These cases run the five-step five-bar for real."""

from __future__ import annotations

import errno
import os
import sys
import zipfile

import numpy as np
import pytest
from battery import GOOD, assert_refused, leftovers, replace_line, snapshot

from scpm import _files


@pytest.fixture
def scenario(tmp_path):
    file = tmp_path / "good.toml"
    file.write_text(GOOD)
    return file


@pytest.fixture
def previous(cli, tmp_path, scenario):
    """A folder holding a finished run, as a user's earlier ``scpm simulate`` left it."""
    out = tmp_path / "out"
    assert cli("simulate", scenario, "--out", out, "--figure").code == 0
    return out


def _finite_npz(file) -> bool:
    with np.load(file) as data:
        return all(np.all(np.isfinite(data[k])) for k in data.files if data[k].dtype.kind == "f")


def test_a_new_run_replaces_the_whole_old_set(cli, scenario, previous):
    (previous / "events.json").write_text("[]  stale\n")
    (previous / ".trajectory.99999999.tmp.npz").write_bytes(b"left by a killed run")
    outcome = cli("simulate", scenario, "--out", previous)  # without --figure this time
    assert outcome.code == 0, outcome.err
    assert sorted(p.name for p in previous.iterdir()) == ["events.json", "trajectory.csv", "trajectory.npz"]
    assert "stale" not in (previous / "events.json").read_text()
    assert _finite_npz(previous / "trajectory.npz")
    assert not leftovers(previous.parent)


def test_missing_parent_folders_are_created(cli, tmp_path, scenario):
    out = tmp_path / "a" / "b" / "out"
    assert cli("simulate", scenario, "--out", out).code == 0
    assert (out / "trajectory.npz").exists() and not leftovers(tmp_path)


def test_a_link_to_a_result_folder_stays_a_link(cli, tmp_path, scenario, previous):
    link = tmp_path / "latest"
    link.symlink_to(previous)
    assert cli("simulate", scenario, "--out", link).code == 0
    assert link.is_symlink() and (link / "trajectory.npz").exists() and not (previous / "trajectory.png").exists()


def _no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_full_disk_at_the_rename_leaves_the_previous_folder(cli, scenario, previous, monkeypatch):
    before = snapshot(previous)
    monkeypatch.setattr(os, "replace", _no_space)
    line = assert_refused(cli("simulate", scenario, "--out", previous), "--out")
    assert "No space left on device" in line and "as it was" in line
    assert snapshot(previous) == before and not leftovers(previous.parent)


def test_full_disk_halfway_through_a_file(cli, scenario, previous, monkeypatch):
    before = snapshot(previous)
    open_entry = zipfile.ZipFile.open

    def half_written(archive, name, mode="r", **kwargs):
        if mode == "w" and name == "s.npy":  # t.npy is in the npz already: half a zip on disk
            _no_space()
        return open_entry(archive, name, mode, **kwargs)

    monkeypatch.setattr(zipfile.ZipFile, "open", half_written)
    line = assert_refused(cli("simulate", scenario, "--out", previous), "--out")
    assert "No space left on device" in line
    assert snapshot(previous) == before and not leftovers(previous.parent)


def test_full_disk_mid_stream(cli, tmp_path, previous, monkeypatch):
    # 4101 samples in blocks of 4096: the disk fills while the second block's CSV rows go out
    from scpm.io.results import TrajectoryWriter

    monkeypatch.setattr(sys.modules["scpm.sc.simulate"], "BLOCK", 4096)
    write_csv = TrajectoryWriter._write_csv
    blocks = []

    def filling(writer, block, rows):
        blocks.append(rows)
        if len(blocks) > 1:
            _no_space()
        write_csv(writer, block, rows)

    monkeypatch.setattr(TrajectoryWriter, "_write_csv", filling)
    long_run = tmp_path / "long.toml"
    long_run.write_text(replace_line(GOOD, "duration", "duration = 41.0"))
    before = snapshot(previous)
    line = assert_refused(cli("simulate", long_run, "--out", previous), "--out")
    assert "No space left on device" in line and "as it was" in line
    assert blocks == [4096, 5] and snapshot(previous) == before and not leftovers(previous.parent)


def test_full_disk_on_a_new_folder_leaves_nothing(cli, tmp_path, scenario, monkeypatch):
    monkeypatch.setattr(os, "replace", _no_space)
    line = assert_refused(cli("simulate", scenario, "--out", tmp_path / "new" / "out"), "--out")
    assert "nothing written" in line
    assert not (tmp_path / "new").exists() and not leftovers(tmp_path)


def test_a_failed_swap_puts_the_old_folder_back(cli, scenario, previous, monkeypatch):
    before = snapshot(previous)
    rename = os.rename

    def fail_second(src, dst):
        if str(src).endswith(".tmp"):  # the new set into place: the old one is already aside
            _no_space()
        rename(src, dst)

    monkeypatch.setattr(os, "rename", fail_second)
    assert_refused(cli("simulate", scenario, "--out", previous), "--out")
    assert snapshot(previous) == before and not leftovers(previous.parent)


def test_a_run_that_turns_non_finite_ends_at_its_last_finite_sample(cli, tmp_path):
    scenario = tmp_path / "fast.toml"
    scenario.write_text(replace_line(GOOD, "b", "b = 1e6"))
    outcome = cli("simulate", scenario, "--out", tmp_path / "out")
    assert outcome.code == 1 and "non-finite" in outcome.out
    assert _finite_npz(tmp_path / "out" / "trajectory.npz")


def test_a_result_with_non_finite_values_is_refused_not_written(cli, tmp_path, previous):
    # b = 1e11: the state stays finite, its accelerations overflow at the last sample
    scenario = tmp_path / "faster.toml"
    scenario.write_text(replace_line(GOOD, "b", "b = 1e11"))
    before = snapshot(previous)
    line = assert_refused(cli("simulate", scenario, "--out", previous), "", code=1)
    assert "non-finite values" in line and "nothing written" in line
    assert snapshot(previous) == before and not leftovers(previous.parent)


def test_the_writer_refuses_nan_from_python(tmp_path, cli, scenario):
    import dataclasses

    from scpm.errors import NonFiniteResultError
    from scpm.io.results import write_results
    from scpm.io.scenario import load_scenario
    from scpm.pipeline import run_scenario
    from scpm.sc.integrator import SimulationResult

    result = run_scenario(load_scenario(scenario))
    x = result["x"].copy()
    x[3, 0] = np.nan
    bad = SimulationResult(dataclasses.replace(result.trajectory, x=x), result.events, result.status, result.message)
    with pytest.raises(NonFiniteResultError, match=r"^x: 1 non-finite values from t = 0\.03 s"):
        write_results(bad, tmp_path / "py-out")
    assert not (tmp_path / "py-out").exists()


def test_recover_after_a_killed_run(tmp_path):
    # killed between the two renames: the folder aside, the new set not yet in place
    out, dead = tmp_path / "out", 2**22 + 12345  # beyond pid_max: no such process
    aside = tmp_path / f".out.{dead}.old"
    aside.mkdir()
    (aside / "trajectory.npz").write_bytes(b"previous")
    (tmp_path / f".out.{dead}.tmp").mkdir()
    _files.recover(out)
    assert (out / "trajectory.npz").read_bytes() == b"previous"
    assert not leftovers(tmp_path)


def test_an_interrupt_held_over_the_renames_comes_after_them(tmp_path):
    from scpm.errors import Interrupted

    with pytest.raises(Interrupted) as info:
        with _files.folder_set(tmp_path / "out") as folder:
            (folder / "a.txt").write_text("new")
            with _files.deferred_interrupts():
                _files.interrupt(15)  # as the handler does on SIGTERM
                (folder / "b.txt").write_text("still written")
    assert info.value.exit_code == 143 and "nothing written" in info.value.note
    assert not (tmp_path / "out").exists() and not leftovers(tmp_path)


def test_map_writes_a_set_whose_nan_marks_only_unreachable_points(cli, tmp_path, scenario):
    out = tmp_path / "map"
    out.mkdir()
    (out / "trajectory.npz").write_bytes(b"an older simulate run")
    outcome = cli("map", scenario, "--out", out, "--resolution", "6")
    assert outcome.code == 0, outcome.err
    assert sorted(p.name for p in out.iterdir()) == ["map.npz", "map.png"]
    with np.load(out / "map.npz") as data:
        reachable = data["reachable"]
        assert np.all(np.isfinite(data["det_dk"][reachable])) and np.all(np.isnan(data["det_dk"][~reachable]))


def test_a_sweep_row_with_a_non_finite_value_is_flagged_not_written():
    from scpm.io.sweep_table import finite_row

    row = finite_row({"run": 3, "status": "completed", "error": "", "peak_tau": float("inf"), "max_cond": float("nan")})
    assert row == {"run": 3, "status": "non_finite", "error": "non-finite peak_tau, max_cond", "peak_tau": "", "max_cond": ""}


def test_a_sweep_over_another_commands_results_replaces_them_whole(cli, tmp_path, previous):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        GOOD.replace("\n[", "\n[scenario.") + '[sweep]\nchunk = 2\n[[parameter]]\nkey = "motion.b"\nvalues = [1.0, 0.5]\n'
    )
    outcome = cli("sweep", sweep, "--out", previous, "--no-progress")
    assert outcome.code == 0, outcome.err
    assert sorted(p.name for p in previous.iterdir()) == ["chunks", "summary.csv", "summary.png", "sweep.json"]
    assert not leftovers(tmp_path)
