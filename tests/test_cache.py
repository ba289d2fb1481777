"""The persistent trace cache gives the same results as plain jit, across processes."""

import contextlib
import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from scpm import _cache
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario


def kinematic_demo():
    """The demo without its [dynamics]: the SC run and its events, the fewest programs that
    exercise the cache on a real run (the torque programs would triple each test's compiling)."""
    return dataclasses.replace(load_scenario(bundled_scenario("demo")), dynamics=None)


@contextlib.contextmanager
def _own_cache(folder):
    """The program cache at ``folder`` (None: off) within, the run's (tests/conftest.py) put aside."""
    previous = _cache.folder()
    _cache.unload_all()
    _cache.enable(folder)
    try:
        yield folder
    finally:
        _cache.enable(previous)
        _cache.unload_all()


@pytest.fixture
def cache_folder(tmp_path):
    """An empty cache of the test's own."""
    with _own_cache(tmp_path) as folder:
        yield folder


@pytest.fixture(params=[False, True], ids=["no-cache", "cache"])
def cache_or_none(request, tmp_path):
    """No program cache, then an empty one of the test's own (its folder)."""
    with _own_cache(tmp_path if request.param else None) as folder:
        yield folder


def test_cached_run_equals_plain_run(cache_folder):
    scenario = kinematic_demo()
    cached = run_scenario(scenario)
    assert list((cache_folder / "programs").glob("*.bin")), "programs were stored"
    _cache.enable(None)
    plain = run_scenario(scenario)
    for name in ("x", "theta_a", "null_vector"):
        np.testing.assert_array_equal(cached[name], plain[name])
    assert [(e.kind, e.t) for e in cached.events] == [(e.kind, e.t) for e in plain.events]


def test_programs_beyond_the_map_budget_are_dropped_and_reloaded(cache_folder, monkeypatch):
    # XLA:CPU maps each kernel's code separately; a long run (the HEXA planner) would
    # otherwise reach Linux's vm.max_map_count. With no budget at all only the newest
    # program stays loaded, and every other one comes back from its file, unchanged.
    monkeypatch.setattr(_cache, "MAP_BUDGET", 0)
    scenario = kinematic_demo()
    first = run_scenario(scenario)
    stored = {p.stem for p in (cache_folder / "programs").glob("*.bin")}
    assert len(stored) >= 3
    loaded = _cache.loaded_programs()
    assert len(stored & set(loaded)) == 1, "only the newest stored program stays loaded"
    if sys.platform == "linux":
        assert loaded[next(reversed(loaded))] > 0, "its maps were counted"
    second = run_scenario(scenario)
    assert {p.stem for p in (cache_folder / "programs").glob("*.bin")} == stored, "reloaded, not recompiled"
    for name in ("x", "theta_a", "null_vector"):
        np.testing.assert_array_equal(first[name], second[name])


def test_a_second_process_loads_the_programs(tmp_path):
    code = (
        "import dataclasses, sys, numpy as np; from scpm import _cache; _cache.enable(sys.argv[1]);"
        "from scpm.io.scenario import bundled_scenario, load_scenario; from scpm.pipeline import run_scenario;"
        "r = run_scenario(dataclasses.replace(load_scenario(bundled_scenario('demo')), dynamics=None));"
        "print(repr(float(np.abs(r['theta_a']).sum())), [e.kind for e in r.events])"
    )
    first = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True)
    programs = sorted(p.name for p in (tmp_path / "programs").glob("*.bin"))
    second = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True)
    assert first.stdout == second.stdout
    assert sorted(p.name for p in (tmp_path / "programs").glob("*.bin")) == programs, "nothing recompiled"
    # A damaged store (a truncated file) costs a recompilation, never a wrong or failed run.
    for file in (tmp_path / "programs").glob("*.bin"):
        file.write_bytes(file.read_bytes()[:100])
    third = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, check=True)
    assert third.stdout == first.stdout


