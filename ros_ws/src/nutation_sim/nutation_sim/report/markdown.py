"""Text and Markdown renderings of a :class:`~nutation_sim.report.comparison.Comparison`."""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from nutation_sim.report.comparison import Comparison

__all__ = ["comparison_markdown", "comparison_rows", "format_comparison", "write_markdown"]


def _s(value: float | None, unit: str, spec: str = ".4g", scale: float = 1.0) -> str:
    return "n/a" if value is None else f"{value * scale:{spec}} {unit}".rstrip()


def _paper(c: Comparison, key: str, text: str) -> str:
    """``text``, or "not applicable" when the paper-only item ``key`` does not apply."""
    return "not applicable" if key in c.not_applicable else text


def _interval(c: Comparison) -> str:
    interval = c.fit.t_grow_interval if c.growing else c.fit.t_hat_interval
    if interval is None:
        return "none"
    lo, hi = interval
    return f"[{lo:.4g}, {'unbounded' if hi is None else f'{hi:.4g}'}] s"


def _time_rows(c: Comparison) -> list[tuple[str, str, str, str]]:
    """The compared time: t_hat for a decay, t_grow for a growing nutation."""
    other = c.other
    rel = c.relative_error
    if c.growing:
        name, key, measured = "t_grow (to 10 x)", "t_grow", c.fit.t_grow
        approx = c.analytic.t_grow_approx
    else:
        name, key, measured = "t_hat (to 10 %)", "t_hat", c.fit.t_hat
        approx = c.analytic.t_hat_approx
    other_time = None if other is None else getattr(other, key)
    return [
        (
            name,
            f"{_s(measured, 's')} 95 % {_interval(c)}",
            f"{_s(getattr(c.analytic, key), 's')} ({c.model}, exact roots)",
            ("n/a; " if rel is None else f"rel. error {rel:+.2%}; ")
            + ("inside" if c.within_interval else "outside")
            + " the interval",
        ),
        (
            f"{key}, other model",
            "",
            _paper(
                c,
                "other_model",
                "n/a" if other is None else f"{_s(other_time, 's')} ({other.model})",
            ),
            "for reference",
        ),
        (
            f"{key}, paper's F/2",
            "",
            _paper(c, "t_hat_approx", _s(approx, "s")),
            "approximate formula",
        ),
    ]


def _offset_row(c: Comparison) -> tuple[str, str, str, str]:
    """The spin axis's final offset: measured, exact and the paper's."""
    if "offset_exact" in c.not_applicable:
        return (
            "spin-axis final offset",
            "not applicable",
            "not applicable",
            c.not_applicable["offset_exact"],
        )
    return (
        "spin-axis final offset",
        _s(c.offset_measured, "mrad", ".4g", 1e3),
        f"{_s(c.offset_exact, 'mrad', '.4g', 1e3)} (x to H); "
        + _paper(c, "offset_paper", _s(c.offset_paper, "mrad", ".4g", 1e3))
        + " r0/(p+Omega)",
        f"r0 = {c.r0:.4g} rad/s",
    )


def _signed_frequency(c: Comparison) -> float | None:
    """The nutation root's frequency [rad/s] with the sign the fit reports: negative on
    a minor-axis spinner (Ix below the transverse inertia the model sees: Iy, plus
    m_eff a^2 in the coupled model), whose nutation turns the other way in the body."""
    nut = c.analytic.nutation_root
    if nut is None:
        return None
    p = c.parameters
    transverse = p.inertia_transverse
    if c.model == "coupled":
        transverse += p.effective_slider_mass * p.slider_offset**2
    return -nut.imag if p.inertia_spin < transverse else nut.imag


