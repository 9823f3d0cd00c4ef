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
  centre at 45 degrees). For larger DEMs reproject to a projected CRS first (``gdalwarp``);
  :meth:`Georef.scale_error` gives the figure for a DEM (:func:`~jaxpath.terrain.read` warns
  above 0.5%).

Longitudes: :meth:`Georef.to_lonlat` returns them in [-180, 180); :meth:`Georef.from_lonlat`
takes either convention (-123 or 237) and, for a geographic CRS, maps it to the DEM's own: the
value within 180 degrees of the DEM's centre longitude, so a DEM stored in 0..360 degrees, or
one across the antimeridian, takes both.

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
      centre: ``(2,)`` the CRS coordinates of the DEM's centre, or ``None`` (then
        ``offset``). For a geographic CRS: the latitude whose metric scales the frame uses and
        the longitude that :meth:`from_lonlat` wraps to within 180 degrees of.
    """

    crs: str
    offset: tuple[float, float]
    scale: tuple[float, float]
    centre: tuple[float, float] | None = None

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
    def geographic(cls, crs, *, lon0: float, lat0: float, lat_centre: float,
                   lon_centre: float | None = None) -> Georef:
        """A geographic CRS; ``(lon0, lat0)`` (degrees, the DEM's own longitude convention)
        is the frame's ``(0, 0)``, the metric scales are those at ``lat_centre`` (module
        docstring); ``lon_centre`` (default ``lon0``) is the DEM's centre longitude, around
        which :meth:`from_lonlat` wraps."""
        c = _crs(crs)
        if not c.is_geographic:
            raise ValueError(f"{c.name} is not a geographic coordinate system")
        if not -90.0 < lat_centre < 90.0:
            raise ValueError(f"centre latitude {lat_centre} must lie in (-90, 90) degrees")
        e = c.ellipsoid
        n, m = radii_of_curvature(e.semi_major_metre, e.inverse_flattening, lat_centre)
        per_deg_x = n * math.cos(math.radians(lat_centre)) * math.pi / 180.0
        per_deg_y = m * math.pi / 180.0
        lon_c = float(lon0 if lon_centre is None else lon_centre)
        return cls(crs=c.to_wkt(), offset=(float(lon0), float(lat0)),
                   scale=(1.0 / per_deg_x, 1.0 / per_deg_y), centre=(lon_c, float(lat_centre)))

    @property
    def metres_per_unit(self) -> tuple[float, float]:
        """Metres of the frame per CRS unit along x and y (e.g. per degree)."""
        return 1.0 / self.scale[0], 1.0 / self.scale[1]

    @property
    def is_geographic(self) -> bool:
        """Whether the CRS is geographic (longitude/latitude degrees)."""
        return bool(self._crs.is_geographic)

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
        """Frame metres -> WGS 84 ``(lon, lat)`` degrees (float64 arrays), longitudes in
        [-180, 180) whatever the DEM's convention."""
        lon, lat = self._to_wgs84.transform(*self.to_crs(x, y))
        return _wrap(np.asarray(lon, np.float64), 0.0), np.asarray(lat, np.float64)

    def from_lonlat(self, lon, lat) -> tuple[np.ndarray, np.ndarray]:
        """WGS 84 ``(lon, lat)`` degrees -> frame metres (float64 arrays). A longitude may
        be given in any convention (-123 and 237 are the same meridian); for a geographic CRS
        it lands within 180 degrees of the DEM's centre longitude.

        Raises:
          ValueError: a latitude outside [-90, 90] or a non-finite coordinate.
        """
        lon, lat = np.asarray(lon, np.float64), np.asarray(lat, np.float64)
        if not (np.all(np.isfinite(lon)) and np.all(np.isfinite(lat))):
            raise ValueError(f"lon/lat must be finite, got lon={lon}, lat={lat}")
        if np.any(np.abs(lat) > 90.0):
            raise ValueError(f"latitude must lie in [-90, 90] degrees, got {lat}")
        cx, cy = self._from_wgs84.transform(_wrap(lon, 0.0), lat)
        cx = np.asarray(cx, np.float64)
        if self.is_geographic:
            cx = _wrap(cx, (self.centre or self.offset)[0], self._lon_period)
        return self.from_crs(cx, cy)

    def lonlat_bounds(self, extent: tuple[float, float, float, float]
                      ) -> tuple[float, float, float, float]:
        """``(lon_min, lon_max, lat_min, lat_max)``, WGS 84 degrees, of the frame rectangle
        ``extent = (x_min, x_max, y_min, y_max)`` metres (e.g. ``Terrain.extent``): the
        west and east edges in [-180, 180], ``lon_min > lon_max`` when the rectangle crosses
        the antimeridian (as a GeoJSON bbox). Projected CRSs: over 64 points a side."""
        x0, x1, y0, y1 = (float(v) for v in extent)
        t = np.linspace(0.0, 1.0, 65)
        xs = np.concatenate([x0 + (x1 - x0) * t, np.full_like(t, x1), x1 - (x1 - x0) * t,
                             np.full_like(t, x0)])
        ys = np.concatenate([np.full_like(t, y0), y0 + (y1 - y0) * t, np.full_like(t, y1),
                             y1 - (y1 - y0) * t])
        lon, lat = self.to_lonlat(xs, ys)
        lon_c = float(self.to_lonlat(0.5 * (x0 + x1), 0.5 * (y0 + y1))[0])
        d = _wrap(lon - lon_c, 0.0)  # east of the centre, in [-180, 180)
        west = float(_wrap(np.float64(lon_c + d.min()), 0.0))  # [-180, 180)
        east = -float(_wrap(np.float64(-(lon_c + d.max())), 0.0))  # (-180, 180]
        return west, east, float(lat.min()), float(lat.max())

    def scale_error(self, extent: tuple[float, float, float, float]) -> float:
        """The largest relative error of the frame's east-west lengths over the frame
        rectangle ``extent = (x_min, x_max, y_min, y_max)`` metres: ``true / frame - 1`` at
        the latitude where it is largest in magnitude (signed; ``N(lat) cos(lat) /
        (N(lat_c) cos(lat_c)) - 1`` with the ellipsoid's radius ``N``, module docstring).
        0 for a projected CRS, whose own metres the frame is."""
        if not self.is_geographic:
            return 0.0
        lat_c = (self.centre or self.offset)[1]
        lat0, lat1 = sorted(float(v) for v in self.to_crs(0.0, np.array(extent[2:]))[1])
        lats = [lat0, lat1] + ([0.0] if lat0 < 0.0 < lat1 else [])
        e = self._crs.ellipsoid

        def per_deg(lat: float) -> float:
            n = radii_of_curvature(e.semi_major_metre, e.inverse_flattening, lat)[0]
            return n * math.cos(math.radians(lat))

        errs = [per_deg(v) / per_deg(lat_c) - 1.0 for v in lats]
        return max(errs, key=abs)

    @functools.cached_property
    def _lon_period(self) -> float:
        """A full turn in the CRS's longitude unit (360 for degrees)."""
        return round(math.tau / float(self._crs.axis_info[0].unit_conversion_factor), 9)

    def to_dict(self) -> dict:
        """JSON-ready: the CRS's name, WKT, offset and scale."""
        return {"crs_name": self.name, "crs": self.crs, "offset": list(self.offset),
                "scale": list(self.scale),
                **({"centre": list(self.centre)} if self.centre is not None else {}),
                "frame": "x east, y north: metres from the south-west cell centre; "
                         "z: metres above mean sea level"}

    @classmethod
    def from_dict(cls, d: dict) -> Georef:
        c = d.get("centre")
        return cls(crs=str(d["crs"]), offset=tuple(map(float, d["offset"])),
                   scale=tuple(map(float, d["scale"])),
                   centre=None if c is None else tuple(map(float, c)))


def _wrap(v: np.ndarray, centre: float, period: float = 360.0) -> np.ndarray:
    """``v`` (angles) moved by whole turns of ``period`` into ``[centre - period/2,
    centre + period/2)``; values already there are returned unchanged (bit for bit)."""
    v = np.asarray(v, np.float64)
    lo, hi = centre - 0.5 * period, centre + 0.5 * period
    w = lo + np.mod(v - lo, period)
    w = np.where(w >= hi, w - period, w)
    return np.where((v >= lo) & (v < hi), v, w)


def _crs(crs):
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        return CRS.from_user_input(crs)
    except CRSError as e:
        raise ValueError(f"unknown coordinate system {crs!r}: {e}") from None