def _compile_then_load(code: str, folder) -> list[subprocess.CompletedProcess]:
    """``python -c code folder`` twice, the program cache in ``folder``: the first process
    compiles and stores, the second loads; both must succeed and a program be stored."""
    runs = [subprocess.run([sys.executable, "-c", code, str(folder)], capture_output=True, text=True) for _ in range(2)]
    assert [r.returncode for r in runs] == [0, 0], runs[1].stderr[-2000:]
    assert list((folder / "programs").glob("*.bin")), "the program was stored and loaded"
    return runs


def test_a_stored_program_with_lapack_calls_runs_in_a_fresh_process(tmp_path):
    # A 6 x 6 determinant is an LU factorisation by LAPACK (the HEXA's D_x f): a loaded
    # executable used to call jaxlib's LAPACK kernels before they were initialised (segfault).
    code = (
        "import sys, jax.numpy as jnp; from scpm import _cache; _cache.enable(sys.argv[1]);"
        "det = _cache.cached_jit(lambda a: jnp.linalg.det(a));"
        "print(repr(float(det(jnp.eye(6) * 2.0 + jnp.ones((6, 6))))))"
    )
    runs = _compile_then_load(code, tmp_path)
    assert runs[0].stdout == runs[1].stdout
    assert float(runs[0].stdout) == pytest.approx(256.0)  # det(2 I + 1 1^T) = 2^5 (2 + 6)


def test_a_stored_program_without_lapack_calls_loads_without_initialising_lapack(tmp_path):
    # Initialising jaxlib's LAPACK kernels imports SciPy's LAPACK (about 0.1 s of a warm
    # run): a loaded program does it only when it calls them.
    code = (
        "import sys, jax.numpy as jnp; from scpm import _cache; _cache.enable(sys.argv[1]);"
        "square = _cache.cached_jit(lambda a: a @ a + 1.0);"
        "print(repr(float(square(jnp.eye(3) * 2.0).sum())), 'scipy.linalg' in sys.modules)"
    )
    runs = _compile_then_load(code, tmp_path)
    assert runs[1].stdout.split() == ["21.0", "False"]  # (2 I)^2 + 1: 3 x 4 + 9 x 1


def test_functions_with_the_same_arguments_keep_their_own_programs(cache_folder):
    # Programs are keyed by function as well as by argument layout: two functions (or one
    # function under two compiler options) called alike must not share a program.
    import jax.numpy as jnp

    def power(x):
        return x * x

    double = _cache.cached_jit(lambda x: 2.0 * x)
    square = _cache.cached_jit(power)
    cube = _cache.cached_jit(lambda x: x * x * x)
    unfused = _cache.cached_jit(power, compiler_options={"xla_disable_hlo_passes": "fusion"})
    x = jnp.arange(3.0) + 2.0
    np.testing.assert_array_equal(double(x), [4.0, 6.0, 8.0])
    np.testing.assert_array_equal(square(x), [4.0, 9.0, 16.0])
    np.testing.assert_array_equal(cube(x), [8.0, 27.0, 64.0])
    np.testing.assert_array_equal(unfused(x), [4.0, 9.0, 16.0])
    assert len(list((cache_folder / "programs").glob("*.bin"))) == 4


def test_functions_with_compiler_options_nest_in_other_traces(cache_or_none):
    # jax.jit refuses compiler options on a nested jit: a cached_jit with options called inside
    # another jit (or vmap) must trace as the plain function, with or without a program cache
    # (the sweep's batched start states call the IK branches so; a run without the cache, as
    # from a script or a benchmark, failed there).
    import jax
    import jax.numpy as jnp

    quick = _cache.cached_jit(lambda x: jnp.sin(x) * x, compiler_options={"xla_backend_optimization_level": 0})
    outer = _cache.cached_jit(lambda xs: jax.vmap(quick)(xs) + 1.0)
    x = jnp.linspace(0.0, 1.0, 5)
    np.testing.assert_allclose(outer(x), np.sin(np.asarray(x)) * np.asarray(x) + 1.0, rtol=1e-15)
    np.testing.assert_allclose(jax.jit(jax.grad(quick))(0.5), np.cos(0.5) * 0.5 + np.sin(0.5), rtol=1e-15)
    np.testing.assert_allclose(quick(x), np.sin(np.asarray(x)) * np.asarray(x), rtol=1e-15)


