"""Figures (matplotlib is imported only in this package)."""

from scpm.plotting.figures import trajectory_figure

__all__ = ["trajectory_figure"]
