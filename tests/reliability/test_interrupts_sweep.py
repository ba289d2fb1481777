"""SIGINT and SIGTERM in a sweep computed in threads (``scpm sweep --workers 2``), run as the
console script runs it: the command ends at once (the chunks not started are cancelled, the
ones in flight abandoned, not waited for), with one line saying how many chunks are kept
for ``--resume``, exit 130 or 143 and no traceback; the chunk files on disk are whole and
exactly the ones finished before the signal, and ``--resume`` completes the sweep to the
rows of an uninterrupted run."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time

import pytest
from battery import GOOD, leftovers
from test_interrupts import CODES, assert_one_line, console_script, stderr_until

CHUNKS = 8
SWEEP = (
    GOOD.replace("\n[", "\n[scenario.")
    + f'[sweep]\nchunk = 1\n[[parameter]]\nkey = "start.s"\nrange = [-0.8, -0.6]\ncount = {CHUNKS}\n'
)
"""Eight runs of the five-step five-bar, one chunk each."""

SLOW = 3.0
"""Seconds each chunk takes at least in the hooked process (a sleep after its rows are
computed; 0.5 s more for the odd ones), so that at the signal some chunks are in flight
and others not started: the uninterrupted rest takes several times SLOW."""

HOOKED = """
import sys, time
import scpm.io.sweep_output, scpm.pipeline.sweep_schedule

run_chunk_later, write_chunk = scpm.pipeline.sweep_schedule.run_chunk_later, scpm.io.sweep_output.write_chunk
pause = sys.argv.pop(1) == "writing"

def slow_chunk(sweep, index):  # the worker threads' two steps of a chunk
    finish = run_chunk_later(sweep, index)

    def slow():
        rows = finish()
        time.sleep(%(slow)r + 0.5 * (index %% 2))  # chunk 1 after chunk 0: the main thread waits between them
        return rows

    return slow

def told_chunk(out, sweep, index, rows):  # in the main thread
    write_chunk(out, sweep, index, rows)
    print(f"HOOK written {index}", file=sys.stderr, flush=True)
    if pause:
        time.sleep(120)  # the signal lands in run_sweep's loop, between two chunks

scpm.pipeline.sweep_schedule.run_chunk_later = slow_chunk
scpm.io.sweep_output.write_chunk = told_chunk
from %(module)s import %(function)s
%(function)s()
"""


def hooked(moment: str, *args) -> list[str]:
    """``scpm ARGS`` through the console script's entry point, its chunks slowed down."""
    entry = console_script()[-1]  # "import sys; from MODULE import FUNCTION; sys.exit(FUNCTION())"
    module, function = re.search(r"from (\S+) import (\w+)", entry).groups()
    return [sys.executable, "-c", HOOKED % {"slow": SLOW, "module": module, "function": function}, moment, *map(str, args)]


def interrupt_after_first_chunk(command: list[str], sig: int) -> tuple[int, list[str], list[int], float]:
    """Run ``command``; at its first chunk written send ``sig``: (exit code, stderr lines but
    the hook's, the chunks it said it had written, seconds from the signal to the exit)."""
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lines = stderr_until(proc, "HOOK written")
    if not lines or not lines[-1].startswith("HOOK written"):
        proc.kill()
        pytest.fail(f"no chunk was written: {lines} {proc.communicate()}")
    sent = time.monotonic()
    proc.send_signal(sig)
    try:
        _, rest = proc.communicate(timeout=10 * SLOW * CHUNKS)
    finally:
        proc.kill()
    elapsed = time.monotonic() - sent
    lines += rest.splitlines()
    written = [int(line.split()[-1]) for line in lines if line.startswith("HOOK written")]
    return proc.returncode, [line for line in lines if not line.startswith("HOOK ")], written, elapsed


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The sweep's summary.csv, run in one go in this process (one worker)."""
    from scpm.cli import main

    folder = tmp_path_factory.mktemp("uninterrupted")
    (folder / "sweep.toml").write_text(SWEEP)
    assert main(["sweep", str(folder / "sweep.toml"), "--out", str(folder / "out"), "--no-progress"]) == 0
    return (folder / "out" / "summary.csv").read_text()


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("moment", ["waiting", "writing"])
def test_an_interrupted_sweep_in_threads_ends_at_once_and_resumes(cli, tmp_path, uninterrupted, moment, sig):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    out = tmp_path / "out"
    command = hooked(moment, "sweep", sweep, "--out", out, "--workers", 2, "--no-progress")
    code, lines, written, elapsed = interrupt_after_first_chunk(command, sig)
    # at once: not after the chunk in flight (SLOW), let alone the ones not started
    assert elapsed < SLOW / 2, (elapsed, lines)
    kept = sorted(int(f.stem) for f in (out / "chunks").glob("*.json"))
    # the ones the hook saw written, and at most the one the signal caught after its rename
    assert set(written) <= set(kept) and len(kept) <= len(written) + 1 and len(kept) < CHUNKS, (kept, written)
    assert_one_line(code, lines, sig, f"{len(kept)} of {CHUNKS} chunks are kept in {out}: run the same command with --resume")
    for index in kept:  # each whole, of this sweep
        assert json.loads((out / "chunks" / f"{index:05d}.json").read_text())["chunk"] == index
    assert not (out / "summary.csv").exists() and not leftovers(tmp_path)
    resumed = cli("sweep", sweep, "--out", out, "--resume", "--workers", 2, "--no-progress")
    missing = [i for i in range(CHUNKS) if i not in kept]
    assert resumed.code == 0 and f"computed chunks {missing}" in resumed.out, resumed
    assert (out / "summary.csv").read_text() == uninterrupted  # the same rows as in one go
    assert not leftovers(tmp_path)


def test_a_second_signal_is_the_same_interrupt(tmp_path):
    # an impatient user: SIGINT, then SIGTERM at once; one line, the first one's code
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        hooked("writing", "sweep", sweep, "--out", out, "--workers", 2, "--no-progress"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    while not proc.stderr.readline().startswith("HOOK written"):
        assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGINT)
    time.sleep(0.002)
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=10 * SLOW * CHUNKS)
    lines = [line for line in err.splitlines() if not line.startswith("HOOK ")]
    assert proc.returncode in CODES.values() and not any("Traceback" in line for line in lines), lines
    assert len(lines) == 1 and lines[0].startswith("scpm: interrupted; "), lines
    assert not leftovers(tmp_path)
