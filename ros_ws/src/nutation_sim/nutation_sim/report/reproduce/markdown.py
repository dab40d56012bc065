"""``report.md`` of a reproduction: summary table, one section per claim, figures."""

from __future__ import annotations

from pathlib import Path

from nutation_sim.report.reproduce.claims import Claim, Reproduction

__all__ = ["render_report", "write_report"]

TITLE = '# Wadleigh, Galloway and Mathur, "Spinning Vehicle Nutation Damper": claims checked'


def _verdict(claim: Claim) -> str:
    return "PASS" if claim.passed else "FAIL"


def _section(i: int, c: Claim) -> list[str]:
    """The claim's section: anchor, heading with its verdict, the paper, the check,
    its numbers, notes and figures."""
    lines = [
        "",
        f'<a id="{i}-{c.key}"></a>',
        f"## {i}. {c.title}: {_verdict(c)}",
        "",
        f"**Paper.** {c.paper}",
        "",
        f"**Check.** {c.check}",
        "",
        "| quantity | value |",
        "|---|---|",
        *[f"| {k} | {v} |" for k, v in c.numbers],
    ]
    if c.notes:
        lines += ["", *[f"- {n}" for n in c.notes]]
    for fig in c.figures:
        lines += ["", f"![{Path(fig).stem}]({fig})"]
    return lines


def render_report(repro: Reproduction) -> str:
    """The Markdown text of ``report.md``."""
    n_pass = sum(c.passed for c in repro.claims)
    lines = [
        TITLE,
        "",
        f"{n_pass} of {len(repro.claims)} claims pass "
        f"({'all PASS' if repro.passed else 'some FAIL'}); computed in {repro.elapsed:.1f} s by "
        "`nutation-sim reproduce` with the suite's own core (roots, linear responses, "
        "simulations with end stops, the batch decay fit).",
        "",
        "## Assumptions",
        "",
        *[f"- {a}" for a in repro.assumptions],
        "",
        "## Summary",
        "",
        "| # | claim | result |",
        "|---|---|---|",
    ]
    for i, c in enumerate(repro.claims, 1):
        lines.append(f"| {i} | [{c.title}](#{i}-{c.key}) | {_verdict(c)} |")
    for i, c in enumerate(repro.claims, 1):
        lines += _section(i, c)
    lines.append("")
    return "\n".join(lines)


def write_report(repro: Reproduction, out: Path | str) -> Path:
    """Render ``out/report.md`` (UTF-8); returns its path. ``out`` must exist."""
    path = Path(out) / "report.md"
    path.write_text(render_report(repro), encoding="utf-8")
    return path
