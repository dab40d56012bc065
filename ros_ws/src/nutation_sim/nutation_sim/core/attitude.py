"""Quaternion helpers, scalar last (x, y, z, w) as in geometry_msgs and scipy.

A quaternion here maps body axes to inertial axes: ``rotate(q, v_body)`` gives
the inertial components of a body-fixed vector. All functions take array-likes
of shape (4,) (or (N, 4) where stated) and return float64 arrays.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from nutation_sim.errors import ParameterError

__all__ = [
    "IDENTITY",
    "angle_between",
    "from_rotation_vector",
    "multiply",
    "normalise",
    "rotate",
    "rotation_matrix",
]

FloatArray = NDArray[np.float64]

#: The identity rotation, scalar last [1].
IDENTITY: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)


def normalise(q: ArrayLike) -> FloatArray:
    """Unit quaternion(s) along ``q`` (shape (4,) or (N, 4)); raises on a zero or
    non-finite quaternion."""
    arr = np.asarray(q, dtype=np.float64)
    if arr.shape[-1:] != (4,):
        raise ParameterError(f"a quaternion has 4 components (x, y, z, w), got shape {arr.shape}")
    norm = np.linalg.norm(arr, axis=-1, keepdims=True)
    if not np.all(np.isfinite(arr)) or np.any(norm < 1e-12):
        raise ParameterError(f"quaternion {arr.tolist()!r} is not finite and non-zero")
    out: FloatArray = arr / norm
    return out


def multiply(q1: ArrayLike, q2: ArrayLike) -> FloatArray:
    """Hamilton product q1 (x) q2 (apply q2 first, then q1) [1]; broadcasts over (N, 4)."""
    a = np.asarray(q1, dtype=np.float64)
    b = np.asarray(q2, dtype=np.float64)
    v1, s1 = a[..., :3], a[..., 3:]
    v2, s2 = b[..., :3], b[..., 3:]
    vec = s1 * v2 + s2 * v1 + np.cross(v1, v2)
    scalar = s1 * s2 - np.sum(v1 * v2, axis=-1, keepdims=True)
    out: FloatArray = np.concatenate([vec, scalar], axis=-1)
    return out


def rotate(q: ArrayLike, v: ArrayLike) -> FloatArray:
    """Rotate vector(s) ``v`` (body axes) by unit quaternion(s) ``q`` -> inertial axes.

    Uses v' = v + 2 s (u x v) + 2 u x (u x v), u the vector part, s the scalar.
    """
    qa = np.asarray(q, dtype=np.float64)
    va = np.asarray(v, dtype=np.float64)
    u, s = qa[..., :3], qa[..., 3:]
    t = 2.0 * np.cross(u, va)
    out: FloatArray = va + s * t + np.cross(u, t)
    return out


def rotation_matrix(q: ArrayLike) -> FloatArray:
    """3x3 matrix R with v_inertial = R v_body for unit quaternion ``q``."""
    x, y, z, w = (float(c) for c in np.asarray(q, dtype=np.float64))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def from_rotation_vector(rotvec: ArrayLike) -> FloatArray:
    """Unit quaternion of a rotation by |rotvec| [rad] about rotvec's direction."""
    v = np.asarray(rotvec, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ParameterError(f"rotation vector must be 3 finite numbers [rad], got {v.tolist()!r}")
    angle = float(np.linalg.norm(v))
    # sin(x/2)/x by its series near 0 keeps the small-angle case exact to round-off.
    half = 0.5 - angle * angle / 48.0 if angle < 1e-6 else math.sin(0.5 * angle) / angle
    return np.array([v[0] * half, v[1] * half, v[2] * half, math.cos(0.5 * angle)])


def angle_between(u: ArrayLike, v: ArrayLike) -> float:
    """Angle between two non-zero vectors [rad], accurate near 0 and pi (atan2 form)."""
    a = np.asarray(u, dtype=np.float64)
    b = np.asarray(v, dtype=np.float64)
    return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))
