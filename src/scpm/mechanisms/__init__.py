"""Mechanism families: the shared protocol and one module per family."""

from scpm.mechanisms.base import Mechanism
from scpm.mechanisms.five_bar import FiveBar

MECHANISMS: dict[str, type[Mechanism]] = {cls.kind: cls for cls in (FiveBar,)}
"""Mechanism classes by their scenario-file ``kind``."""

__all__ = ["MECHANISMS", "FiveBar", "Mechanism"]
