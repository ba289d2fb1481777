"""Animations of a simulated SC trajectory: the mechanism moving, GIF or MP4.

Each frame shows the mechanism drawn to scale from ``mechanism.link_polylines``, the
trace of the output point so far, markers at the events already passed, the time,
and, on frames within a short time of a singularity event, the event's kind written
on the frame with the mechanism drawn in the kind's colour.

:func:`animate` goes in four steps: the frame plan (:func:`plan_frames`), the scene
(what is drawn where, from the whole run), the layout
(:func:`scpm.plotting.animation_artists.lay_out`) and the render loop, which writes
the frames through the writer for the file's suffix
(:mod:`scpm.plotting.animation_writers`). Rendering is blitted: the static parts are
drawn once; each frame restores that background and draws only the moving artists.
Files are written under a temporary name in the target folder and renamed when
complete.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path as FilePath

import jax
import matplotlib.pyplot as plt
import numpy as np
from tqdm import tqdm

from scpm._arrays import device_array
from scpm._files import temporary_sibling
from scpm.mechanisms.base import Mechanism
from scpm.paths import Path
from scpm.plotting.animation_artists import FRAME_COLORS, LINK_COLOR, FrameArtists, lay_out
from scpm.plotting.animation_writers import FORMATS, AnimationError, check_output, open_sink
from scpm.plotting.figures import KIND_COLORS
from scpm.sc.integrator import SimulationResult


@dataclasses.dataclass(frozen=True)
class FramePlan:
    """What each frame of an animation shows.

    Attributes
    ----------
    times : ndarray, shape (F,)
        Simulation time of each frame [s].
    fps : float
        Playback rate [frames/s]; the animation plays the run at ``speed`` x real time.
    current_event : ndarray of int, shape (F,)
        Index into ``result.events`` of the event highlighted on each frame, -1 for none:
        the nearest event within ``window`` of the frame time.
    events_passed : ndarray of int, shape (F,)
        Number of events at or before each frame time (their markers stay on the trace).
    window : float
        Highlight half-width [s of simulation time].
    """

    times: np.ndarray
    fps: float
    current_event: np.ndarray
    events_passed: np.ndarray
    window: float


def plan_frames(
    result: SimulationResult,
    *,
    fps: float = 25.0,
    speed: float = 1.0,
    max_frames: int = 300,
    highlight: float = 0.1,
) -> FramePlan:
    """Frame times and the event shown on each frame.

    Parameters
    ----------
    result : SimulationResult
    fps : float
        Requested playback rate [frames/s].
    speed : float
        Playback speed relative to real time (2: the run plays in half its duration).
    max_frames : int
        Upper bound on the number of frames. When the run at ``fps`` would need more,
        the trajectory is subsampled and the playback rate lowered, so the animation
        still plays at ``speed`` x real time.
    highlight : float
        How long [s of playback] an event stays highlighted around its instant; never
        less than half a frame interval, so that every event is highlighted on at least
        the frame nearest to it.

    Returns
    -------
    FramePlan
    """
    if not fps > 0 or not speed > 0 or not highlight >= 0:
        raise AnimationError(f"fps, speed: must be positive, got fps={fps}, speed={speed}")
    if int(max_frames) < 1:
        raise AnimationError(f"--frames: at least one frame, got {max_frames}")
    t0, t1 = float(result.t[0]), float(result.t[-1])
    playback = (t1 - t0) / speed  # [s]
    natural = int(np.floor(playback * fps + 1e-9)) + 1
    count = min(int(max_frames), natural)
    if count == natural:
        times = t0 + np.arange(count) * (speed / fps)  # the last frame within one interval of t1
    elif count > 1:
        times = np.linspace(t0, t1, count)
        fps = (count - 1) / playback
    else:
        times = np.array([t0])
    spacing = (t1 - t0) / max(count - 1, 1)  # [s of simulation]
    window = max(highlight * speed, 0.5 * spacing * (1 + 1e-9))
    event_t = np.array([e.t for e in result.events], dtype=float)
    current = np.full(count, -1, dtype=int)
    if event_t.size:
        gap = np.abs(times[:, None] - event_t[None, :])
        nearest = np.argmin(gap, axis=1)
        current = np.where(gap[np.arange(count), nearest] <= window, nearest, -1)
    passed = np.searchsorted(np.sort(event_t), times, side="right")
    return FramePlan(times=times, fps=float(fps), current_event=current, events_passed=passed, window=window)


def animate(
    result: SimulationResult,
    mechanism: Mechanism,
    path: Path,
    file: str | FilePath,
    *,
    fps: float = 25.0,
    speed: float = 1.0,
    max_frames: int = 300,
    dpi: float = 80.0,
    highlight: float = 0.1,
    title: str = "",
    progress: bool = True,
) -> FilePath:
    """Write an animation of ``result`` to ``file`` (``.gif`` or ``.mp4``) and return its path.

    Parameters
    ----------
    result : SimulationResult
        The simulated trajectory (time-major arrays ``x`` (N, n), ``theta_a`` (N, n),
        ``s`` (N,)) and its events.
    mechanism : Mechanism
        The simulated mechanism; drawn from ``link_polylines(x, theta_a)``, a list of
        (points, d) arrays [m] with d = 2 (planar, drawn in the x-y plane) or d = 3
        (spatial, drawn in a 3-D box with equal aspect).
    path : Path
        The output path x = g(s), drawn (dashed) over the range of s covered.
    file : str or pathlib.Path
        Target; the suffix picks the format. Its folder is created if missing.
    fps : float
        Playback rate [frames/s] (lowered when ``max_frames`` caps the frame count).
    speed : float
        Playback speed relative to real time (dimensionless).
    max_frames : int
        Most frames to render; the trajectory is subsampled evenly in time.
    dpi : float
        Pixels per inch; the frame is about 6.4 in wide.
    highlight : float
        How long an event stays highlighted [s of playback], see :func:`plan_frames`.
    title : str
        Figure title.
    progress : bool
        Show a tqdm progress bar on stderr while frames render.

    Returns
    -------
    pathlib.Path
        ``file``. On any error nothing is left at ``file`` or beside it.
    """
    file = check_output(file)
    if not dpi > 0:
        raise AnimationError(f"--dpi: must be positive, got {dpi}")
    plan = plan_frames(result, fps=fps, speed=speed, max_frames=max_frames, highlight=highlight)
    scene = _scene(result, mechanism, path, plan.times)
    artists = lay_out(
        dim=scene.dim,
        lo=scene.lo,
        hi=scene.hi,
        dpi=dpi,
        path_points=scene.path_points,
        ground=[scene.frames[0][j] for j in scene.ground],
        base_joints=scene.base_joints,
        first_links=[scene.frames[0][j] for j in scene.moving],
        first_point=scene.trace_at[:1],
        kinds=list(dict.fromkeys(e.kind.value for e in result.events)),
        title=f"{title or 'SC trajectory'}  (played at {speed:g}x real time)",
    )
    try:
        _save(file, artists, scene, plan, result.events, dpi=dpi, progress=progress)
    finally:
        plt.close(artists.fig)
    return file


def _save(file: FilePath, artists: FrameArtists, scene: _Scene, plan: FramePlan, events, *, dpi: float, progress: bool):
    """Render every frame into the writer for ``file``'s suffix, under a temporary name
    renamed to ``file`` when complete; on any error nothing is left behind."""
    file.parent.mkdir(parents=True, exist_ok=True)
    # Same folder (so the rename is atomic), same suffix (ffmpeg picks the format from
    # it); the writer creates the file, with the usual permissions.
    tmp = temporary_sibling(file)
    sink = None
    try:
        sink = open_sink(tmp, plan.fps, artists.fig, dpi, FRAME_COLORS)
        artists.fig.canvas.draw()
        background = artists.fig.canvas.copy_from_bbox(artists.fig.bbox)
        bar = tqdm(
            total=len(plan.times), desc=f"rendering {file.name}", unit="frame", file=sys.stderr, disable=not progress, leave=True
        )
        with bar:
            for k in range(len(plan.times)):
                _draw_frame(artists, scene, plan, events, k)
                sink.add(artists.blit(background))
                bar.update()
            sink.close()
        tmp.replace(file)
    except BaseException:
        if sink is not None:
            sink.abort()
        tmp.unlink(missing_ok=True)
        raise


def _draw_frame(artists: FrameArtists, scene: _Scene, plan: FramePlan, events, k: int) -> None:
    """Set the animated artists to frame ``k``: the mechanism, the trace so far, the
    events passed, the time, and the highlight of the current event."""
    past = scene.event_order[: plan.events_passed[k]]
    current = plan.current_event[k]
    color = KIND_COLORS[events[current].kind.value] if current >= 0 else LINK_COLOR
    artists.draw(
        links=[scene.frames[k][j] for j in scene.moving],
        trace=np.concatenate([scene.trace[: scene.sample_index[k]], scene.trace_at[k : k + 1]]),
        output_point=scene.trace_at[k : k + 1],
        events={kind: scene.event_points[past][scene.event_kinds[past] == kind] for kind in artists.event_markers},
        color=color,
        highlighted=current >= 0,
        time_label=f"t = {plan.times[k]:.2f} s",
        caption=_event_caption(events[current]) if current >= 0 else "",
    )


@dataclasses.dataclass(frozen=True)
class _Scene:
    """What an animation draws, in drawing coordinates (d = 2 or 3) [m].

    Attributes
    ----------
    frames : list
        Per frame, the mechanism's polylines, (points, d) each.
    trace : ndarray, shape (N, d)
        The output point at every sample of the run.
    trace_at : ndarray, shape (F, d)
        The output point at every frame time.
    sample_index : ndarray of int, shape (F,)
        Samples at or before each frame time (the trace drawn so far).
    path_points : ndarray, shape (200, d)
        The path over the range of s covered.
    lo, hi : ndarray, shape (d,)
        The box drawn.
    ground, moving : list of int
        Polylines that never move (drawn once) and the others.
    base_joints : ndarray, shape (J, d)
        Points that never move.
    event_points : ndarray, shape (E, d)
        The output point at each event.
    event_kinds : ndarray of str, shape (E,)
    event_order : ndarray of int, shape (E,)
        Events in time order.
    """

    frames: list
    trace: np.ndarray
    trace_at: np.ndarray
    sample_index: np.ndarray
    path_points: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    ground: list
    moving: list
    base_joints: np.ndarray
    event_points: np.ndarray
    event_kinds: np.ndarray
    event_order: np.ndarray

    @property
    def dim(self) -> int:
        return self.trace.shape[1]


def _scene(result: SimulationResult, mechanism: Mechanism, path: Path, times: np.ndarray) -> _Scene:
    """The mechanism at the frame ``times`` (F,), the trace, the path, the box and the ground."""
    t = result.t
    x = _interpolate(t, np.asarray(result["x"], dtype=float), times)
    theta = _interpolate(t, np.asarray(result["theta_a"], dtype=float), times)
    frames = [[np.asarray(p, dtype=float) for p in mechanism.link_polylines(x[k], theta[k])] for k in range(len(times))]
    dim = frames[0][0].shape[1]
    if dim not in (2, 3):
        raise AnimationError(f"mechanism: link_polylines gives {dim}-D points; only 2-D and 3-D can be drawn")
    trace = _output_points(mechanism, np.asarray(result["x"], dtype=float))[:, :dim]
    s = np.asarray(result["s"], dtype=float)
    s_grid = np.linspace(s.min(), s.max(), 200)
    path_points = _output_points(mechanism, np.asarray(jax.vmap(path.point)(device_array(s_grid))))[:, :dim]

    # Limits and ground from the whole run (at most ~2000 samples, evenly spread), not
    # only from the frames: the box is the same whatever the frame count. A point that
    # never moves belongs to the ground: its polyline is drawn once, and its joints are
    # marked as base joints.
    rows = np.unique(np.linspace(0, len(t) - 1, min(len(t), 2000)).astype(int))
    probe = [[np.asarray(p, dtype=float) for p in mechanism.link_polylines(result["x"][k], result["theta_a"][k])] for k in rows]
    stacked = [np.stack([f[j] for f in frames + probe]) for j in range(len(frames[0]))]
    lo, hi = _limits(np.concatenate([p.reshape(-1, dim) for p in stacked] + [trace, path_points]))
    tol = 1e-9 * float(np.max(hi - lo))
    fixed = [np.ptp(p, axis=0).max(axis=-1) <= tol for p in stacked]  # (points,) per polyline

    events = result.events
    if events:
        event_points = _output_points(mechanism, np.array([e.x for e in events], dtype=float))[:, :dim]
    else:
        event_points = np.zeros((0, dim))
    return _Scene(
        frames=frames,
        trace=trace,
        trace_at=_interpolate(t, trace, times),
        sample_index=np.searchsorted(t, times, side="right"),
        path_points=path_points,
        lo=lo,
        hi=hi,
        ground=[j for j, f in enumerate(fixed) if f.all()],
        moving=[j for j, f in enumerate(fixed) if not f.all()],
        base_joints=np.unique(np.round(np.concatenate([frames[0][j][f] for j, f in enumerate(fixed)]), 12), axis=0),
        event_points=event_points,
        event_kinds=np.array([e.kind.value for e in events]),
        event_order=np.argsort([e.t for e in events], kind="stable"),
    )


def _interpolate(t: np.ndarray, values: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Linear interpolation of time-major ``values`` (N, m) at ``times`` (F,) -> (F, m)."""
    return np.stack([np.interp(times, t, column) for column in values.T], axis=-1)


def _output_points(mechanism: Mechanism, x: np.ndarray) -> np.ndarray:
    """Origin of the output frame at every row of x (N, n) -> (N, d) [m]."""
    origin = jax.vmap(lambda row: mechanism.output_frame(row)[0])(device_array(x))
    return np.asarray(origin, dtype=float)


def _limits(points: np.ndarray, pad: float = 0.08) -> tuple[np.ndarray, np.ndarray]:
    """Box (lo, hi), shape (d,) each, around all ``points`` (P, d), padded, never degenerate."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = max(float(np.max(hi - lo)), 1e-3)
    centre = 0.5 * (lo + hi)
    half = 0.5 * np.maximum(hi - lo, 0.25 * span) + pad * span
    return centre - half, centre + half


def _event_caption(event) -> str:
    """One line: kind, instant and (for an analysed DK event) the torque verdict."""
    verdict = event.dynamics.verdict.value if event.dynamics is not None else ""
    text = f"{event.kind.value.replace('_', ' ')} at t = {event.t:.3f} s"
    return text + (f", {verdict.replace('_', ' ')}" if verdict else "")


__all__ = ["FORMATS", "AnimationError", "FramePlan", "animate", "check_output", "plan_frames"]
