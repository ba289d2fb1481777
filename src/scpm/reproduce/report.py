"""``REPORT.md`` of a reproduced example: the paper's claims against the run."""

from __future__ import annotations

from pathlib import Path as FilePath

from scpm._files import atomic_write_text
from scpm.dynamics.singular_limit import TorqueVerdict
from scpm.reproduce.claims import Claim
from scpm.reproduce.examples import ExampleRun


def report_text(run: ExampleRun, claims: list[Claim], figure: str | None) -> str:
    """The report as Markdown; ``figure`` is the figure's file name relative to the report."""
    example, result = run.example, run.result
    holding = sum(c.holds for c in claims)
    lines = [
        f"# {example.name}: {example.title}",
        "",
        f"Paper: Nenchev, Bhattacharya and Uchiyama (1997), section 5, {example.figure}.",
        f"Scenario: `scpm/scenarios/{example.name}.toml` (the choices the paper leaves open are written into it).",
        f"Run: {len(result.t)} samples every {result.t[1] - result.t[0]:g} s over {result.t[-1]:.2f} s, "
        f"{len(result.events)} events. {result.message} "
        f"Max closure residual {result['residual'].max():.1e}.",
        "",
        f"**{holding} of {len(claims)} claims hold.** Where one does not, the note says what the software shows instead and why.",
        "",
    ]
    if figure:
        lines += [f"![{example.name}]({figure})", ""]
    lines += ["| | claim (paper) | measured | holds |", "|---|---|---|---|"]
    for i, claim in enumerate(claims, 1):
        lines.append(f"| {i} | {_cell(claim.statement)} | {_cell(claim.measured)} | {'yes' if claim.holds else '**no**'} |")
    notes = [(i, c) for i, c in enumerate(claims, 1) if c.note]
    if notes:
        lines += ["", "## Notes", ""]
        lines += [f"{i}. **{c.key}** ({'holds' if c.holds else 'does not hold'}): {c.note}" for i, c in notes]
    lines += [
        "",
        "## Events",
        "",
        "| t [s] | kind | x | torque verdict |",
        "|---|---|---|---|",
    ]
    for event in result.events:
        verdict = event.dynamics.verdict.value if event.dynamics is not None else ""
        lines.append(f"| {event.t:.4f} | {event.kind.value} | ({', '.join(f'{v:+.4f}' for v in event.x)}) | {verdict} |")
    lines += _step_section(run)
    lines += [
        "",
        "Torques come from (17)-(20) with velocities and accelerations of the SC flow by automatic "
        "differentiation; the paper's procedure (numerical differentiation of the sampled positions) is "
        "evaluated alongside, and the claims say where the two differ.",
        "",
    ]
    return "\n".join(lines)


def _step_section(run: ExampleRun) -> list[str]:
    """The DK events' verdicts at every step of the step sweep, and whether they agree."""
    rows = run.verdicts_across_steps()
    if not rows:
        return []
    steps = sorted(run.step_verdicts, reverse=True)
    agree = all(len(set(found)) == 1 and found[0] is not None for _, found in rows)
    lines = [
        "",
        "## Torque verdicts at other sample steps",
        "",
        "The verdict is decided at the singular instant from the exact limit of (19)-(20) "
        "(orders of the zeros of det D_x f and of the numerator of w_a along the flow), so it "
        "must not depend on the sample step: the same motion was run at each step below.",
        "",
        f"**{'The verdicts agree at every step.' if agree else 'The verdicts do not agree at every step.'}**",
        "",
        "| t [s] | kind | " + " | ".join(f"step {step:g} s" for step in steps) + " | law at the singular instant |",
        "|---|---|" + "---|" * len(steps) + "---|",
    ]
    for event, found in rows:
        limit = event.dynamics.limit if event.dynamics is not None else None
        if limit is None:  # a DK kind that no DK test found: no torque verdict
            law = "none"
        elif limit.verdict == TorqueVerdict.INFEASIBLE:
            law = f"\\|tau\\| ~ {limit.blowup_coefficient:.3g} \\|t - t*\\|^-{limit.blowup_exponent}"
        else:
            law = f"bounded (det D_x f of order {limit.det_order})"
        cells = [v or "not found" for v in found]
        lines.append(f"| {event.t:.4f} | {event.kind.value} | " + " | ".join(cells) + f" | {law} |")
    return lines


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def write_report(run: ExampleRun, claims: list[Claim], out_dir: str | FilePath, *, figure: str | None = None) -> FilePath:
    """Write ``out_dir/REPORT.md`` atomically and return its path."""
    out_dir = FilePath(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return atomic_write_text(out_dir / "REPORT.md", report_text(run, claims, figure))
