"""Plain NumPy polygon references for the tests (independent of jaxpath's even-odd test)."""

from __future__ import annotations

import numpy as np


def winding(q: np.ndarray, ring) -> np.ndarray:
    """``(M,)`` inside test of points ``q`` ``(M, 2)`` by the winding number (summed signed
    angles), apart from the package's even-odd ray test."""
    v = np.asarray(ring, np.float64)
    a = v[None, :, :] - q[:, None, :]
    b = np.roll(v, -1, axis=0)[None, :, :] - q[:, None, :]
    ang = np.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0], np.sum(a * b, axis=-1))
    return np.abs(ang.sum(axis=1)) > np.pi


def edge_distance(q: np.ndarray, ring) -> np.ndarray:
    """``(M,)`` plane distance from points ``q`` to the ring's boundary, edge by edge."""
    v = np.asarray(ring, np.float64)
    best = np.full(len(q), np.inf)
    for i in range(len(v)):
        a, b = v[i], v[(i + 1) % len(v)]
        t = np.clip((q - a) @ (b - a) / ((b - a) @ (b - a)), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(q - (a + t[:, None] * (b - a)), axis=1))
    return best
