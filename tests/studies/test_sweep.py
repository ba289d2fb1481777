"""Sweeps: the batched rows against the single-run pipeline, Dask, lost workers, resume."""

from __future__ import annotations

import copy
import os
import signal
import subprocess
import sys
import threading
import time

import jax
import numpy as np
import pytest

from scpm import _cache
from scpm.io.scenario import parse_scenario
from scpm.io.sweep_file import load_sweep, parse_sweep
from scpm.io.sweep_output import run_sweep
from scpm.io.sweep_table import read_table
from scpm.pipeline import ScenarioError, run_scenario, sweep_schedule
from scpm.pipeline.sweep import run_chunk
from scpm.pipeline.sweep_schedule import compute_chunks, run_chunks

# One structure for every test (3 s at 0.01 s, chunks of 4): each compiled program is
# built once, and kept in the persistent cache that the Dask workers and CLI share.
SWEEP = """
[sweep]
chunk = 4
seed = 5

[scenario]
mechanism = {kind = "five_bar", a = [1.0, 1.0], l = [1.0, 1.0], m = [1.0, 1.0]}
path = {kind = "line", point = [0.0, 1.0], direction = [1.0, 0.0]}
start = {s = -0.7, working_mode = [1, -1]}
motion = {b = 1.0, duration = 3.0, step = 0.01}
dynamics = {output_mass = 1.0, elbow_masses = [0.01, 0.01], gravity = [0.0, 0.0]}

[[parameter]]
key = "start.s"
values = [-0.75, -0.7, 0.3, 0.6]

[[parameter]]
key = "mechanism.m"
values = [[1.0, 1.0], [1.1, 0.9], [-1.0, 1.0]]

[[parameter]]
key = "motion.b"
random = "uniform"
low = 0.8
high = 1.2
"""


@pytest.fixture(scope="module")
def cache_dir():
    folder = os.environ["SCPM_CACHE_DIR"]  # this test run's (conftest.py)
    previous = _cache.folder()
    _cache.enable(folder)
    yield folder
    _cache.enable(previous)
    jax.config.update("jax_compilation_cache_dir", None)


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory):
    file = tmp_path_factory.mktemp("sweep") / "study.toml"
    file.write_text(SWEEP)
    return file


@pytest.fixture(scope="module")
def reference(cache_dir, sweep_file, tmp_path_factory):
    sweep = load_sweep(sweep_file)
    out = tmp_path_factory.mktemp("in_process")
    file, rows, computed = run_sweep(sweep, out, progress=False)
    return sweep, file.read_text(), rows, computed


def test_sweep_file_errors_name_the_field(tmp_path):
    base = {"sweep": {"scenario": "demo"}}
    with pytest.raises(ScenarioError, match=r"^parameter\[0\]\.key: "):
        parse_sweep({**base, "parameter": [{"key": "geometry.m", "values": [1]}]}, folder=tmp_path)
    with pytest.raises(ScenarioError, match=r"^parameter\[0\]\.count: "):
        parse_sweep({**base, "parameter": [{"key": "start.s", "range": [0, 1]}]}, folder=tmp_path)
    with pytest.raises(ScenarioError, match=r"^sweep\.scenario: "):
        parse_sweep({"sweep": {"scenario": "nowhere.toml"}, "parameter": [{"key": "start.s", "values": [0]}]}, folder=tmp_path)
    sweep = parse_sweep(
        {
            **base,
            "sweep": {"scenario": "demo", "seed": 3, "samples": 2},
            "parameter": [
                {"key": "start.s", "values": [0.0, 0.1]},
                {"key": "motion.b", "random": "uniform", "low": 1, "high": 2},
            ],
        }
    )
    assert len(sweep.runs) == 4 and len({r["motion.b"] for r in sweep.runs}) == 4
    assert (
        sweep.runs
        == parse_sweep(
            {
                **base,
                "sweep": {"scenario": "demo", "seed": 3, "samples": 2},
                "parameter": [
                    {"key": "start.s", "values": [0.0, 0.1]},
                    {"key": "motion.b", "random": "uniform", "low": 1, "high": 2},
                ],
            }
        ).runs
    )


def test_failed_runs_are_rows_with_their_error(reference):
    sweep, _, rows, computed = reference
    assert len(rows) == len(sweep.runs) == 12 and computed == [0, 1, 2]
    by_run = {r["run"]: r for r in rows}
    for run, params in enumerate(sweep.runs):
        row = by_run[run]
        if params["mechanism.m"][0] < 0:
            assert row["status"] == "error" and row["error"].startswith("mechanism.m: lengths must be positive")
        elif params["start.s"] == -0.75 and params["mechanism.m"] == [1.0, 1.0]:
            assert row["status"] == "error" and "out of reach of sub-chain 1" in row["error"]
        else:
            assert row["status"] == "completed", row


