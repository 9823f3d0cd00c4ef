"""GeoJSON input: the features of a file, for the readers of zones and stations."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

__all__ = ["features"]


def features(path: str | os.PathLike[str]) -> list[Any]:
    """The features of a GeoJSON FeatureCollection, or the one Feature, in ``path``.

    Raises:
      FileNotFoundError: no such file.
      ValueError: not JSON, or neither a FeatureCollection (with a ``features`` list) nor a
        Feature; the message names the file.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not JSON ({e})") from None
    kind = doc.get("type") if isinstance(doc, dict) else None
    if kind == "FeatureCollection":
        found = doc.get("features")
        if not isinstance(found, list):
            raise ValueError(f"{path}: a FeatureCollection needs a 'features' list")
        return found
    if kind == "Feature":
        return [doc]
    raise ValueError(f"{path}: expected a GeoJSON FeatureCollection or Feature, got type "
                     f"{kind!r}")
