"""Mechanism families: the shared protocol and one module per family."""

from scpm.mechanisms.base import Mechanism
from scpm.mechanisms.five_bar import FiveBar

__all__ = ["FiveBar", "Mechanism"]
