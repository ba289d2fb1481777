"""The animation's figure: the static layout drawn once, and the artists redrawn per frame.

The axes, the ground link, the base joints and the path are drawn once (the blitting
background); the moving artists are created ``animated`` and updated in place with
``set_data`` on every frame.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any, cast

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.ticker import MaxNLocator

from scpm.plotting.figures import KIND_COLORS

if TYPE_CHECKING:  # type only: matplotlib imports mplot3d itself for a 3-D projection
    from mpl_toolkits.mplot3d.axes3d import Axes3D

LINK_COLOR = "tab:blue"
GROUND_COLOR = "0.25"
PATH_COLOR = "0.7"
GRID_COLOR = "0.92"
FRAME_COLORS = [LINK_COLOR, GROUND_COLOR, PATH_COLOR, GRID_COLOR, "k", *KIND_COLORS.values()]
"""Every flat colour a frame is drawn in (the GIF palette is built from them)."""


@dataclasses.dataclass(frozen=True)
class FrameArtists:
    """The figure and its artists that change from frame to frame."""

    fig: Any  # a Figure on an Agg canvas: blitting needs its copy_from_bbox and restore_region
    trace_line: Line2D
    event_markers: dict[str, Line2D]  # kind -> markers of the events passed
    links: list[Line2D]  # one per moving polyline
    output_dot: Line2D
    time_text: Text
    event_text: Text

    @property
    def dynamic(self) -> list:
        """The animated artists, in drawing order."""
        return [self.trace_line, *self.event_markers.values(), *self.links, self.output_dot, self.time_text, self.event_text]

    def draw(
        self,
        *,
        links: list[np.ndarray],
        trace: np.ndarray,
        output_point: np.ndarray,
        events: dict[str, np.ndarray],
        color: str,
        highlighted: bool,
        time_label: str,
        caption: str,
    ) -> None:
        """Update the animated artists in place for one frame (:meth:`blit` draws them).

        ``links``: points (P, d) per moving polyline [m]; ``trace``: the output point so
        far (M, d); ``output_point``: (1, d); ``events``: per kind, the points (E, d) of
        the events passed; ``color``: the links' and caption's colour.
        """
        _set_points(self.trace_line, trace)
        for kind, marker in self.event_markers.items():
            _set_points(marker, events[kind])
        for line, points in zip(self.links, links):
            _set_points(line, points)
            line.set_color(color)
            line.set_linewidth(3.0 if highlighted else 2.0)
        _set_points(self.output_dot, output_point)
        self.time_text.set_text(time_label)
        self.event_text.set_text(caption)
        self.event_text.set_color(color)
        self.event_text.set_visible(highlighted)

    def blit(self, background) -> np.ndarray:
        """Restore ``background`` (from ``canvas.copy_from_bbox``), draw the animated
        artists over it and return the canvas's RGBA buffer (H, W, 4)."""
        canvas = self.fig.canvas
        canvas.restore_region(background)
        for artist in self.dynamic:
            self.fig.draw_artist(artist)
        return np.asarray(canvas.buffer_rgba())


def lay_out(
    *,
    dim: int,
    lo: np.ndarray,
    hi: np.ndarray,
    dpi: float,
    path_points: np.ndarray,
    ground: list[np.ndarray],
    base_joints: np.ndarray,
    first_links: list[np.ndarray],
    first_point: np.ndarray,
    kinds: list[str],
    title: str,
) -> FrameArtists:
    """The figure in its box [lo, hi] (shape (d,) each) [m]: path, ground and base joints
    drawn once, the animated artists placed at the first frame, legend and title.

    ``ground``: points (P, d) per fixed polyline; ``first_links``: the moving polylines
    at the first frame; ``first_point``: the output point there, (1, d); ``kinds``: the
    event kinds that get markers, in legend order.
    """
    fig, ax = _figure(dim, lo, hi, dpi)
    _plot(ax, path_points, "--", color=PATH_COLOR, lw=1, label="path x = g(s)")
    for j, points in enumerate(ground):
        _plot(ax, points, "-", color=GROUND_COLOR, lw=2.5, solid_capstyle="round", label="ground" if j == 0 else None)
    if len(base_joints):
        _plot(ax, base_joints, "^", color=GROUND_COLOR, ms=8, mec="k", label="base joint", ls="none")

    animated = {"animated": True}  # left out of the background, drawn per frame
    trace_line = _plot(ax, first_point, "-", color="k", lw=1.2, label="output point trace", **animated)[0]
    empty = np.zeros((0, dim))
    event_markers = {
        kind: _plot(
            ax, empty, "o", color=KIND_COLORS[kind], ms=6, mec="k", mew=0.5, ls="none", label=kind.replace("_", " "), **animated
        )[0]
        for kind in kinds
    }
    links = [_plot(ax, points, "-o", color=LINK_COLOR, lw=2, ms=4, mfc="white", **animated)[0] for points in first_links]
    output_dot = _plot(ax, first_point, "o", color="k", ms=3.5, **animated)[0]
    # Time and event caption sit above the axes, where they never hide the mechanism.
    info_y = ax.get_position().y1 + 0.1 / fig.get_figheight()
    time_text = fig.text(ax.get_position().x0, info_y, "", va="bottom", ha="left", fontsize=10, **animated)
    event_text = fig.text(ax.get_position().x1, info_y, "", va="bottom", ha="right", fontsize=9, fontweight="bold", **animated)
    handles = ax.get_legend_handles_labels()
    handles[0].insert(0, Line2D([], [], color=LINK_COLOR, lw=2, marker="o", ms=4, mfc="white"))
    handles[1].insert(0, "links")
    fig.legend(*handles, loc="lower center", ncol=min(len(handles[1]), 4), fontsize=8, frameon=False)
    fig.suptitle(title, fontsize=10, y=1 - 0.08 / fig.get_figheight(), va="top")
    return FrameArtists(fig, trace_line, event_markers, links, output_dot, time_text, event_text)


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
        ax3d = cast("Axes3D", fig.add_axes((0.04, 0.12, 0.92, 0.78), projection="3d"))
        ax3d.set_xlim(lo[0], hi[0])
        ax3d.set_ylim(lo[1], hi[1])
        ax3d.set_zlim(lo[2], hi[2])
        ax3d.set_box_aspect(tuple(hi - lo))
        for axis in (ax3d.xaxis, ax3d.yaxis, ax3d.zaxis):
            axis.set_major_locator(MaxNLocator(4))  # a short side of the box has room for few labels
        ax3d.set_xlabel("x [m]")
        ax3d.set_ylabel("y [m]")
        ax3d.set_zlabel("z [m]")
        return fig, ax3d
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


__all__ = ["FRAME_COLORS", "FrameArtists", "lay_out"]
