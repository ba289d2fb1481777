"""The device path: the sweep, root-finding and map programs vmapped over their batch, as on
an accelerator (``SCPM_BATCHING=vmap``, :mod:`scpm._batching`), give what the CPU's
``lax.map`` gives. Run here on the CPU, both ways, side by side."""

from __future__ import annotations

import numpy as np
import pytest

from scpm._batching import check_batching, default_batching, over_batch
from scpm.errors import ArgumentError
from scpm.io.sweep_file import parse_sweep
from scpm.pipeline.sweep import run_chunk

# Starts on both sides of the demo's DK singularities at x = -0.5 and 0.5 (the rod and arm
# aligned), both directions of motion, other rates: DK events with torque verdicts.
SWEEP = {
    "sweep": {"chunk": 6, "seed": 3},
    "scenario": {
        "mechanism": {"kind": "five_bar", "a": [1.0, 1.0], "l": [1.0, 1.0], "m": [1.0, 1.0]},
        "path": {"kind": "line", "point": [0.0, 1.0], "direction": [1.0, 0.0]},
        "start": {"s": -0.7, "working_mode": [1, -1]},
        "motion": {"b": 1.0, "duration": 2.5, "step": 0.01},
        "dynamics": {"output_mass": 1.0, "elbow_masses": [0.01, 0.01], "gravity": [0.0, -9.81]},
    },
    "parameter": [
        {"key": "start.s", "values": [-0.7, -0.2, 0.65]},
        {"key": "motion.b", "values": [1.3, -0.9]},
    ],
}

FLOAT_COLUMNS = ("t_end", "peak_tau", "t_peak_tau", "min_cond", "max_cond", "max_residual")


def _rows(monkeypatch, mode: str) -> list[dict]:
    monkeypatch.setenv("SCPM_BATCHING", mode)
    return run_chunk(parse_sweep(SWEEP), 0)


def test_a_sweep_chunk_vmapped_gives_the_rows_of_lax_map(monkeypatch):
    mapped, vmapped = _rows(monkeypatch, "map"), _rows(monkeypatch, "vmap")
    assert len(mapped) == 6 and all(row["status"] == "completed" for row in mapped)
    assert sum(row["n_torque_consistent"] + row["n_torque_infeasible"] for row in mapped) >= 4, "DK events with verdicts"
    for a, b in zip(mapped, vmapped):
        floats = {k for k in a if k in FLOAT_COLUMNS}
        assert {k: v for k, v in a.items() if k not in floats} == {k: v for k, v in b.items() if k not in floats}
        for k in floats:
            scale = max(abs(a[k]), 1.0)
            assert abs(a[k] - b[k]) <= 1e-9 * scale, (k, a[k], b[k])


def test_event_roots_vmapped_equal_the_roots_one_after_the_other(five_bar, line_path):
    import scpm
    from scpm.sc.start import start_state

    q0 = start_state(five_bar, line_path, -0.7, working_mode=[1, -1])
    result = scpm.simulate(five_bar, line_path, scpm.NaturalMotion(1.0), q0, duration=2.5, step=0.01)
    sol = result.sol
    described = sol.describe(result.t)
    # sign changes of the IK measure (crossings) and of the DK measure's rate (its touchings)
    ik, dk_rate = np.asarray(described["values"][:, 1]), np.asarray(described["rates"][:, 0])
    crossings = [np.flatnonzero(np.sign(v[:-1]) != np.sign(v[1:])) for v in (ik, dk_rate)]
    assert crossings[0].size >= 4 and crossings[1].size >= 1
    cross = np.concatenate(crossings)
    lo, hi = result.t[cross], result.t[cross + 1]
    which = np.repeat([1, 0], [c.size for c in crossings])
    derivative = np.repeat([False, True], [c.size for c in crossings])
    sol.batching = "map"
    one_by_one = sol.roots(lo, hi, which, derivative)
    sol.batching = "vmap"
    at_once = sol.roots(lo, hi, which, derivative)
    assert np.all((lo <= one_by_one) & (one_by_one <= hi))
    np.testing.assert_allclose(at_once, one_by_one, rtol=0, atol=1e-12)


def test_a_singularity_map_vmapped_equals_the_blocked_map(five_bar, monkeypatch):
    from scpm.studies.maps import singularity_map

    axes = (np.linspace(-1.5, 1.5, 41), np.linspace(0.2, 1.8, 37))
    maps = {}
    for batching in ("map", "vmap"):
        monkeypatch.setenv("SCPM_BATCHING", batching)
        maps[batching] = singularity_map(five_bar, axes, modes=[[1, -1]]).arrays
    blocked, vmapped = maps["map"], maps["vmap"]
    assert np.any(blocked["reachable"]) and not np.all(blocked["reachable"])
    for key in blocked:
        np.testing.assert_allclose(vmapped[key], blocked[key], rtol=1e-12, atol=1e-14, err_msg=key)


def test_the_batching_follows_the_backend_unless_chosen(monkeypatch):
    import jax

    monkeypatch.delenv("SCPM_BATCHING", raising=False)
    assert default_batching() == ("map" if jax.default_backend() == "cpu" else "vmap")
    monkeypatch.setenv("SCPM_BATCHING", "vmap")
    assert default_batching() == "vmap"
    monkeypatch.setenv("SCPM_BATCHING", "pmap")
    with pytest.raises(ArgumentError, match=r"^SCPM_BATCHING: expected one of map, vmap, got 'pmap'$"):
        default_batching()
    with pytest.raises(ArgumentError, match="^batching: "):
        check_batching("threads")


def test_over_batch_stacks_alike_both_ways():
    import jax.numpy as jnp

    items = {"a": jnp.arange(5.0), "b": jnp.arange(10.0).reshape(5, 2)}

    def fn(item):
        return {"sum": item["a"] + item["b"].sum(), "pair": item["b"] * item["a"]}

    mapped, vmapped = over_batch(fn, items, "map"), over_batch(fn, items, "vmap")
    for key in mapped:
        np.testing.assert_array_equal(mapped[key], vmapped[key])
    np.testing.assert_array_equal(mapped["sum"], [1.0, 6.0, 11.0, 16.0, 21.0])
