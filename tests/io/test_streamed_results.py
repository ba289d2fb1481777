"""A run streamed to its files block by block: the same numbers and the same files as one
pass over all samples (numpy's own writers on arrays computed in one call are the
reference), memory that does not grow with the samples beyond q and a few measures, and
refusals of non-finite values that arrive in a later block."""

from __future__ import annotations

import dataclasses
import io
import json
import sys
import tracemalloc

import numpy as np
import pytest

from scpm.dynamics.analysis import torque_verdicts, trajectory_dynamics, with_dynamics
from scpm.errors import NonFiniteResultError
from scpm.io.results import DYNAMICS_FIELDS, TRAJECTORY_FIELDS, TrajectoryWriter, array_units, event_units
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario, stream_scenario
from scpm.sc.integrator import sample_trajectory
from scpm.sc.simulate import KeptSamples, simulate
from scpm.sc.trajectory import Trajectory

simulate_module = sys.modules["scpm.sc.simulate"]  # the package re-exports the function under the same name
results_module = sys.modules["scpm.io.results"]
CHUNK = 4096  # the per-sample programs' largest chunk: the smallest block allowed


@pytest.fixture
def small_blocks(monkeypatch):
    """Blocks of one chunk, npz arrays moved to files past 64 kB, torque verdicts 8 DK
    events at a time: a few thousand samples take every path of a long run."""
    monkeypatch.setattr(simulate_module, "BLOCK", CHUNK)
    monkeypatch.setattr(results_module, "SPILL_BYTES", 2**16)
    monkeypatch.setattr(sys.modules["scpm.pipeline.scenario"], "VERDICT_GROUP", 8)


@pytest.fixture(scope="module")
def demo():
    return load_scenario(bundled_scenario("demo"))


