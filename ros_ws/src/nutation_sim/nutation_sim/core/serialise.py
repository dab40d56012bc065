"""JSON-ready values: non-finite floats become ``null``.

JSON has no NaN or infinity, and the suite's JSON writers call ``json.dumps`` with
``allow_nan=False`` so that a stray NaN fails loudly. A quantity that is undefined
(an undamped t_hat, an approximation outside its range) is written as ``null``
instead: :func:`finite_or_none` makes that replacement in one pass.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = ["finite_or_none"]


def finite_or_none(value: Any) -> Any:
    """Return ``value`` with every NaN or infinite float replaced by ``None``.

    Dictionaries (keys kept), lists and tuples are walked recursively; tuples come
    back as lists, which ``json.dumps`` writes the same way. Any other value,
    including finite floats (numpy float64 among them), is returned unchanged.
    """
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [finite_or_none(v) for v in value]
    return value