def comparison_rows(c: Comparison) -> list[tuple[str, str, str, str]]:
    """(quantity, measured, predicted, note) rows."""
    rows = [
        *_time_rows(c),
        (
            "alpha",
            f"{c.fit.alpha:.5g} +- {c.fit.alpha_std:.2g} 1/s",
            _s(
                None if c.analytic.nutation_root is None else c.analytic.nutation_root.real,
                "1/s",
                ".5g",
            ),
            f"fit status {c.fit.status.name}",
        ),
        (
            "nutation frequency",
            _s(c.fit.nutation_frequency, "rad/s", ".5g"),
            _s(_signed_frequency(c), "rad/s", ".5g"),
            "body frame",
        ),
        (
            "y_max",
            _s(c.y_max_measured, "mm", ".4g", 1e3),
            f"{_s(c.y_max_linear, 'mm', '.4g', 1e3)} linear; "
            + _paper(c, "y_max_approx", _s(c.y_max_approx, "mm", ".4g", 1e3))
            + " paper approx",
            f"travel +-{c.parameters.slider_travel * 1e3:.4g} mm"
            + ("" if c.contacts is None else f"; {c.contacts} end-stop contact(s)"),
        ),
        _offset_row(c),
    ]
    return rows


def _header(c: Comparison) -> list[str]:
    g = c.parameters.to_groups()
    return [
        f"source       {c.source or 'telemetry'} [{c.topic} {c.topic_type}]",
        f"parameters   {c.parameters_source}: {c.model} model, sigma {g['inertia_ratio']:.4g}, "
        f"mu {g['mass_ratio']:.4g}, omega_n/p {g['frequency_ratio']:.4g}, "
        f"lambda {g['damping_ratio']:.4g}, p {g['spin_rate']:.4g} rad/s",
        f"samples      {c.samples} ({c.dropped.get('duplicates', 0)} duplicate, "
        f"{c.dropped.get('non_finite', 0)} non-finite dropped)",
        f"{'growth from  ' if c.growing else 'decay from   '}{c.start:.4g} s "
        f"({c.start_source}); fit {c.fit_start:.4g} .. "
        f"{c.fit_end:.4g} s after skipping {c.skip_transient:.3g} s of slider transient",
        *_not_applicable_lines(c),
    ]


def _not_applicable_lines(c: Comparison) -> list[str]:
    """One line naming the items that do not apply, and why."""
    if not c.not_applicable:
        return []
    reasons = sorted(set(c.not_applicable.values()))
    return [f"not applicable  {', '.join(c.not_applicable)}: {'; '.join(reasons)}"]


def format_comparison(c: Comparison) -> str:
    """The plain-text report of ``compare``."""
    lines = _header(c)
    rows = comparison_rows(c)
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    lines.append("")
    lines.append(f"{'quantity':<{w0}}  {'measured':<{w1}}  predicted")
    for name, measured, predicted, note in rows:
        lines.append(f"{name:<{w0}}  {measured:<{w1}}  {predicted}  [{note}]")
    return "\n".join(lines)


def comparison_markdown(
    c: Comparison, figures: Sequence[Path] = (), relative_to: Path | None = None
) -> str:
    """A Markdown comparison; figure links relative to ``relative_to`` (a directory)."""
    title = "growth" if c.growing else "decay"
    out = [f"# Nutation {title}: measured against predicted", ""]
    out += [f"- {line.strip()}" for line in _header(c)]
    out += ["", "| quantity | measured | predicted | note |", "|---|---|---|---|"]
    for row in comparison_rows(c):
        out.append("| " + " | ".join(cell.replace("|", "/") for cell in row) + " |")
    out.append("")
    out.append(
        f"Measured {'t_grow' if c.growing else 't_hat'} comes from a batch fit "
        "(matrix pencil + least squares, "
        f"{c.fit.samples} samples, {c.fit_modes} mode(s)); its "
        "interval is statistical only (95 %). Predicted values are from the "
        "linearised equations: the exact roots, the exact linear response to the "
        "measured state at the start of the decay, and the paper's approximations."
    )
    for fig in figures:
        link = Path(os.path.relpath(fig, relative_to)) if relative_to is not None else fig
        out += ["", f"![{fig.stem}]({link.as_posix()})"]
    out.append("")
    return "\n".join(out)


def write_markdown(c: Comparison, path: Path | str, figures: Sequence[Path] = ()) -> Path:
    """Write :func:`comparison_markdown` to ``path``."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(comparison_markdown(c, figures, target.parent), encoding="utf-8")
    return target
