"""Mechanism families: the shared protocol and one module per family, every one built from legs."""

from scpm.mechanisms.base import Mechanism
from scpm.mechanisms.delta import Delta
from scpm.mechanisms.five_bar import FiveBar
from scpm.mechanisms.gough_stewart import GoughStewart
from scpm.mechanisms.hexa import Hexa
from scpm.mechanisms.linear_delta import LinearDelta
from scpm.mechanisms.three_prr import ThreePRR
from scpm.mechanisms.three_rpr import ThreeRPR
from scpm.mechanisms.three_rrr import ThreeRRR

MECHANISMS: dict[str, type[Mechanism]] = {
    cls.kind: cls for cls in (FiveBar, ThreeRRR, Delta, Hexa, ThreeRPR, GoughStewart, ThreePRR, LinearDelta)
}
"""Mechanism classes by their scenario-file ``kind``."""

__all__ = [
    "MECHANISMS",
    "Delta",
    "FiveBar",
    "GoughStewart",
    "Hexa",
    "LinearDelta",
    "Mechanism",
    "ThreePRR",
    "ThreeRPR",
    "ThreeRRR",
]
