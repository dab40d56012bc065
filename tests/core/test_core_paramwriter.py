"""DamperParameters, model, r0 -> ROS 2 parameter YAML, and back through the reader."""

from __future__ import annotations

from pathlib import Path

import pytest

from nutation_sim.config.paramfile import load_parameters
from nutation_sim.config.paramwriter import parameter_file_text, write_parameter_file
from nutation_sim.core import DamperParameters
from nutation_sim.core.params import Model

PIVOT = DamperParameters(
    inertia_spin=0.48,
    inertia_transverse=0.4,
    slider_mass=0.24,
    slider_offset=0.15,
    slider_stiffness=107.45418094173075,
    slider_damping=9.002595961422946,
    spin_rate=18.85,
    slider_travel=0.008,
)
FREE = DamperParameters(
    inertia_spin=1.2,
    inertia_transverse=1.0,
    inertia_transverse_z=0.9,
    slider_mass=0.05,
    slider_offset=0.3,
    slider_stiffness=20.0 / 3.0,
    slider_damping=0.1,
    spin_rate=2.0,
    body_mass=20.0,
    mount="free",
)


def test_text_is_one_wildcard_section_with_flat_names() -> None:
    text = parameter_file_text(PIVOT, "paper", initial_r=0.3, comment="Tuned.\nSecond line.")
    assert text == (
        "# Tuned.\n"
        "# Second line.\n"
        "/**:\n"
        "  ros__parameters:\n"
        "    model: paper\n"
        "    spin_rate: 18.85\n"
        "    inertia.spin: 0.48\n"
        "    inertia.transverse: 0.4\n"
        "    slider.mass: 0.24\n"
        "    slider.offset: 0.15\n"
        "    slider.stiffness: 107.45418094173075\n"
        "    slider.damping: 9.002595961422946\n"
        "    slider.travel: 0.008\n"
        "    mount: pivot\n"
        "    initial.r: 0.3\n"
    )


def test_without_comment_or_r0_those_lines_are_left_out() -> None:
    text = parameter_file_text(PIVOT, "coupled")
    assert text.startswith("/**:\n  ros__parameters:\n    model: coupled\n")
    assert "#" not in text and "initial." not in text


@pytest.mark.parametrize(("params", "model"), [(PIVOT, "paper"), (FREE, "coupled")])
def test_written_file_reads_back_exactly(
    params: DamperParameters, model: Model, tmp_path: Path
) -> None:
    path = write_parameter_file(
        tmp_path / "sub" / "p.yaml", params, model, initial_r=0.1234567890123, comment="x"
    )
    assert path.read_text(encoding="utf-8") == parameter_file_text(
        params, model, initial_r=0.1234567890123, comment="x"
    )
    loaded, loaded_model, initial = load_parameters(path, "dynamics")
    assert loaded == params
    assert loaded_model == model
    assert initial.r == 0.1234567890123
