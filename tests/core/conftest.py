"""Fixtures shared by the core tests: the paper's reference cases as parameters."""

from __future__ import annotations

from pathlib import Path

import pytest
from core_cases import CONFIG_DIR
from core_cases import spin_table as _spin_table

from nutation_sim.core import DamperParameters


@pytest.fixture
def config_dir() -> Path:
    return CONFIG_DIR


@pytest.fixture
def spin_table() -> DamperParameters:
    return _spin_table()
