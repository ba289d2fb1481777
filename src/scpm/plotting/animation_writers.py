"""Animation files: the formats, and the writers that take the blitted canvas frame by frame.

GIFs are encoded with Pillow (a matplotlib dependency) straight from the blitted
canvas, not through ``PillowWriter``, whose ``grab_frame`` redraws the whole figure
(``savefig``) on every frame, tick labels and all: that made ``FuncAnimation.save``
about 10x slower here. MP4 files go through matplotlib's ``FFMpegWriter`` (needs
``ffmpeg`` on PATH), fed the same canvas.
"""

from __future__ import annotations

import contextlib
import shutil
from pathlib import Path as FilePath

import matplotlib
import numpy as np
from matplotlib import colors as mcolors
from matplotlib.animation import FFMpegWriter
from PIL import Image

FORMATS = (".gif", ".mp4")
"""File suffixes :func:`scpm.plotting.animation.animate` writes."""


class AnimationError(ValueError):
    """Invalid animation request; the message names the option first."""


def check_output(file: str | FilePath) -> FilePath:
    """Check that ``file`` has a suffix :func:`scpm.plotting.animation.animate` can write
    (and, for MP4, that ffmpeg is there).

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


def palette(colors) -> Image.Image:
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


class GifSink:
    """Frames to a GIF with Pillow, all mapped to one fixed palette (steady colours)."""

    def __init__(self, file: FilePath, fps: float, palette: Image.Image):
        self.file, self.fps, self.palette = file, fps, palette
        self.frames: list[Image.Image] = []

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


class Mp4Sink:
    """Frames to an H.264 MP4 through ffmpeg, read from the figure's canvas."""

    def __init__(self, file: FilePath, fps: float, fig, dpi: float):
        # matplotlib's stub says int; ffmpeg's -r takes the fractional rate plan_frames may give.
        self.writer = _CanvasFFMpegWriter(fps=fps, codec="h264", extra_args=["-pix_fmt", "yuv420p"])  # type: ignore[arg-type]
        self.writer.setup(fig, file, dpi=dpi)

    def add(self, rgba: np.ndarray) -> None:
        self.writer.grab_frame()

    def close(self) -> None:
        self.writer.finish()

    def abort(self) -> None:
        with contextlib.suppress(Exception):  # ends ffmpeg; its error is not the one to report
            self.writer.finish()


def open_sink(file: FilePath, fps: float, fig, dpi: float, colors) -> GifSink | Mp4Sink:
    """The writer for ``file``'s suffix: a GIF with a palette of ``colors``, else an MP4 of ``fig``."""
    if file.suffix.lower() == ".gif":
        return GifSink(file, fps, palette(colors))
    return Mp4Sink(file, fps, fig, dpi)


__all__ = ["FORMATS", "AnimationError", "GifSink", "Mp4Sink", "check_output", "open_sink", "palette"]
