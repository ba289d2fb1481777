"""Singularity events: location and classification on the paper's five-bar cases."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import scpm
from scpm.io.scenario import bundled_scenario, load_scenario
from scpm.pipeline import run_scenario
from scpm.sc.start import start_state

BOUNDARY = np.sqrt(3.0) - 1.0


@pytest.fixture(scope="module")
def demo_run():
    scenario = load_scenario(bundled_scenario("demo"))
    return scenario, run_scenario(scenario)


def _of_kind(result, kind):
    return [e for e in result.events if e.kind.value == kind]


def test_dual_self_motion_at_coincident_elbows(demo_run):
    _, result = demo_run
    dual = _of_kind(result, "dual_self_motion")
    assert dual, "the demo motion must pass the coincident-elbow configuration"
    for event in dual:
        assert np.linalg.norm(event.x - np.array([0.0, 1.0])) <= 1e-6
        dx = np.linalg.norm(event.dx)
        assert dx > 0.1
        assert np.linalg.norm(event.dtheta_a) <= 1e-6 * dx
        # both elbows at the origin: theta = (pi, 0) modulo 2 pi
        np.testing.assert_allclose(np.cos(event.theta_a), [-1.0, 1.0], atol=1e-9)


_DRAW = np.random.default_rng(27)
DUAL_CASES = [
    (float(np.exp(_DRAW.uniform(np.log(1e-4), np.log(2e-2)))), float(_DRAW.uniform(-0.6, 0.6)), float(sign))
    for sign in (1.0, -1.0, 1.0, -1.0)
]


@pytest.mark.parametrize("step, s0, b", DUAL_CASES, ids=[f"{c[0]:.1e}-{c[1]:+.2f}-{c[2]:+.0f}" for c in DUAL_CASES])
def test_dual_self_motions_are_the_simple_zero_of_the_joint_share_rate(step, s0, b):
    # det D_x f has a fourth-order zero at the coincident elbows: its rate's sign is decided by
    # rounding over microseconds, so the event is placed at the simple zero of joint_share's rate.
    # Whatever the step, start and direction: that zero, located on its own about the event, is
    # the event's time; joint_share vanishes there; the turn of det D_x f is within microseconds.
    scenario = load_scenario(bundled_scenario("demo"))
    mech, path = scenario.mechanism, scenario.path
    q0 = start_state(mech, path, s0, working_mode=[1, -1])
    duration = min(3.0, 20_000 * step)
    result = scpm.simulate(mech, path, scpm.NaturalMotion.create(b), q0, duration=duration, step=step)
    dual = _of_kind(result, "dual_self_motion")
    assert dual or duration < 3.0, "three seconds of the demo motion pass the coincident elbows"
    times = np.array([e.t for e in dual])
    lo = np.maximum(times - step, result.t[0])
    hi = np.minimum(times + step, result.t[-1])
    share_turn, at = result.sol.roots_and_values(lo, hi, np.full(len(times), 2), np.ones(len(times), bool))
    np.testing.assert_allclose(share_turn, times, atol=1e-12, rtol=0)
    assert np.all(at[:, 2] <= 1e-12) and np.all(np.abs(at[:, 0]) <= 1e-6)
    np.testing.assert_array_equal(at, result.sol.describe(share_turn)["values"])
    dk_turn = result.sol.roots(lo, hi, np.zeros(len(times), int), np.ones(len(times), bool))
    assert np.all(np.abs(dk_turn - times) <= 1e-4)


def test_trivial_self_motions_at_workspace_boundary_reverse_the_output(demo_run):
    _, result = demo_run
    trivial = _of_kind(result, "trivial_self_motion")
    assert len(trivial) >= 4
    ds = result["null_vector"][:, 0] * result["b"]
    for event in trivial:
        assert abs(abs(event.x[0]) - BOUNDARY) <= 1e-6
        assert event.x[1] == pytest.approx(1.0)
        k = int(round(event.t / 0.01))
        if 2 <= k < len(result.t) - 3:
            assert np.sign(ds[k - 2]) != np.sign(ds[k + 3]), "the output must reverse along the path"
        # exactly one nonzero element of n: the stretched leg's joint moves
        assert event.null_vector[0] == pytest.approx(0.0, abs=1e-9)
        assert np.count_nonzero(np.abs(event.null_vector[1:]) > 1e-6) == 1


def test_collinear_rods_are_a_masked_dk_singularity(demo_run):
    _, result = demo_run
    masked = _of_kind(result, "dk_masked")
    assert masked
    for event in masked:
        assert abs(event.dk_measure) <= 1e-6
        np.testing.assert_allclose(event.x, [0.0, 1.0], atol=1e-6)
        assert np.linalg.norm(event.dtheta_a) > 0.1


def test_events_located_to_1e9_seconds(demo_run):
    scenario, result = demo_run
    dense = result.sol
    crossings = [e for e in result.events if e.contact == "crossing" and e.source == "ik"]
    assert crossings
    times = np.array([e.t for e in crossings])
    before = dense.describe(times - 1e-9)["values"][:, 1]
    after = dense.describe(times + 1e-9)["values"][:, 1]
    assert np.all(np.sign(before) != np.sign(after))


def test_event_times_converge_with_the_step(demo_run):
    scenario, result = demo_run
    fine = scpm.simulate(scenario.mechanism, scenario.path, scenario.law, scenario.q0, duration=3.0, step=0.0025)
    coarse = [e for e in result.events if e.t < 2.9]
    fine_events = [e for e in fine.events if e.t < 2.9]
    assert [e.kind for e in coarse] == [e.kind for e in fine_events]
    gap = max(abs(a.t - b.t) for a, b in zip(coarse, fine_events))
    assert gap < 1e-6  # RK4's global error at 0.01 s, not the locator's


@pytest.fixture(scope="module")
def vertical_line():
    mech = scpm.FiveBar.create(a=(1.0, 1.0), l=(1.0, 1.0), m=(1.12, 1.12))
    path = scpm.LinePath.create([0.0, 0.0], [0.0, 1.0])
    q0 = start_state(mech, path, -0.5, working_mode=[1, -1])
    return mech, path, scpm.NaturalMotion.create(1.0), q0


def test_symmetric_vertical_line_stops_at_stationary_point(vertical_line):
    mech, path, law, q0 = vertical_line
    result = scpm.simulate(mech, path, law, q0, duration=10.0)
    assert result.status == scpm.Status.STATIONARY_POINT
    last = result.events[-1]
    assert last.kind.value == "stationary_point"
    assert last.t == pytest.approx(result.t[-1])
    # both legs stretched out at once: the output on the boundary of the workspace
    assert np.linalg.norm(last.x - mech.base_points()[0]) == pytest.approx(2.12, abs=1e-5)
    assert np.linalg.norm(last.x - mech.base_points()[1]) == pytest.approx(2.12, abs=1e-5)
    assert np.linalg.norm(last.null_vector) < 1e-5
    assert result.t[-1] < 5.0


def test_going_on_past_the_stationary_point_leaves_it(vertical_line):
    mech, path, law, q0 = vertical_line
    stopped = scpm.simulate(mech, path, law, q0, duration=10.0)
    went_on = scpm.simulate(mech, path, law, q0, duration=10.0, stop_at_stationary=False)
    assert went_on.status == scpm.Status.COMPLETED
    assert len(went_on.t) == 1001
    x_stop = stopped["x"][-1]
    later = np.linalg.norm(went_on["x"] - x_stop, axis=1)[len(stopped.t) :]
    assert later.max() > 0.5, "round-off breaks the symmetry and the discrete motion leaves again"


def test_dual_self_motion_on_vertical_line_is_a_crossing(vertical_line):
    mech, path, law, q0 = vertical_line
    result = scpm.simulate(mech, path, law, q0, duration=10.0)
    dual = _of_kind(result, "dual_self_motion")
    assert len(dual) == 1
    assert dual[0].contact == "crossing"
    assert np.linalg.norm(dual[0].dtheta_a) <= 1e-6 * np.linalg.norm(dual[0].dx)
    # x' lies in Ker D_x f (Proposition 2)
    d_x_f = np.asarray(scpm.sc.nullspace.output_jacobian(mech, jnp.asarray(dual[0].x), jnp.asarray(dual[0].theta_a)))
    assert np.linalg.norm(d_x_f @ dual[0].dx) <= 1e-6 * np.linalg.norm(d_x_f) * np.linalg.norm(dual[0].dx)


def test_a_crossing_of_the_samples_is_kept_where_the_dense_outputs_ends_share_a_sign():
    # At a high-order zero of det D_x f both ends of a crossing's bracket are round-off, and the dense
    # output (another program than the samples') may give them one sign: the root finder then finds no
    # sign change. The crossing must stay, at the sample nearer zero. Here every crossing's root
    # finding reports none; each crossing of the demo is still found, at a sample within one step.
    from scpm.sc.events import Contact, EventOptions, locate_events

    scenario = load_scenario(bundled_scenario("demo"))
    result = scpm.simulate(scenario.mechanism, scenario.path, scenario.law, scenario.q0, duration=10.0, step=0.01)
    measures = np.stack([result["dk_measure"], result["ik_measure"]], axis=-1)[None]

    class RoundedEnds:
        def describe(self, runs, times):
            return result.sol.describe(times)

        def roots_and_values(self, runs, lo, hi, which, derivative, ends=None):
            found, values = result.sol.roots_and_values(lo, hi, which, derivative, ends)
            return np.where(derivative, found, np.nan), values

    located = locate_events(RoundedEnds(), result.t[None], measures, np.array([len(result.t)]), np.array([False]), EventOptions())
    crossings = [e for e in result.events if e.contact == Contact.CROSSING]
    assert len(crossings) >= 10
    on_samples = np.isclose(located.t[:, None], result.t[None, :], rtol=0, atol=1e-12).any(axis=1)
    for event in crossings:
        near = np.abs(located.t - event.t) <= 0.01 + 1e-12
        assert near.any(), f"the crossing at {event.t:.6f} s is lost"
        assert on_samples[near].any(), f"the crossing at {event.t:.6f} s is not placed on a sample"


@jax.jit
def _compiled_bits(measures, n_valid):
    from scpm.sc.events import candidate_bits

    return candidate_bits(measures, n_valid, 0.05, jnp)


def test_candidates_screened_in_parts_equal_one_screen_of_all_samples(monkeypatch):
    """Long runs are screened CANDIDATE_COLUMNS samples at a time (bounded temporaries), a sweep's
    chunk as bits on the device: the candidates, their order included, are those of one screen,
    over random measures with zeros, several runs of different lengths and parts as short as one
    sample."""
    from scpm.sc import events

    rng, found = np.random.default_rng(11), 0
    for trial in range(200):
        runs, samples = int(rng.integers(1, 5)), int(rng.integers(2, 300))
        measures = np.cumsum(rng.standard_normal((runs, samples, 2)), axis=1) * rng.choice([1.0, 0.01])
        measures[rng.random(measures.shape) < 0.05] = 0.0
        n_valid = rng.integers(1, samples + 1, runs)
        monkeypatch.setattr(events, "CANDIDATE_COLUMNS", samples + 10)
        whole = events._candidates(measures, n_valid, 0.05)
        monkeypatch.setattr(events, "CANDIDATE_COLUMNS", int(rng.integers(1, 40)))
        parts = events._candidates(measures, n_valid, 0.05)
        for a, b in zip(whole, parts):
            assert a.dtype == b.dtype and np.array_equal(a, b), trial
        # screened as bits, in NumPy or in a compiled program (the sweep's, on the device): the same;
        # compiled once, for runs and samples padded to one shape (no candidate past n_valid)
        padded = np.zeros((4, 300, 2))
        padded[:runs, :samples] = measures
        n_padded = np.concatenate([n_valid, np.zeros(4 - runs, int)])
        for bits in (events.candidate_bits(measures, n_valid, 0.05), _compiled_bits(padded, n_padded)):
            for a, b in zip(whole, events.candidates_from_bits(np.asarray(bits))):
                assert np.array_equal(a, b), trial
        found += len(whole[0])
    assert found > 1000, "the measures have candidates to compare"


def _merged_one_by_one(runs, times, sources, contacts, n_runs, window, stationary_ends):
    """The merge rule read one zero at a time (the reference): per run in time order, a zero within
    ``window`` of the last event kept is dropped, turning it into a DK+IK event if their sources differ."""
    merged = [[] for _ in range(n_runs)]
    for i in np.lexsort((times, runs)):
        events = merged[runs[i]]
        time, source, contact = times[i], sources[i], contacts[i]
        if events and abs(time - events[-1][0]) <= window:
            prev_time, prev_source, prev_contact = events[-1]
            if prev_source != source:
                events[-1] = (
                    time if source == "ik" else prev_time,
                    "dk+ik",
                    prev_contact if prev_contact == contact else "crossing",
                )
            continue
        events.append((time, source, contact))
    for r, end in stationary_ends.items():
        merged[r].append((end, "stationary", "approach"))
    return [(r, *e) for r in range(n_runs) for e in sorted(merged[r], key=lambda e: e[0])]


class _Placed:
    """A dense output whose zero of measure j in [t_k, t_k+1] is at t_k + offset[run, k, j] (no turns)."""

    def __init__(self, offset, step):
        self.offset, self.step = offset, step

    def roots_and_values(self, runs, lo, hi, which, derivative, ends=None):
        k = np.rint(np.asarray(lo) / self.step).astype(int)
        found = np.where(which < 2, lo + self.offset[runs, k, np.minimum(which, 1)], np.nan)
        return found, np.full((len(lo), 3), np.nan)

    def describe(self, runs, times):
        ones = np.ones((len(times), 3))
        return {"normalized": ones, "values": ones}


def test_zeros_of_both_determinants_within_the_window_merge_as_read_one_by_one():
    # DK and IK zeros placed at random, many within the merge window (1e-9 s) of each other and
    # across sample times, in chains of up to four; some runs end at a stationary point
    from scpm.sc.events import CONTACTS, EVENT_SOURCES, EventOptions, locate_events

    rng, window, step, samples = np.random.default_rng(8), 1e-9, 0.01, 60
    options = EventOptions()
    merges = chains = 0
    for _ in range(40):
        n_runs = int(rng.integers(1, 5))
        t = np.arange(samples)[None, :] * step * np.ones((n_runs, 1))
        flips = rng.random((n_runs, samples - 1, 2)) < 0.5  # a sign change of measure j in [k, k + 1]
        signs = np.concatenate([np.ones((n_runs, 1, 2)), np.cumprod(np.where(flips, -1.0, 1.0), axis=1)], axis=1)
        measures = signs * rng.uniform(0.5, 1.0, signs.shape)  # no small minima: crossings only
        # each zero at a random point of its interval, or within 2 windows of either end
        near_end = rng.choice([0, 1, 2], size=flips.shape, p=[0.2, 0.4, 0.4])  # 0: anywhere, 1: near k, 2: near k + 1
        small = rng.uniform(0.0, 2.0 * window, flips.shape)
        offset = np.select([near_end == 1, near_end == 2], [small, step - small], rng.uniform(0.0, step, flips.shape))
        n_valid = np.full(n_runs, samples)
        stationary = rng.random(n_runs) < 0.3

        found = locate_events(_Placed(offset, step), t, measures, n_valid, stationary, options)
        r, k, j = np.nonzero(flips)
        times = t[r, k] + offset[r, k, j]
        ends = {int(run): float(t[run, -1]) for run in np.nonzero(stationary)[0]}
        expected = _merged_one_by_one(r, times, np.array(["dk", "ik"])[j], np.full(len(r), "crossing"), n_runs, window, ends)
        got = [
            (int(run), float(time), EVENT_SOURCES[s].value, CONTACTS[c].value)
            for run, time, s, c in zip(found.runs, found.t, found.source, found.contact)
        ]
        assert got == [(run, float(time), s, c) for run, time, s, c in expected]
        merges += sum(s == "dk+ik" for _, _, s, _ in got)
        ordered = np.lexsort((times, r))
        close = (np.diff(r[ordered]) == 0) & (np.diff(times[ordered]) <= window)
        chains += int(np.count_nonzero(close[1:] & close[:-1]))  # three zeros or more within windows
    assert merges >= 20 and chains >= 5, (merges, chains)
