"""Importing scpm's plotting leaves the user's matplotlib backend as it was."""

from __future__ import annotations

import os
import subprocess
import sys


def test_importing_plotting_keeps_the_users_backend():
    code = (
        "import matplotlib; matplotlib.use('svg'); "
        "import scpm.plotting, scpm.plotting.animation, scpm.plotting.maps, scpm.plotting.paper, "
        "scpm.plotting.planning, scpm.plotting.sweeps; "
        "print(matplotlib.get_backend())"
    )
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert proc.stdout.strip() == "svg", proc.stdout + proc.stderr
