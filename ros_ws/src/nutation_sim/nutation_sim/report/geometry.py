"""Geometry of a spin-axis trace: the inertial plane the light spot is drawn on.

Pure numpy, shared by the comparison figures and the paper's reproduction (which
also measures the coning period in that plane).
"""

from __future__ import annotations

import numpy as np

__all__ = ["plane_basis"]


def plane_basis(axis0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors spanning the plane normal to ``axis0``, inertial Y- and Z-like."""
    e = axis0 / np.linalg.norm(axis0)
    ref = np.array([0.0, 1.0, 0.0]) if abs(e[1]) < 0.9 else np.array([0.0, 0.0, 1.0])
    u = ref - (ref @ e) * e
    u /= np.linalg.norm(u)
    v = np.cross(e, u)
    return u, v
