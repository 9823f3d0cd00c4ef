"""Georeference: how the planning frame's metres map to a coordinate system on the Earth.

The planner works in a local metric frame: x east, y north, in metres from the centre of the
DEM's south-west cell, z in metres above mean sea level (the DEM's heights as stored). A
:class:`Georef` maps that frame to the DEM's coordinate reference system (CRS) by an
axis-aligned affine map, ``crs_xy = offset + scale * (x, y)``, and from there to WGS 84
longitude and latitude with pyproj:

- a **projected** CRS in metres (UTM, a national grid): ``scale = 1``, ``offset`` the
  south-west cell centre's easting and northing, so the frame is the CRS's own metres moved
  to a small origin (float32 keeps centimetres, not the 0.5 m of a raw UTM northing). A
  projected CRS in feet gets ``scale`` = metres per foot inverted, so the frame stays metric.
- a **geographic** CRS (longitude/latitude degrees, e.g. EPSG:4326, SRTM ``.hgt``): the grid
  stays as stored (no resampling) and a degree of longitude is ``N cos(lat_c) pi / 180``
  metres, of latitude ``M pi / 180`` metres, with ``N`` and ``M`` the ellipsoid's radii of
  curvature at the DEM's centre latitude ``lat_c``. The scales are exact at the centre; away
  from it east-west lengths are off by about ``tan(lat_c) * dlat`` (``dlat`` in radians from
  the centre: 0.2% over matplotlib's Jacksboro DEM, 1% some 60 km north or south of the
  centre at 45 degrees). For larger DEMs reproject to a projected CRS first (``gdalwarp``).

Example:
  >>> g = Georef.geographic("EPSG:4326", lon0=-84.5, lat0=36.5, lat_centre=36.6)
  >>> lon, lat = g.to_lonlat(0.0, 0.0)
  >>> round(float(lon), 6), round(float(lat), 6)
  (-84.5, 36.5)
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np

__all__ = ["Georef", "radii_of_curvature"]


def radii_of_curvature(a: float, inverse_flattening: float, lat_deg: float) -> tuple[float, float]:
    """``(N, M)``: prime-vertical and meridional radii of curvature (metres) at ``lat_deg``
    on the ellipsoid of semi-major axis ``a`` and inverse flattening (``0`` or ``inf`` for a
    sphere)."""
    sphere = not inverse_flattening or math.isinf(inverse_flattening)
    f = 0.0 if sphere else 1.0 / inverse_flattening
    e2 = f * (2.0 - f)
    s2 = math.sin(math.radians(lat_deg)) ** 2
    w = math.sqrt(1.0 - e2 * s2)
    return a / w, a * (1.0 - e2) / w**3


@dataclasses.dataclass(frozen=True)
class Georef:
    """The planning frame's place on the Earth (host-side; never traced).

    Attributes:
      crs: the DEM's CRS as WKT (pyproj reads it back exactly).
      offset: ``(2,)`` the CRS coordinates of the frame's ``(0, 0)``.
      scale: ``(2,)`` CRS units per metre along x and y (1 for a metric projected CRS,
        degrees per metre for a geographic one).
    """

    crs: str
    offset: tuple[float, float]
    scale: tuple[float, float]

    @classmethod
    def projected(cls, crs, origin: tuple[float, float]) -> Georef:
        """A projected CRS; ``origin`` is the CRS position of the frame's ``(0, 0)``."""
        c = _crs(crs)
        if not c.is_projected:
            raise ValueError(f"{c.name} is not a projected coordinate system")
        unit = float(c.axis_info[0].unit_conversion_factor)  # metres per CRS unit
        return cls(crs=c.to_wkt(), offset=(float(origin[0]), float(origin[1])),
                   scale=(1.0 / unit, 1.0 / unit))

    @classmethod
    def geographic(cls, crs, *, lon0: float, lat0: float, lat_centre: float) -> Georef:
        """A geographic CRS; ``(lon0, lat0)`` is the frame's ``(0, 0)``, the metric scales
        are those at ``lat_centre`` (module docstring)."""
        c = _crs(crs)
        if not c.is_geographic:
            raise ValueError(f"{c.name} is not a geographic coordinate system")
        if not -90.0 < lat_centre < 90.0:
            raise ValueError(f"centre latitude {lat_centre} must lie in (-90, 90) degrees")
        e = c.ellipsoid
        n, m = radii_of_curvature(e.semi_major_metre, e.inverse_flattening, lat_centre)
        per_deg_x = n * math.cos(math.radians(lat_centre)) * math.pi / 180.0
        per_deg_y = m * math.pi / 180.0
        return cls(crs=c.to_wkt(), offset=(float(lon0), float(lat0)),
                   scale=(1.0 / per_deg_x, 1.0 / per_deg_y))

    @property
    def metres_per_unit(self) -> tuple[float, float]:
        """Metres of the frame per CRS unit along x and y (e.g. per degree)."""
        return 1.0 / self.scale[0], 1.0 / self.scale[1]

    @functools.cached_property
    def _crs(self):
        return _crs(self.crs)

    @functools.cached_property
    def _to_wgs84(self):
        from pyproj import Transformer

        return Transformer.from_crs(self._crs, "EPSG:4326", always_xy=True)

    @functools.cached_property
    def _from_wgs84(self):
        from pyproj import Transformer

        return Transformer.from_crs("EPSG:4326", self._crs, always_xy=True)

    @property
    def name(self) -> str:
        """The CRS's name and code, e.g. ``"WGS 84 / UTM zone 14N (EPSG:32614)"``."""
        code = self._crs.to_epsg()
        return f"{self._crs.name} (EPSG:{code})" if code else self._crs.name

    def to_crs(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Frame metres -> the DEM CRS's coordinates (float64 arrays)."""
        return (self.offset[0] + self.scale[0] * np.asarray(x, np.float64),
                self.offset[1] + self.scale[1] * np.asarray(y, np.float64))

    def from_crs(self, cx, cy) -> tuple[np.ndarray, np.ndarray]:
        """The DEM CRS's coordinates -> frame metres (float64 arrays)."""
        return ((np.asarray(cx, np.float64) - self.offset[0]) / self.scale[0],
                (np.asarray(cy, np.float64) - self.offset[1]) / self.scale[1])

    def to_lonlat(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Frame metres -> WGS 84 ``(lon, lat)`` degrees (float64 arrays)."""
        lon, lat = self._to_wgs84.transform(*self.to_crs(x, y))
        return np.asarray(lon, np.float64), np.asarray(lat, np.float64)

    def from_lonlat(self, lon, lat) -> tuple[np.ndarray, np.ndarray]:
        """WGS 84 ``(lon, lat)`` degrees -> frame metres (float64 arrays).

        Raises:
          ValueError: a latitude outside [-90, 90] or a non-finite coordinate.
        """
        lon, lat = np.asarray(lon, np.float64), np.asarray(lat, np.float64)
        if not (np.all(np.isfinite(lon)) and np.all(np.isfinite(lat))):
            raise ValueError(f"lon/lat must be finite, got lon={lon}, lat={lat}")
        if np.any(np.abs(lat) > 90.0):
            raise ValueError(f"latitude must lie in [-90, 90] degrees, got {lat}")
        cx, cy = self._from_wgs84.transform(lon, lat)
        return self.from_crs(cx, cy)

    def to_dict(self) -> dict:
        """JSON-ready: the CRS's name, WKT, offset and scale."""
        return {"crs_name": self.name, "crs": self.crs, "offset": list(self.offset),
                "scale": list(self.scale),
                "frame": "x east, y north: metres from the south-west cell centre; "
                         "z: metres above mean sea level"}

    @classmethod
    def from_dict(cls, d: dict) -> Georef:
        return cls(crs=str(d["crs"]), offset=tuple(map(float, d["offset"])),
                   scale=tuple(map(float, d["scale"])))


def _crs(crs):
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        return CRS.from_user_input(crs)
    except CRSError as e:
        raise ValueError(f"unknown coordinate system {crs!r}: {e}") from None
