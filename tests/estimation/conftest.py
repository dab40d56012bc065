"""Fixtures of the estimation tests; the signals themselves are in estimation_signals."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
from estimation_signals import Signal, make_signal


@pytest.fixture
def signal() -> Callable[..., Signal]:
    return make_signal


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20240613)
