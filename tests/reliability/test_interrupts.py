"""SIGINT and SIGTERM at several moments of a real ``scpm`` process: before the simulation,
mid-stream (the samples half written), mid-write (a file of the set under its temporary
name), at the renames (held until they are done) and between a sweep's chunks. Each ends with one line, ``scpm: interrupted;
...``, exit 130 or 143, no traceback, no temporary file, and the previous folder as it
was (or, for a sweep, the finished chunks kept for --resume)."""

from __future__ import annotations

import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from battery import GOOD, leftovers, replace_line, snapshot

HOOKED = Path(__file__).with_name("hooked_scpm.py")
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}

SWEEP = (
    GOOD.replace("\n[", "\n[scenario.") + '[sweep]\nchunk = 1\n[[parameter]]\nkey = "start.s"\nrange = [-0.8, -0.6]\ncount = 3\n'
)
"""Three runs of the five-step five-bar, one chunk each."""


def interrupt(hook: str, sig: int, *args) -> tuple[int, list[str]]:
    """Run ``scpm ARGS`` stopped at ``hook``, send it ``sig`` there; (exit code, stderr lines but the hook's)."""
    proc = subprocess.Popen(
        [sys.executable, str(HOOKED), hook, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    lines, deadline = [], time.monotonic() + 240
    with selectors.DefaultSelector() as selector:
        selector.register(proc.stderr, selectors.EVENT_READ)
        while time.monotonic() < deadline and selector.select(deadline - time.monotonic()):
            line = proc.stderr.readline()
            if not line:
                break
            lines.append(line.rstrip("\n"))
            if line.startswith(f"HOOK {hook}"):
                break
    if not lines or not lines[-1].startswith(f"HOOK {hook}"):
        proc.kill()
        pytest.fail(f"the hook {hook} was not reached: {lines} {proc.communicate()}")
    proc.send_signal(sig)
    _, rest = proc.communicate(timeout=120)
    lines += rest.splitlines()
    return proc.returncode, [line for line in lines if not line.startswith("HOOK ")]


def assert_one_line(code: int, lines: list[str], sig: int, note: str) -> None:
    assert code == CODES[sig], lines
    assert not any("Traceback" in line for line in lines), lines
    assert len(lines) == 1 and lines[0].startswith(f"scpm: interrupted; {note}"), lines


@pytest.fixture
def scenario(tmp_path):
    file = tmp_path / "good.toml"
    file.write_text(GOOD)
    return file


@pytest.fixture
def previous(cli, tmp_path, scenario):
    out = tmp_path / "out"
    assert cli("simulate", scenario, "--out", out).code == 0
    return out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("hook", ["simulate", "write"])
def test_interrupted_before_or_while_writing_leaves_the_previous_folder(tmp_path, scenario, previous, hook, sig):
    before = snapshot(previous)
    code, lines = interrupt(hook, sig, "simulate", scenario, "--out", previous, "--figure")
    assert_one_line(code, lines, sig, "nothing written")
    assert snapshot(previous) == before and not leftovers(tmp_path)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_mid_stream_leaves_the_previous_folder(tmp_path, previous, sig):
    # 4101 samples in blocks of 4096: stopped at the second block, the first one's CSV rows
    # are on disk under the set's temporary name
    long_run = tmp_path / "long.toml"
    long_run.write_text(replace_line(GOOD, "duration", "duration = 41.0"))
    before = snapshot(previous)
    code, lines = interrupt("block", sig, "simulate", long_run, "--out", previous)
    assert_one_line(code, lines, sig, "nothing written")
    assert snapshot(previous) == before and not leftovers(tmp_path)


def test_interrupted_while_writing_a_new_folder_leaves_nothing(tmp_path, scenario):
    code, lines = interrupt("write", signal.SIGTERM, "simulate", scenario, "--out", tmp_path / "new" / "out")
    assert_one_line(code, lines, signal.SIGTERM, "nothing written")
    assert not (tmp_path / "new").exists() and not leftovers(tmp_path)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupt_at_the_renames_waits_for_them(tmp_path, scenario, previous, sig):
    (previous / "events.json").write_text("stale")
    code, lines = interrupt("swap", sig, "simulate", scenario, "--out", previous)
    assert_one_line(code, lines, sig, f"the results were written to {previous} in full")
    assert sorted(p.name for p in previous.iterdir()) == ["events.json", "trajectory.csv", "trajectory.npz"]
    assert (previous / "events.json").read_text() != "stale" and not leftovers(tmp_path)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_sweep_keeps_its_chunks_for_resume(cli, tmp_path, sig):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    out = tmp_path / "out"
    code, lines = interrupt("chunk", sig, "sweep", sweep, "--out", out, "--no-progress")
    assert_one_line(code, lines, sig, f"1 of 3 chunks are kept in {out}: run the same command with --resume")
    assert sorted(p.name for p in (out / "chunks").iterdir()) == ["00000.json"] and not (out / "summary.csv").exists()
    resumed = cli("sweep", sweep, "--out", out, "--resume", "--no-progress")
    assert resumed.code == 0 and "computed chunks [1, 2]" in resumed.out, resumed
    assert (out / "summary.csv").exists() and not leftovers(tmp_path)


def test_an_interrupted_sweep_over_finished_results_leaves_them(cli, tmp_path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    out = tmp_path / "out"
    assert cli("sweep", sweep, "--out", out, "--no-progress").code == 0
    before = snapshot(out)
    partial = tmp_path / ".out.sweep-partial"
    code, lines = interrupt("chunk", signal.SIGTERM, "sweep", sweep, "--out", out, "--no-progress")
    assert_one_line(code, lines, signal.SIGTERM, f"1 of 3 chunks are kept in {partial}")
    assert lines[0].endswith(f"{out} is as it was") and snapshot(out) == before
    resumed = cli("sweep", sweep, "--out", out, "--resume", "--no-progress")
    assert resumed.code == 0 and "computed chunks [1, 2]" in resumed.out, resumed
    assert not partial.exists() and not leftovers(tmp_path)
    assert snapshot(out)["summary.csv"] == before["summary.csv"]  # the same sweep, the same rows
