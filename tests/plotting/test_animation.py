"""``scpm animate`` and :func:`scpm.plotting.animation.animate`: frames, highlight, errors."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import sys
import tomllib

import jax.numpy as jnp
import numpy as np
import pytest
from PIL import Image

from scpm.io.scenario import parse_scenario
from scpm.pipeline import run_scenario
from scpm.plotting import animation_writers
from scpm.plotting.animation import AnimationError, animate, check_output, plan_frames

SCENARIO = """
[mechanism]
kind = "five_bar"
a = [1.0, 1.0]
l = [1.0, 1.0]
m = [1.0, 1.0]
[path]
kind = "line"
point = [0.0, 1.0]
direction = [1.0, 0.0]
[start]
s = -0.7
working_mode = [1, -1]
[motion]
b = 1.0
duration = 2.5
step = 0.01
"""

TAB_RED = np.array([214, 39, 40])  # KIND_COLORS["dual_self_motion"]


@pytest.fixture(scope="module")
def run():
    """The demo's five-bar over 2.5 s: trivial self-motions, a masked DK event, a dual self-motion at 2.078 s."""
    scenario = parse_scenario(tomllib.loads(SCENARIO))
    return scenario, run_scenario(scenario)


def frames_of(file) -> list[np.ndarray]:
    out = []
    with Image.open(file) as image:
        for k in range(image.n_frames):
            image.seek(k)
            out.append(np.asarray(image.convert("RGB"), dtype=int))
    return out


def red_pixels(frame: np.ndarray) -> int:
    return int(np.sum(np.all(np.abs(frame - TAB_RED) <= 30, axis=-1)))


def test_gif_has_requested_frames_and_size_and_moves(run, tmp_path):
    scenario, result = run
    file = animate(result, scenario.mechanism, scenario.path, tmp_path / "five_bar.gif", max_frames=6, dpi=40, progress=False)
    assert file == tmp_path / "five_bar.gif"
    frames = frames_of(file)
    assert len(frames) == 6
    with Image.open(file) as image:
        width, height = image.size
        # 6 frames over 2.5 s of motion at 1x real time: 0.5 s per frame
        assert image.info["duration"] == 500
    assert width == 2 * round(6.4 * 40 / 2) and height % 2 == 0 and height > 100
    assert all(f.shape == (height, width, 3) for f in frames)
    # the mechanism moves: consecutive frames differ in many pixels
    for a, b in zip(frames, frames[1:]):
        assert np.sum(np.any(a != b, axis=-1)) > 50
    assert not [p for p in tmp_path.iterdir() if p.name != "five_bar.gif"], "temporary file left behind"
    # twice the dpi, twice the pixels per side
    big = animate(result, scenario.mechanism, scenario.path, tmp_path / "big.gif", max_frames=2, dpi=80, progress=False)
    with Image.open(big) as image:
        assert image.size == (2 * width, pytest.approx(2 * height, abs=2))


def test_plan_frames_subsamples_and_finds_the_current_event(run):
    _, result = run
    event_t = np.array([e.t for e in result.events])
    plan = plan_frames(result, fps=25, speed=1.0, max_frames=1000, highlight=0.1)
    assert len(plan.times) == 63  # 2.5 s at 25 frames/s, both ends
    assert plan.fps == pytest.approx(25.0)
    half = plan_frames(result, fps=25, speed=2.0, max_frames=1000)
    assert len(half.times) == 32 and half.fps == pytest.approx(25.0)  # played in 1.25 s
    capped = plan_frames(result, fps=25, speed=1.0, max_frames=11)
    assert len(capped.times) == 11
    assert capped.fps == pytest.approx(10 / 2.5)  # still 1x real time
    np.testing.assert_allclose(capped.times, np.linspace(0.0, 2.5, 11))
    for p in (plan, capped):
        gap = np.abs(p.times[:, None] - event_t[None, :])
        for k, current in enumerate(p.current_event):
            if current >= 0:
                assert gap[k, current] <= p.window and gap[k, current] == gap[k].min()
            else:
                assert gap[k].min() > p.window
        # every event is highlighted on at least its nearest frame
        assert set(p.current_event[np.argmin(gap, axis=0)]) == set(range(len(event_t)))
        np.testing.assert_array_equal(p.events_passed, np.sum(event_t[None, :] <= p.times[:, None], axis=1))
    assert plan.window == pytest.approx(0.1)
    assert np.mean(plan.current_event >= 0) < 0.6  # a highlight, not the whole run
    with pytest.raises(AnimationError, match="fps"):
        plan_frames(result, fps=0.0)
    with pytest.raises(AnimationError, match="--frames"):
        plan_frames(result, max_frames=0)


def test_frame_at_an_event_shows_the_highlight(run, tmp_path):
    scenario, result = run
    kinds = [e.kind.value for e in result.events]
    dual = kinds.index("dual_self_motion")
    # 10 frames/s: frame 21 (t = 2.1 s) is 0.022 s after the dual self-motion, frame 15
    # (t = 1.5 s) is 0.29 s from any event.
    plan = plan_frames(result, fps=10, speed=1.0, max_frames=26, highlight=0.1)
    assert plan.current_event[21] == dual and plan.current_event[15] == -1
    assert plan.events_passed[15] < dual + 1 <= plan.events_passed[21]
    file = animate(result, scenario.mechanism, scenario.path, tmp_path / "a.gif", fps=10, max_frames=26, dpi=50, progress=False)
    frames = frames_of(file)
    assert len(frames) == 26
    # the mechanism in the dual self-motion's colour (and its caption) against none before
    assert red_pixels(frames[21]) > 300
    assert red_pixels(frames[15]) < 10
    # markers of past events stay on the trace: the last frame has the dual one, in red
    assert 10 < red_pixels(frames[-1]) < red_pixels(frames[21])


