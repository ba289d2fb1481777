"""Animations of a simulated SC trajectory: the mechanism moving, GIF or MP4.

Each frame shows the mechanism drawn to scale from ``mechanism.link_polylines``, the
trace of the output point so far, markers at the events already passed, the time,
and, on frames within a short time of a singularity event, the event's kind written
on the frame with the mechanism drawn in the kind's colour.

Rendering is blitted: the axes, the ground link, the base joints and the path are
drawn once; each frame restores that background and draws only the moving artists,
updated in place with ``set_data``. GIFs are encoded with Pillow (a matplotlib
dependency) straight from the blitted canvas, not through ``PillowWriter``, whose
``grab_frame`` redraws the whole figure (``savefig``) on every frame, tick labels and
all: that made ``FuncAnimation.save`` about 10x slower here. MP4 files go through
matplotlib's ``FFMpegWriter`` (needs ``ffmpeg`` on PATH), fed the same canvas.
Files are written under a temporary name in the target folder and renamed when
complete.
"""

from __future__ import annotations

import contextlib
import dataclasses
import shutil
import sys
from pathlib import Path as FilePath

import jax  # noqa: E402
import matplotlib
import matplotlib.pyplot as plt
import numpy as np  # noqa: E402
from matplotlib import colors as mcolors  # noqa: E402
from matplotlib.animation import FFMpegWriter  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402
from PIL import Image  # noqa: E402
from tqdm import tqdm  # noqa: E402

from scpm._arrays import device_array
from scpm._files import temporary_sibling
from scpm.mechanisms.base import Mechanism  # noqa: E402
from scpm.paths import Path  # noqa: E402
from scpm.plotting.figures import KIND_COLORS  # noqa: E402
from scpm.sc.integrator import SimulationResult  # noqa: E402

FORMATS = (".gif", ".mp4")
"""File suffixes :func:`animate` writes."""

LINK_COLOR = "tab:blue"
GROUND_COLOR = "0.25"
PATH_COLOR = "0.7"
GRID_COLOR = "0.92"


class AnimationError(ValueError):
    """Invalid animation request; the message names the option first."""


def check_output(file: str | FilePath) -> FilePath:
    """Check that ``file`` has a suffix :func:`animate` can write (and, for MP4, that ffmpeg is there).

    Raises :class:`AnimationError`; called by the CLI before the simulation runs.
    """
    file = FilePath(file)
    suffix = file.suffix.lower()
    if suffix not in FORMATS:
        raise AnimationError(f"--out: unknown animation format {file.suffix or '(no suffix)'!r}; use .gif or .mp4")
    if suffix == ".mp4":
        program = matplotlib.rcParams["animation.ffmpeg_path"]
        if shutil.which(program) is None:
            raise AnimationError(f"--out: MP4 needs ffmpeg on PATH ({program!r} not found); write a .gif instead")
    return file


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


def _palette(colors) -> Image.Image:
    """A 'P' image whose palette holds ``colors`` and their blends with white and black.

    The frames are drawn in a few flat colours on white, antialiased: ramps from each
    colour to white (and a few steps to black, for marker edges) cover nearly every
    pixel, so that a highlight keeps its exact colour in the GIF, which a median cut of
    one frame would not (it has never seen the highlight).
    """
    keys = np.array([mcolors.to_rgb(c) for c in colors])
    ramps = [keys[:, None, :] * (1 - a)[None, :, None] + a[None, :, None] for a in [np.linspace(0.0, 1.0, 16)]]
    ramps += [keys[:, None, :] * (1 - a)[None, :, None] for a in [np.linspace(0.2, 0.8, 4)]]
    grays = np.repeat(np.linspace(0.0, 1.0, 32)[:, None], 3, axis=1)
    table = np.unique(np.round(np.concatenate([r.reshape(-1, 3) for r in ramps] + [grays]) * 255).astype(np.uint8), axis=0)
    if len(table) > 256:
        raise AnimationError(f"internal: {len(table)} palette entries, GIF holds 256")
    image = Image.new("P", (1, 1))
    image.putpalette(table.ravel().tolist() + [0, 0, 0] * (256 - len(table)))
    return image


class _GifSink:
    """Frames to a GIF with Pillow, all mapped to one fixed palette (steady colours)."""

    def __init__(self, file: FilePath, fps: float, palette: Image.Image):
        self.file, self.fps, self.frames, self.palette = file, fps, [], palette

    def add(self, rgba: np.ndarray) -> None:
        image = Image.frombuffer("RGBA", (rgba.shape[1], rgba.shape[0]), rgba, "raw", "RGBA", 0, 1).convert("RGB")
        self.frames.append(image.quantize(palette=self.palette, dither=Image.Dither.NONE))

    def close(self) -> None:
        duration = max(round(1000.0 / self.fps), 10)  # [ms]; GIF counts in 10 ms
        self.frames[0].save(self.file, format="GIF", save_all=True, append_images=self.frames[1:], duration=duration, loop=0)

    def abort(self) -> None:
        self.frames.clear()