def test_short_work_compiles_its_own_quick_program(cache_or_none):
    # Within short_work a quick_when_short program compiles with QUICK's options, as a program
    # of its own (a second file in the cache), with the same results; nested in another trace
    # it traces as the plain function; outside, and for other programs, nothing changes.
    import jax
    import jax.numpy as jnp

    folder = cache_or_none
    tiered = _cache.cached_jit(lambda x: jnp.sin(x) * x, quick_when_short=True)
    plain = _cache.cached_jit(lambda x: jnp.cos(x) * x)
    x = jnp.linspace(0.0, 1.0, 5)
    expected = np.sin(np.asarray(x)) * np.asarray(x)
    np.testing.assert_allclose(tiered(x), expected, rtol=1e-15)
    np.testing.assert_allclose(plain(x), np.cos(np.asarray(x)) * np.asarray(x), rtol=1e-15)
    stored = set((folder / "programs").glob("*.bin")) if folder else set()
    with _cache.short_work():
        np.testing.assert_allclose(tiered(x), expected, rtol=1e-15)
        np.testing.assert_allclose(plain(x), np.cos(np.asarray(x)) * np.asarray(x), rtol=1e-15)
        np.testing.assert_allclose(jax.jit(jax.vmap(tiered))(x), expected, rtol=1e-15)
        with _cache.short_work(False):  # an inner block cannot turn it off
            np.testing.assert_allclose(tiered(x), expected, rtol=1e-15)
    if folder:
        added = set((folder / "programs").glob("*.bin")) - stored
        assert len(stored) == 2 and len(added) == 1, (stored, added)  # the quick program alone
    with _cache.short_work(False):
        np.testing.assert_allclose(tiered(x), expected, rtol=1e-15)
    if folder:
        assert len(list((folder / "programs").glob("*.bin"))) == 3


_TIERS = """
import json, sys
import numpy as np
import scpm
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario, scenario as pipeline

out, tiers = {}, (pipeline.SHORT_RUN, 0)  # the quick programs, then the optimised ones
for name in sys.argv[1:]:
    runs = []
    for short_run in tiers:
        pipeline.SHORT_RUN = short_run
        result = run_scenario(load_scenario(bundled_scenario(name)))
        runs.append((result, [e.to_dict() for e in result.events]))
    (a, ea), (b, eb) = runs
    judged = ("kind", "source", "contact", "torque_verdict", "det_order", "numerator_order", "blowup_exponent")
    regular = a["cond_dk"] < 1e4
    out[name] = {
        "events": len(ea),
        "same": len(ea) == len(eb) and all(all(x.get(k) == y.get(k) for k in judged) for x, y in zip(ea, eb)),
        "dt": max((abs(x["t"] - y["t"]) for x, y in zip(ea, eb)), default=0.0),
        "dtau": float(np.max(np.abs(a["tau"] - b["tau"])[regular]) / np.max(np.abs(a["tau"][regular]))),
    }
print(json.dumps(out))
"""


def test_a_short_runs_quick_programs_give_the_optimised_programs_numbers():
    # The program tier of a short run (scpm.pipeline.scenario.SHORT_RUN) changes compile time,
    # never a result: the same events, kinds and verdicts, event times and torques to round-off.
    # In a process of its own: the tests compile every program without LLVM's optimisations
    # (XLA_FLAGS, tests/conftest.py), which would make the two tiers one.
    env = {k: v for k, v in __import__("os").environ.items() if k not in ("XLA_FLAGS", "SCPM_CACHE_DIR")}
    done = subprocess.run([sys.executable, "-c", _TIERS, "fig5", "fig8"], capture_output=True, text=True, env=env, check=False)
    assert done.returncode == 0, done.stderr[-2000:]
    import json

    for name, figures in json.loads(done.stdout.splitlines()[-1]).items():
        assert figures["events"] >= 1 and figures["same"], (name, figures)
        assert figures["dt"] <= 1e-12 and figures["dtau"] <= 1e-11, (name, figures)