def _reference_files(result, scenario, folder):
    """trajectory.npz and .csv of ``result`` by numpy.savez_compressed and numpy.savetxt."""
    arrays = {"t": result.t, **{name: result[name] for name in TRAJECTORY_FIELDS + DYNAMICS_FIELDS}}
    units = {name: unit for name, unit in array_units(scenario.mechanism, result).items() if name in arrays}
    folder.mkdir()
    np.savez_compressed(folder / "trajectory.npz", **arrays, units=np.array(json.dumps(units)))
    columns = [values.reshape(len(result.t), -1).astype(float) for values in arrays.values()]
    header = []
    for name, values in arrays.items():
        header += [name] if values.ndim == 1 else [f"{name}_{i}" for i in range(values.shape[1])]
    text = io.StringIO()
    np.savetxt(text, np.hstack(columns), delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return folder / "trajectory.npz", text.getvalue()


def test_blocks_give_the_numbers_and_files_of_one_pass(demo, small_blocks, tmp_path):
    # 2 blocks of 4096 and a last one of 809 samples, with torques: every array equals
    # the one computed over all samples in one call, and the streamed files equal numpy's.
    scenario = dataclasses.replace(demo, duration=90.0)
    result = run_scenario(scenario)
    n = len(result.t)
    assert n == 9001 and result.trajectory.has_dynamics
    whole = sample_trajectory(scenario.mechanism, scenario.path, scenario.law, result.q)
    torques = trajectory_dynamics(scenario.mechanism, scenario.dynamics, scenario.path, scenario.law, result.q)
    for name, values in {**whole, **{k: torques[k] for k in Trajectory.DYNAMICS}}.items():
        assert result[name].tobytes() == np.asarray(values).tobytes(), name
    assert result["ik_measure"].tobytes() == whole["null_normalized"][:, 0].tobytes()
    verdicts = torque_verdicts(scenario.mechanism, scenario.dynamics, scenario.path, scenario.law, result)
    assert [None if e.dynamics is None else e.dynamics.to_dict() for e in result.events] == [
        None if v is None else v.to_dict() for v in verdicts
    ]

    with TrajectoryWriter(tmp_path / "streamed", mechanism=scenario.mechanism) as writer:
        blocks = []

        def consume(first, total, arrays):
            blocks.append((first, total))
            writer(first, total, arrays)

        run = stream_scenario(scenario, consume)
        files = writer.finish(run.events)
    assert blocks == [(0, n), (CHUNK, n), (2 * CHUNK, n)]
    assert sum(e.source.is_dk for e in run.events) > 8  # the verdicts came in several groups
    assert any((tmp_path / "streamed").iterdir()) and not [p for p in (tmp_path / "streamed").iterdir() if p.name[0] == "."]
    npz, csv = _reference_files(result, scenario, tmp_path / "reference")
    with np.load(files["trajectory.npz"]) as got, np.load(npz) as expected:
        assert got.files == expected.files
        for name in expected.files:
            assert got[name].dtype == expected[name].dtype and got[name].tobytes() == expected[name].tobytes(), name
    assert files["trajectory.csv"].read_text(encoding="latin1") == csv
    doc = [e.to_dict() | {"units": event_units(scenario.mechanism, e.x, dynamics=e.dynamics is not None)} for e in result.events]
    assert files["events.json"].read_text() == json.dumps(doc, indent=2) + "\n"
    assert run.max_residual == result["residual"].max() and run.t.tobytes() == result.t.tobytes()


def test_numerical_derivatives_are_streamed_from_the_whole_run(demo):
    # Central differences need each sample's neighbours: that run is computed whole, then
    # handed over in blocks, the numbers those of simulate and with_dynamics.
    scenario = dataclasses.replace(demo, duration=2.2, derivatives="numerical")
    expected = with_dynamics(
        simulate(scenario.mechanism, scenario.path, scenario.law, scenario.q0, duration=2.2, step=scenario.step),
        scenario.mechanism,
        scenario.dynamics,
        scenario.path,
        scenario.law,
        derivatives="numerical",
    )
    kept = KeptSamples()
    result = stream_scenario(scenario, kept).result(kept.arrays)
    assert set(result.arrays) == set(expected.arrays)
    for name, values in expected.arrays.items():
        assert result[name].tobytes() == values.tobytes(), name
    assert [e.to_dict() for e in result.events] == [e.to_dict() for e in expected.events]


def _traced_peak(scenario, samples: int) -> int:
    """Peak traced memory [bytes] of a streamed run of ``samples`` whose blocks are dropped."""
    run = dataclasses.replace(scenario, duration=(samples - 1) * float(scenario.step))
    stream_scenario(run, lambda *block: None)  # compiled and loaded: only the run's own arrays are traced below
    tracemalloc.start()
    try:
        stream_scenario(run, lambda *block: None)
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_a_streamed_run_keeps_only_q_and_its_measures(demo, small_blocks):
    # Per sample a run keeps q (n+1 floats) and the dense output's copy, t, the two
    # measures of the events: about 90 bytes for the five-bar, where its samples' arrays
    # are 288 bytes (36 floats) a copy. Between 2 and 8 blocks, the peak may grow by
    # at most 160 bytes a sample.
    scenario = dataclasses.replace(demo, dynamics=None)
    small, large = 2 * CHUNK + 1, 8 * CHUNK + 1
    growth = (_traced_peak(scenario, large) - _traced_peak(scenario, small)) / (large - small)
    assert growth < 160, f"{growth:.0f} bytes per sample"


def _block(first: int, rows: int, rng) -> dict[str, np.ndarray]:
    """A block of a five-bar run's arrays, random numbers of the right shapes."""
    widths = {"x": 2, "dx": 2, "ddx": 2, "theta_a": 2, "dtheta_a": 2, "ddtheta_a": 2, "theta_p": 2, "null_vector": 3}
    arrays = {"t": 0.01 * np.arange(first, first + rows)}
    for name in TRAJECTORY_FIELDS:
        arrays[name] = rng.standard_normal((rows, widths[name]) if name in widths else rows)
    return arrays


def test_the_writer_keeps_no_samples_beyond_its_spill_size(tmp_path, rng):
    # Past spill_bytes the npz arrays go to files: between the 2nd and the 8th block of
    # 512 samples the memory the writer holds grows by less than 16 bytes a sample,
    # where the arrays are 264 bytes a sample.
    held = []
    with TrajectoryWriter(tmp_path / "out", spill_bytes=2**15) as writer:
        tracemalloc.start()
        try:
            for i in range(8):
                block = _block(512 * i, 512, rng)
                writer(512 * i, 8 * 512, block)
                del block
                held.append(tracemalloc.get_traced_memory()[0])
        finally:
            tracemalloc.stop()
        files = writer.finish([])
    assert (held[-1] - held[1]) / (6 * 512) < 16, held
    with np.load(files["trajectory.npz"]) as data:
        assert data["t"].shape == (4096,) and data["x"].shape == (4096, 2)
        np.testing.assert_array_equal(data["t"], 0.01 * np.arange(4096))


def test_a_non_finite_value_in_a_later_block_refuses_the_run(tmp_path, rng):
    out = tmp_path / "out"
    with pytest.raises(NonFiniteResultError, match=r"^ddx: 3 non-finite values from t = 10\.25 s \(2 of 3072 samples\)"):
        with TrajectoryWriter(out, spill_bytes=2**15) as writer:
            for i in range(3):
                block = _block(1024 * i, 1024, rng)
                if i == 1:
                    block["ddx"][1, 0] = np.inf
                if i == 2:
                    block["ddx"][5] = np.nan
                    block["b"][7] = np.nan  # later in the field order: ddx is named
                writer(1024 * i, 3072, block)
            writer.finish([])
    assert not [p.name for p in out.iterdir()]  # the folder it made holds nothing: no temporary file


def test_blocks_out_of_order_are_refused(tmp_path, rng):
    with TrajectoryWriter(tmp_path / "out") as writer:
        writer(0, 20, _block(0, 10, rng))
        with pytest.raises(ValueError, match="^first: blocks must come in order, expected row 10, got 0"):
            writer(0, 20, _block(0, 10, rng))