class _CanvasFFMpegWriter(FFMpegWriter):
    """FFMpegWriter fed with the blitted canvas instead of a full redraw per frame."""

    def grab_frame(self, **savefig_kwargs):
        self._proc.stdin.write(self.fig.canvas.buffer_rgba())


class _Mp4Sink:
    def __init__(self, file: FilePath, fps: float, fig, dpi: float):
        self.writer = _CanvasFFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])
        self.writer.setup(fig, file, dpi=dpi)

    def add(self, rgba: np.ndarray) -> None:
        self.writer.grab_frame()

    def close(self) -> None:
        self.writer.finish()

    def abort(self) -> None:
        with contextlib.suppress(Exception):  # ends ffmpeg; its error is not the one to report
            self.writer.finish()


def _event_caption(event) -> str:
    """One line: kind, instant and (for an analysed DK event) the torque verdict."""
    verdict = (event.dynamics or {}).get("torque_verdict", "")
    text = f"{event.kind.value.replace('_', ' ')} at t = {event.t:.3f} s"
    return text + (f", {verdict.replace('_', ' ')}" if verdict else "")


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
    t = result.t
    x = _interpolate(t, np.asarray(result["x"], dtype=float), plan.times)
    theta = _interpolate(t, np.asarray(result["theta_a"], dtype=float), plan.times)
    frames = [[np.asarray(p, dtype=float) for p in mechanism.link_polylines(x[k], theta[k])] for k in range(len(plan.times))]
    dim = frames[0][0].shape[1]
    if dim not in (2, 3):
        raise AnimationError(f"mechanism: link_polylines gives {dim}-D points; only 2-D and 3-D can be drawn")
    trace = _output_points(mechanism, np.asarray(result["x"], dtype=float))[:, :dim]
    trace_at = _interpolate(t, trace, plan.times)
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
    all_points = np.concatenate([p.reshape(-1, dim) for p in stacked] + [trace, path_points])
    lo, hi = _limits(all_points)
    tol = 1e-9 * float(np.max(hi - lo))
    fixed = [np.ptp(p, axis=0).max(axis=-1) <= tol for p in stacked]  # (points,) per polyline
    ground = [j for j, f in enumerate(fixed) if f.all()]
    moving = [j for j, f in enumerate(fixed) if not f.all()]
    base_joints = np.unique(np.round(np.concatenate([frames[0][j][f] for j, f in enumerate(fixed)]), 12), axis=0)

    fig, ax = _figure(dim, lo, hi, dpi)
    _plot(ax, path_points, "--", color=PATH_COLOR, lw=1, label="path x = g(s)")
    for j in ground:
        _plot(
            ax, frames[0][j], "-", color=GROUND_COLOR, lw=2.5, solid_capstyle="round", label="ground" if j == ground[0] else None
        )
    if len(base_joints):
        _plot(ax, base_joints, "^", color=GROUND_COLOR, ms=8, mec="k", label="base joint", ls="none")

    animated = {"animated": True}  # left out of the background, drawn per frame
    trace_line = _plot(ax, trace_at[:1], "-", color="k", lw=1.2, label="output point trace", **animated)[0]
    kinds = list(dict.fromkeys(e.kind.value for e in result.events))
    event_markers = {
        kind: _plot(
            ax,
            np.zeros((0, dim)),
            "o",
            color=KIND_COLORS[kind],
            ms=6,
            mec="k",
            mew=0.5,
            ls="none",
            label=kind.replace("_", " "),
            **animated,
        )[0]
        for kind in kinds
    }
    links = [_plot(ax, frames[0][j], "-o", color=LINK_COLOR, lw=2, ms=4, mfc="white", **animated)[0] for j in moving]
    output_dot = _plot(ax, trace_at[:1], "o", color="k", ms=3.5, **animated)[0]
    # Time and event caption sit above the axes, where they never hide the mechanism.
    info_y = ax.get_position().y1 + 0.1 / fig.get_figheight()
    time_text = fig.text(ax.get_position().x0, info_y, "", va="bottom", ha="left", fontsize=10, **animated)
    event_text = fig.text(ax.get_position().x1, info_y, "", va="bottom", ha="right", fontsize=9, fontweight="bold", **animated)
    handles = ax.get_legend_handles_labels()
    handles[0].insert(0, Line2D([], [], color=LINK_COLOR, lw=2, marker="o", ms=4, mfc="white"))
    handles[1].insert(0, "links")
    fig.legend(*handles, loc="lower center", ncol=min(len(handles[1]), 4), fontsize=8, frameon=False)
    fig.suptitle(
        f"{title or 'SC trajectory'}  (played at {speed:g}x real time)", fontsize=10, y=1 - 0.08 / fig.get_figheight(), va="top"
    )
    dynamic = [trace_line, *event_markers.values(), *links, output_dot, time_text, event_text]

    if result.events:
        event_points = _output_points(mechanism, np.array([e.x for e in result.events], dtype=float))[:, :dim]
    else:
        event_points = np.zeros((0, dim))
    event_kinds = np.array([e.kind.value for e in result.events])
    order = np.argsort([e.t for e in result.events], kind="stable")

    file.parent.mkdir(parents=True, exist_ok=True)
    # Same folder (so the rename is atomic), same suffix (ffmpeg picks the format from
    # it); the writer creates the file, with the usual permissions.
    tmp = temporary_sibling(file)
    sink = None
    try:
        colors = [LINK_COLOR, GROUND_COLOR, PATH_COLOR, GRID_COLOR, "k", *KIND_COLORS.values()]
        sink = _GifSink(tmp, plan.fps, _palette(colors)) if file.suffix.lower() == ".gif" else _Mp4Sink(tmp, plan.fps, fig, dpi)
        fig.canvas.draw()
        background = fig.canvas.copy_from_bbox(fig.bbox)
        sample_index = np.searchsorted(t, plan.times, side="right")
        bar = tqdm(
            total=len(plan.times), desc=f"rendering {file.name}", unit="frame", file=sys.stderr, disable=not progress, leave=True
        )
        with bar:
            for k in range(len(plan.times)):
                past = order[: plan.events_passed[k]]
                so_far = np.concatenate([trace[: sample_index[k]], trace_at[k : k + 1]])
                _set_points(trace_line, so_far)
                for kind, marker in event_markers.items():
                    _set_points(marker, event_points[past][event_kinds[past] == kind])
                current = plan.current_event[k]
                color = KIND_COLORS[result.events[current].kind.value] if current >= 0 else LINK_COLOR
                for line, j in zip(links, moving):
                    _set_points(line, frames[k][j])
                    line.set_color(color)
                    line.set_linewidth(3.0 if current >= 0 else 2.0)
                _set_points(output_dot, trace_at[k : k + 1])
                time_text.set_text(f"t = {plan.times[k]:.2f} s")
                event_text.set_text(_event_caption(result.events[current]) if current >= 0 else "")
                event_text.set_color(color)
                event_text.set_visible(current >= 0)
                fig.canvas.restore_region(background)
                for artist in dynamic:
                    fig.draw_artist(artist)
                sink.add(np.asarray(fig.canvas.buffer_rgba()))
                bar.update()
            sink.close()
        tmp.replace(file)
    except BaseException:
        if sink is not None:
            sink.abort()
        tmp.unlink(missing_ok=True)
        raise
    finally:
        plt.close(fig)
    return file