def test_one_frame_and_no_events(run, tmp_path):
    scenario, result = run
    quiet = dataclasses.replace(result, events=[])
    assert plan_frames(quiet, max_frames=50).current_event.tolist() == [-1] * 50
    file = animate(quiet, scenario.mechanism, scenario.path, tmp_path / "one.gif", max_frames=1, dpi=30, progress=False)
    with Image.open(file) as image:
        assert getattr(image, "n_frames", 1) == 1
    assert red_pixels(frames_of(file)[0]) == 0


class Lifted:
    """A spatial stand-in: the planar five-bar lifted onto the surface z = 0.4 x y."""

    def __init__(self, planar):
        self.planar = planar
        self.n = planar.n

    @staticmethod
    def lift(points):
        points = np.asarray(points, dtype=float)
        return np.column_stack([points, 0.4 * points[:, 0] * points[:, 1]])

    def link_polylines(self, x, theta_a):
        return [self.lift(p) for p in self.planar.link_polylines(x, theta_a)]

    def output_frame(self, x):
        return jnp.stack([x[0], x[1], 0.4 * x[0] * x[1]]), jnp.eye(3)


def test_three_dimensional_polylines_draw_in_a_3d_box(run, tmp_path):
    scenario, result = run
    file = animate(
        result, Lifted(scenario.mechanism), scenario.path, tmp_path / "spatial.gif", max_frames=4, dpi=40, progress=False
    )
    frames = frames_of(file)
    assert len(frames) == 4
    assert frames[0].shape[1] == 2 * round(6.4 * 40 / 2)
    assert np.sum(np.any(frames[0] != frames[2], axis=-1)) > 50


def test_bad_output_names_are_refused_before_anything_runs(tmp_path, monkeypatch):
    with pytest.raises(AnimationError, match="--out: unknown animation format '.png'"):
        check_output(tmp_path / "a.png")
    with pytest.raises(AnimationError, match="no suffix"):
        check_output(tmp_path / "a")
    monkeypatch.setattr(shutil, "which", lambda name: None)
    with pytest.raises(AnimationError, match="--out: MP4 needs ffmpeg"):
        check_output(tmp_path / "a.mp4")
    from scpm.cli import build_parser
    from scpm.commands import animate as command

    for out in ("a.mp4", "a.webm"):
        args = build_parser().parse_args(["animate", str(tmp_path / "missing.toml"), "--out", str(tmp_path / out)])
        assert command.run(args) == 2
    assert list(tmp_path.iterdir()) == []


def test_failed_render_leaves_no_file(run, tmp_path, monkeypatch):
    scenario, result = run

    def broken(self):
        raise RuntimeError("disk full")

    monkeypatch.setattr(animation_writers.GifSink, "close", broken)
    with pytest.raises(RuntimeError, match="disk full"):
        animate(result, scenario.mechanism, scenario.path, tmp_path / "a.gif", max_frames=3, dpi=30, progress=False)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.skipif(shutil.which("ffmpeg") is None, reason="ffmpeg not on PATH")
def test_mp4_with_ffmpeg(run, tmp_path):
    scenario, result = run
    file = animate(result, scenario.mechanism, scenario.path, tmp_path / "a.mp4", max_frames=5, dpi=40, progress=False)
    assert file.stat().st_size > 1000
    assert file.read_bytes()[4:8] == b"ftyp"
    assert [p.name for p in tmp_path.iterdir()] == ["a.mp4"]


def scpm_cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "scpm", *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300)


def test_cli_writes_gif_with_progress_on_stderr(tmp_path):
    scenario = tmp_path / "five_bar.toml"
    scenario.write_text(SCENARIO)
    out = tmp_path / "anim" / "five_bar.gif"
    proc = scpm_cli("animate", scenario, "--out", out, "--frames", "5", "--dpi", "30", "--speed", "2", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "5/5" in proc.stderr and "frame" in proc.stderr  # tqdm's bar
    assert f"wrote {out}" in proc.stdout
    with Image.open(out) as image:
        assert image.n_frames == 5
        assert image.info["duration"] == 310  # 2.5 s at 2x real time in 4 intervals: 312.5 ms, GIF keeps 10 ms
    assert [p.name for p in out.parent.iterdir()] == ["five_bar.gif"]


def test_bad_scenario_and_bad_options_write_nothing(tmp_path, capsys):
    # In-process (no second JAX start-up): scpm.cli.main turns ScenarioError into the
    # one-line message and exit code 2 for every subcommand (tests/test_cli.py).
    from scpm.cli import build_parser
    from scpm.commands import animate as command
    from scpm.pipeline import ScenarioError

    scenario = tmp_path / "bad.toml"
    scenario.write_text(SCENARIO.replace("l = [1.0, 1.0]", "l = [1.0, -1.0]"))
    args = build_parser().parse_args(["animate", str(scenario), "--out", str(tmp_path / "bad.gif")])
    with pytest.raises(ScenarioError, match=r"^mechanism.l: lengths must be positive, got \[1.0, -1.0\]$"):
        command.run(args)
    for option in (["--fps", "0"], ["--frames", "2.5"], ["--dpi", "-1"], ["--speed", "x"]):
        with pytest.raises(SystemExit) as stop:
            build_parser().parse_args(["animate", str(scenario), "--out", str(tmp_path / "bad.gif"), *option])
        assert stop.value.code == 2
        assert f"argument {option[0]}:" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]