def test_batched_rows_match_the_single_run_pipeline(reference):
    """Independent route: simulate + find_events + with_dynamics, one run at a time."""
    sweep, _, rows, _ = reference
    checked = 0
    for row in rows:
        if row["status"] == "error":
            continue
        data = copy.deepcopy(sweep.base)
        for key, value in sweep.runs[row["run"]].items():
            section, name = key.split(".")
            data[section][name] = value
        result = run_scenario(parse_scenario(data))
        kinds = [e.kind.value for e in result.events]
        verdicts = [e.torque_verdict for e in result.events]
        for kind in ("trivial_self_motion", "dual_self_motion", "stationary_point", "dk_masked", "ik_dk_simultaneous"):
            assert row[f"n_{kind}"] == kinds.count(kind), (row["run"], kind)
        assert row["n_torque_consistent"] == verdicts.count("torque_consistent")
        assert row["n_torque_infeasible"] == verdicts.count("torque_infeasible")
        # The peak sits next to a DK singularity, where (20) amplifies round-off by
        # cond(D_x f): two compiled programs agree to about eps * cond there, not better.
        peak = np.abs(result["tau"]).max(axis=1)
        tolerance = max(1e-9, 1e-14 * result["cond_dk"][np.argmax(peak)])
        assert row["peak_tau"] == pytest.approx(peak.max(), rel=tolerance)
        assert row["max_residual"] == pytest.approx(result["residual"].max(), abs=1e-14)
        assert row["max_cond"] == pytest.approx(result["cond_dk"].max(), rel=1e-4)
        assert row["n_samples"] == len(result.t) and row["status"] == result.status.name.lower()
        checked += 1
    assert checked >= 6
    assert any(r["n_dual_self_motion"] for r in rows) and any(r["n_dk_masked"] for r in rows)
    assert any(r["n_torque_infeasible"] for r in rows if r["status"] != "error")


@pytest.fixture
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None, worker_dashboard_address=None
    ) as local:
        yield local


def test_distributed_run_equals_in_process_row_by_row(reference, cluster, tmp_path):
    sweep, csv_text, _, _ = reference
    file, rows, computed = run_sweep(sweep, tmp_path, scheduler=cluster.scheduler_address, progress=False)
    assert computed == [0, 1, 2]
    assert read_table(file) == read_table_text(csv_text, tmp_path)


def read_table_text(text, folder):
    copy_file = folder / "reference.csv"
    copy_file.write_text(text)
    return read_table(copy_file)


def test_sweep_completes_when_a_worker_dies(reference, cluster, tmp_path):
    from distributed import Client

    sweep, csv_text, _, _ = reference
    with Client(cluster.scheduler_address) as client:
        pids = client.run(os.getpid)
    outcome = {}
    worker = threading.Thread(
        target=lambda: outcome.update(result=run_sweep(sweep, tmp_path, scheduler=cluster.scheduler_address, progress=False))
    )
    worker.start()
    deadline = time.monotonic() + 240
    while not list((tmp_path / "chunks").glob("*.json")) and time.monotonic() < deadline and worker.is_alive():
        time.sleep(0.05)
    done_at_kill = len(list((tmp_path / "chunks").glob("*.json")))
    os.kill(next(iter(pids.values())), signal.SIGKILL)
    worker.join(300)
    assert "result" in outcome
    assert done_at_kill < sweep.n_chunks  # the worker died while the sweep was running
    assert read_table(outcome["result"][0]) == read_table_text(csv_text, tmp_path)


def test_resume_after_killing_the_client_computes_only_missing_chunks(reference, cache_dir, sweep_file, tmp_path):
    sweep, csv_text, _, _ = reference
    env = {**os.environ, "SCPM_CACHE_DIR": cache_dir}
    out = tmp_path / "out"
    command = [sys.executable, "-m", "scpm", "sweep", str(sweep_file), "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 240

    def finished():  # chunk files, not the hidden temporary ones (.NNNNN.PID.tmp.json) being written
        return [f for f in (out / "chunks").glob("*.json") if not f.name.startswith(".")]

    while not finished() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    done = {int(f.stem): f.stat().st_mtime_ns for f in finished()}
    assert 1 <= len(done) < sweep.n_chunks and not (out / "summary.csv").exists()
    resumed = subprocess.run(command + ["--resume"], env=env, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    missing = sorted(set(range(sweep.n_chunks)) - set(done))
    assert f"computed chunks {missing}" in resumed.stdout
    assert {i: (out / "chunks" / f"{i:05d}.json").stat().st_mtime_ns for i in done} == done
    assert read_table(out / "summary.csv") == read_table_text(csv_text, tmp_path)
    assert (out / "summary.png").exists()


def test_pipelined_and_threaded_chunks_give_run_chunks_rows(reference):
    """run_chunks (each chunk's simulation started before the previous chunk's events) and
    compute_chunks in two threads give every chunk the rows of run_chunk alone, the first in
    chunk order, the second each chunk once."""
    sweep = reference[0]
    alone = {i: run_chunk(sweep, i) for i in range(sweep.n_chunks)}
    order = list(range(sweep.n_chunks))[::-1]  # not the natural order: the runner keeps the given one
    pipelined = list(run_chunks(sweep, order))
    assert [i for i, _ in pipelined] == order
    assert all(rows == alone[i] for i, rows in pipelined)
    threaded = list(compute_chunks(sweep, range(sweep.n_chunks), workers=2))
    assert sorted(i for i, _ in threaded) == list(range(sweep.n_chunks))
    assert all(rows == alone[i] for i, rows in threaded)


def test_threaded_chunks_raise_a_workers_error_and_stop_taking_chunks(reference, monkeypatch):
    """An error in a worker thread reaches the consumer as itself; the chunks not yet taken
    are not computed, and closing the generator early returns at once."""
    sweep = reference[0]
    started = []

    def failing(sweep, index):
        started.append(index)
        if index == 1:
            raise RuntimeError("chunk 1 failed")

        def finish():
            time.sleep(0.02)  # a chunk takes time: 40 of them would take 0.8 s per thread
            return [{"run": index}]

        return finish

    monkeypatch.setattr(sweep_schedule, "run_chunk_later", failing)
    with pytest.raises(RuntimeError, match="chunk 1 failed"):
        list(compute_chunks(sweep, range(40), workers=2))
    time.sleep(0.2)  # the other thread, if still taking chunks, would go on
    assert len(started) < 40
    computed = compute_chunks(sweep, range(40), workers=2)
    first = next(computed)
    began = time.perf_counter()
    computed.close()
    assert first[0] in range(40) and time.perf_counter() - began < 1.0
