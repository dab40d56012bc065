"""``finite_or_none``: the one NaN-to-null step before ``json.dumps``."""

from __future__ import annotations

import json
import math

import numpy as np

from nutation_sim.core.serialise import finite_or_none


def test_non_finite_floats_become_none_at_any_depth() -> None:
    value = {
        "a": math.nan,
        "b": [1.0, math.inf, (-math.inf, 2.5)],
        "c": {"d": np.float64(math.nan), "e": np.float64(3.0)},
        "f": "text",
        "g": 4,
        "h": None,
        "i": True,
    }
    cleaned = finite_or_none(value)
    assert cleaned == {
        "a": None,
        "b": [1.0, None, [None, 2.5]],
        "c": {"d": None, "e": 3.0},
        "f": "text",
        "g": 4,
        "h": None,
        "i": True,
    }
    assert json.loads(json.dumps(cleaned, allow_nan=False)) == cleaned


def test_finite_values_are_returned_unchanged() -> None:
    assert finite_or_none(1.5) == 1.5
    assert finite_or_none(None) is None
    assert finite_or_none(math.nan) is None
    assert finite_or_none([]) == []
    original = {"x": [0.0, -1e300]}
    assert finite_or_none(original) == original
