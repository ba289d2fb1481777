"""Output-link paths x = g(s) (paper section 2.1): the path protocol and generic curves
(``base``), and pose paths on SE(3) for spatial outputs (``pose``)."""

from scpm.paths.base import CustomPath, LinePath, Path
from scpm.paths.pose import PoseLinePath

PATHS: dict[str, type] = {"line": LinePath, PoseLinePath.kind: PoseLinePath}
"""Path classes by their scenario-file ``kind``; each has ``create(**parameters)``."""

__all__ = ["PATHS", "CustomPath", "LinePath", "Path", "PoseLinePath"]
