"""Host-side checks of the arrays users hand in, shared by the mission modules."""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["points3"]


def points3(a: Any, name: str = "points", min_rows: int = 1) -> np.ndarray:
    """``a`` as a finite ``(N, 3)`` float64 array with ``N >= min_rows``.

    Raises:
      ValueError: naming ``name``, its shape, or its first row with NaN/inf.

    Example:
      >>> points3([(0, 0, 1)]).shape
      (1, 3)
    """
    try:
        p = np.asarray(a, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (N, 3) array of numbers, got {a!r}") from None
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < min_rows:
        raise ValueError(f"{name} must have shape (N, 3) with N >= {min_rows}, got shape "
                         f"{p.shape}")
    bad = ~np.isfinite(p).all(axis=1)
    if bad.any():
        row = int(np.flatnonzero(bad)[0])
        raise ValueError(f"{name} must be finite: {int(bad.sum())} rows with NaN/inf, first "
                         f"row {row} = {p[row].tolist()}")
    return p
