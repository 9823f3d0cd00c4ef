"""A stand-in georeference for the GeoJSON readers' tests: pyproj directly, not jaxpath."""

from __future__ import annotations

import numpy as np


class UTM:
    """A stand-in georeference: UTM zone 32N (pyproj) minus an origin, metres."""

    def __init__(self, lon0: float, lat0: float):
        import pyproj

        self.to_utm = pyproj.Transformer.from_crs("EPSG:4326", "EPSG:32632", always_xy=True)
        self.to_lonlat = pyproj.Transformer.from_crs("EPSG:32632", "EPSG:4326", always_xy=True)
        self.origin = np.array(self.to_utm.transform(lon0, lat0))

    def from_lonlat(self, lon, lat):
        x, y = self.to_utm.transform(np.asarray(lon), np.asarray(lat))
        return np.asarray(x) - self.origin[0], np.asarray(y) - self.origin[1]

    def lonlat(self, x, y):
        return self.to_lonlat.transform(np.asarray(x) + self.origin[0],
                                        np.asarray(y) + self.origin[1])
