"""Mechanism families: the shared protocol and one module per family."""

from scpm.mechanisms.base import Mechanism
from scpm.mechanisms.five_bar import FiveBar
from scpm.mechanisms.three_rrr import ThreeRRR

MECHANISMS: dict[str, type[Mechanism]] = {cls.kind: cls for cls in (FiveBar, ThreeRRR)}
"""Mechanism classes by their scenario-file ``kind``."""

__all__ = ["MECHANISMS", "FiveBar", "Mechanism", "ThreeRRR"]