def _plot(ax, points: np.ndarray, *args, **kwargs) -> list:
    """``ax.plot`` of points (P, 2) or (P, 3) [m], in the axes' own dimension."""
    return ax.plot(*points.T, *args, **kwargs)


def _set_points(line, points: np.ndarray) -> None:
    if points.shape[1] == 3:
        line.set_data_3d(points[:, 0], points[:, 1], points[:, 2])
    else:
        line.set_data(points[:, 0], points[:, 1])


def _figure(dim: int, lo: np.ndarray, hi: np.ndarray, dpi: float):
    """Figure and axes with fixed limits, equal aspect and labelled axes [m]."""
    width = 6.4  # [in]
    if dim == 3:
        fig = plt.figure(figsize=(width, 6.0), dpi=dpi)
        ax = fig.add_axes((0.04, 0.12, 0.92, 0.78), projection="3d")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(hi - lo))
        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(4))  # a short side of the box has room for few labels
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        return fig, ax
    left, right, bottom, top = 0.8, 0.25, 0.95, 0.7  # [in] margins around the axes
    box_w = width - left - right
    span = hi - lo
    box_h = float(np.clip(box_w * span[1] / span[0], 2.2, 5.5))
    # Widen the smaller range so that the box is filled at equal aspect.
    scale = max(span[0] / box_w, span[1] / box_h)
    centre = 0.5 * (lo + hi)
    half = 0.5 * scale * np.array([box_w, box_h])
    height = box_h + bottom + top
    # Even pixel sizes: h264 needs them, and GIF frames keep the size asked for.
    fig = plt.figure(figsize=(2 * round(width * dpi / 2) / dpi, 2 * round(height * dpi / 2) / dpi), dpi=dpi)
    ax = fig.add_axes((left / width, bottom / height, box_w / width, box_h / height))
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, color=GRID_COLOR, lw=0.6)
    return fig, ax
