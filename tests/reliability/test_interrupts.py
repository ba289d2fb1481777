"""SIGINT and SIGTERM at several moments of a real ``scpm`` process: during its start-up
(the console script, before the package is imported and while it imports JAX), before the simulation,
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
import tomllib
from pathlib import Path

import pytest
from battery import GOOD, leftovers, replace_line, snapshot

from scpm import _files
from scpm.cli import main
from scpm.errors import Interrupted

HOOKED = Path(__file__).with_name("hooked_scpm.py")
PYPROJECT = Path(__file__).parents[2] / "pyproject.toml"
CODES = {signal.SIGINT: 130, signal.SIGTERM: 143}

SWEEP = (
    GOOD.replace("\n[", "\n[scenario.") + '[sweep]\nchunk = 1\n[[parameter]]\nkey = "start.s"\nrange = [-0.8, -0.6]\ncount = 3\n'
)
"""Three runs of the five-step five-bar, one chunk each."""


def stderr_until(proc: subprocess.Popen, prefix: str, seconds: float = 240.0) -> list[str]:
    """``proc``'s stderr lines up to the first that starts with ``prefix`` (its last line
    then), or all it wrote before it ended or ``seconds`` passed."""
    lines, deadline = [], time.monotonic() + seconds
    with selectors.DefaultSelector() as selector:
        selector.register(proc.stderr, selectors.EVENT_READ)
        while time.monotonic() < deadline and selector.select(deadline - time.monotonic()):
            line = proc.stderr.readline()
            if not line:
                break
            lines.append(line.rstrip("\n"))
            if line.startswith(prefix):
                break
    return lines


def interrupt(hook: str, sig: int, *args) -> tuple[int, list[str]]:
    """Run ``scpm ARGS`` stopped at ``hook``, send it ``sig`` there; (exit code, stderr lines but the hook's)."""
    proc = subprocess.Popen(
        [sys.executable, str(HOOKED), hook, *map(str, args)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    lines = stderr_until(proc, f"HOOK {hook}")
    if not lines or not lines[-1].startswith(f"HOOK {hook}"):
        proc.kill()
        pytest.fail(f"the hook {hook} was not reached: {lines} {proc.communicate()}")
    proc.send_signal(sig)
    try:
        _, rest = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:  # seen once in a CI-like run (mid_stream, SIGINT): say what it printed
        proc.kill()
        pytest.fail(f"{hook}: still running 120 s after the signal; stderr {lines + proc.communicate()[1].splitlines()}")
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


def console_script(*args) -> list[str]:
    """``scpm ARGS`` as the installed console script runs it: pip's script imports the entry
    point that pyproject.toml names (``[project.scripts]``) and calls it; nothing else before."""
    module, function = tomllib.loads(PYPROJECT.read_text())["project"]["scripts"]["scpm"].split(":")
    return [sys.executable, "-c", f"import sys; from {module} import {function}; sys.exit({function}())", *map(str, args)]


def _catches(pid: int, sig: int) -> bool:
    """Whether process ``pid`` has a handler of ``sig`` (Linux: SigCgt of /proc/PID/status)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("SigCgt:"):
            return bool(int(line.split()[1], 16) >> (sig - 1) & 1)
    return False


def _maps(pid: int, name: str) -> bool:
    """Whether process ``pid`` has a file whose path holds ``name`` mapped (/proc/PID/maps)."""
    return name in Path(f"/proc/{pid}/maps").read_text()


def _wait(proc: subprocess.Popen, ready, what: str, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while not ready():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"{what} never came: {proc.communicate()}")
        time.sleep(0.002)


# The moments, after the process is spawned. None comes before the entry point has set its
# handlers (SIGTERM caught: Python itself catches only SIGINT): until then the interpreter
# runs its own start-up (site, the environment's .pth files; 0.1-0.3 s on a busy machine),
# where Python's defaults apply and no code of scpm has run yet.
EARLY = {
    "handlers-set": 0.0,  # at once: the entry point's first act
    "0.05s": 0.05,
    "0.2s": 0.2,
    "0.5s": 0.5,
    "jax-importing": "jaxlib",  # as soon as JAX's extension is loaded: scpm/__init__.py is importing JAX
}


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc/PID/status (Linux)")
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("moment", list(EARLY))
def test_an_interrupt_during_the_start_up_is_one_line(tmp_path, moment, sig):
    out = tmp_path / "demo"
    spawned = time.monotonic()
    proc = subprocess.Popen(console_script("demo", "--out", out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait(proc, lambda: _catches(proc.pid, signal.SIGTERM), "the entry point's handlers")
    # set before the package's import (JAX's extension not yet loaded), not by the command
    assert not _maps(proc.pid, "jaxlib"), "SIGTERM gets a handler only once JAX is imported"
    when = EARLY[moment]
    if isinstance(when, str):
        _wait(proc, lambda: _maps(proc.pid, when), f"{when} loaded")
    else:
        time.sleep(max(0.0, spawned + when - time.monotonic()))
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
    assert_one_line(proc.returncode, err.splitlines(), sig, "nothing written")
    assert not out.exists() and not leftovers(tmp_path)


IN_A_GC_CALLBACK = """
import gc, signal, sys
import scpm._files, scpm.pipeline
from scpm.cli import main

def callback(phase, info):  # once, in the command: the handler runs here, where Python swallows what it raises
    if phase == "start" and signal.getsignal(signal.SIGTERM) is scpm._files.interrupt and not callback.fired:
        callback.fired = True
        signal.raise_signal(int(sys.argv[1]))
callback.fired = False
gc.callbacks.append(callback)
stream_scenario = scpm.pipeline.stream_scenario

def collecting(*args, **kwargs):
    gc.collect()
    return stream_scenario(*args, **kwargs)

scpm.pipeline.stream_scenario = collecting
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupt_raised_in_a_gc_callback_is_not_lost(tmp_path, scenario, previous, sig):
    # Python prints "Exception ignored in: <function ...>" and carries on: the command ran to
    # its end and replaced the folder, exit 0 (JAX's _xla_gc_callback, mid-compile, does this)
    before = snapshot(previous)
    done = subprocess.run(
        [sys.executable, "-c", IN_A_GC_CALLBACK, str(int(sig)), "simulate", scenario, "--out", previous],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert_one_line(done.returncode, done.stderr.splitlines(), sig, "nothing written")
    assert snapshot(previous) == before and not leftovers(tmp_path)


def test_importing_scpm_sets_no_handlers_and_enables_float64():
    # the console's early handlers live outside the package: a library user's process keeps its own
    check = (
        "import signal; before = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]; "
        "import scpm, jax.numpy as jnp; "
        "assert [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)] == before; "
        "assert jnp.ones(1).dtype == jnp.float64"
    )
    done = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr


def test_a_signal_while_the_handlers_are_swapped_goes_to_the_new_one():
    got = []
    previous = signal.signal(signal.SIGUSR1, _files.interrupt)
    try:
        with _files.handed_over():
            signal.raise_signal(signal.SIGUSR1)  # held: interrupt raises nothing here
            signal.signal(signal.SIGUSR1, lambda signum, frame: got.append(signum))
        assert got == [signal.SIGUSR1]
    finally:
        signal.signal(signal.SIGUSR1, previous)


def test_held_interrupts_raise_nothing_and_keep_an_outer_sections_signal():
    previous = {sig: signal.signal(sig, _files.interrupt) for sig in (signal.SIGUSR1, signal.SIGUSR2)}
    try:
        with pytest.raises(Interrupted) as raised:
            with _files.deferred_interrupts():
                signal.raise_signal(signal.SIGUSR1)  # the outer section's: raised when it ends
                with _files.held_interrupts() as held:
                    signal.raise_signal(signal.SIGUSR2)  # the inner one's: handed to its caller, not raised
                assert held == [signal.SIGUSR2]
        assert raised.value.signum == signal.SIGUSR1
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def test_after_the_command_the_handlers_are_the_ones_asked_for(capsys):
    before = [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)]
    try:
        assert main(["demo", "--help"], then=signal.SIG_IGN) == 0
        assert [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)] == [signal.SIG_IGN] * 2
        assert main(["demo", "--help"]) == 0  # by default: the ones it found
        assert [signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)] == [signal.SIG_IGN] * 2
    finally:
        for sig, handler in zip((signal.SIGINT, signal.SIGTERM), before):
            signal.signal(sig, handler)
    capsys.readouterr()
