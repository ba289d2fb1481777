"""Reproduce the paper's examples (section 5): runs, claim checks, figures, reports.

``run_example(name)`` simulates a bundled example with torques, evaluates the torque on
a fine grid around its DK singularities and repeats the torque computation with the
paper's numerical differentiation; ``check_claims`` turns that into one
:class:`~scpm.reproduce.claims.Claim` per statement of the paper; ``write_report``
writes ``REPORT.md`` with the figure embedded.
"""

from scpm.reproduce.claims import Claim
from scpm.reproduce.examples import EXAMPLES, Example, ExampleRun, check_claims, run_example
from scpm.reproduce.report import write_report

__all__ = ["EXAMPLES", "Claim", "Example", "ExampleRun", "check_claims", "run_example", "write_report"]
