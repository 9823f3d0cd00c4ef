"""Loaders for real heightmaps: ``.npy``, ``.npz``, grey-scale images and GDAL rasters
(GeoTIFF, SRTM ``.hgt``, ESRI ASCII grids) through rasterio.

Every loader returns a :class:`~jaxpath.terrain.grid.Terrain` in the project's frame: x east,
y north, ``heights[iy, ix]`` with y increasing with ``iy`` and ``origin`` the world ``(x, y)``
of the centre of cell ``(0, 0)`` (the south-west cell). Rasters stored "north-up", top
(northern) row first -- images, GeoTIFFs, some ``.npz`` -- are flipped row-wise on loading.

A file with a coordinate system (a GeoTIFF's or ``.hgt``'s CRS; an ``.npz``'s longitudes and
latitudes, taken as WGS 84) is planned in a local metric frame whose ``(0, 0)`` is the
south-west cell's centre, and :func:`read` returns its :class:`~jaxpath.terrain.geo.Georef`
beside the terrain (the way to longitude, latitude and the CRS; the frame and its accuracy
are described there). A geographic DEM whose east-west cell size is off by more than
:data:`MAX_SCALE_ERROR` (0.5%) at its edges (about a degree across and more) warns, naming
its extent and the error, with the advice to reproject it. Heights are taken as metres above
mean sea level. A file without
one (``.npy``, images, a bare TIFF) keeps its own grid units; unless ``spacing`` is given it
gets spacing 1 with a warning that names it.

Errors: a missing file raises ``FileNotFoundError``; an unknown extension, an unreadable or
malformed file, data that is not 2-D, non-finite heights or an ``.npz`` without a suitable
array raise ``ValueError`` naming the path and the problem.
"""

from __future__ import annotations

import dataclasses
import errno
import math
import os
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

from jaxpath.terrain.geo import Georef
from jaxpath.terrain.grid import Terrain

__all__ = ["HEIGHT_KEYS", "MAX_SCALE_ERROR", "Dem", "load", "read"]

#: Array names tried, in order, for the heights in an ``.npz`` when ``key`` is not given.
HEIGHT_KEYS: tuple[str, ...] = ("elevation", "topo", "heights", "z", "dem")

# Coordinate-vector names in an .npz: (x name, y name, geographic?).
_VECTOR_KEYS: tuple[tuple[str, str, bool], ...] = (
    ("longitude", "latitude", True),
    ("lon", "lat", True),
    ("x", "y", False),
)
# Largest cell size (degrees) for which bounds-style .npz metadata is taken as geographic
# when ``geographic`` is left to auto-detection: one arc-minute.
_MAX_AUTO_GEOGRAPHIC_CELL = 1.0 / 60.0 + 1e-12
#: Largest east-west scale error (fraction, :meth:`Georef.scale_error`) of a geographic DEM
#: read without a warning: 0.5% (Jacksboro's 0.33 x 0.29 degrees at 36.6 N: 0.2%).
MAX_SCALE_ERROR = 0.005
# A coordinate vector whose points stray up to this far (in cells) from an evenly spaced grid
# is taken as that grid (the data untouched); further, the data is resampled onto it.
_UNIFORM_TOL_CELLS = 0.5

_IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".bmp")
#: Extensions read by rasterio (GDAL): GeoTIFF, SRTM height files, ESRI ASCII grids.
_RASTER_EXTS = (".tif", ".tiff", ".hgt", ".asc")


@dataclasses.dataclass
class _Grid:
    """A loaded raster in the project's orientation, before scaling and validation."""

    heights: np.ndarray  # (ny, nx), y increasing with the row index
    spacing: tuple[float, float] | None = None  # None: the file has none
    origin: tuple[float, float] = (0.0, 0.0)
    georef: Georef | None = None
    notes: tuple[str, ...] = ()  # warnings for read() to give its caller


class Dem(NamedTuple):
    """A loaded elevation model: the terrain in the planning frame and, for georeferenced
    files, the way from that frame to the Earth (:class:`~jaxpath.terrain.geo.Georef`)."""

    terrain: Terrain
    georef: Georef | None


def load(path: str | os.PathLike[str], **kwargs) -> Terrain:
    """The terrain of :func:`read` (same arguments), without its georeference."""
    return read(path, **kwargs).terrain


def read(
    path: str | os.PathLike[str],
    *,
    spacing: float | tuple[float, float] | None = None,
    key: str | None = None,
    height_scale: float = 1.0,
    geographic: bool | None = None,
    sea_floor: bool | None = None,
) -> Dem:
    """Read a heightmap file (format chosen by the file's extension) into a :class:`Dem`:
    the :class:`Terrain` and, for a file with a coordinate system, its georeference.

    Formats and what each stores:

    * ``.npy``: one 2-D array taken as ``heights[iy, ix]`` as it is (row 0 = southern row,
      no flip). Spacing 1, origin ``(0, 0)``.
    * ``.npz``: the array ``key`` if given, else the first 2-D real array named one of
      :data:`HEIGHT_KEYS` (``elevation``, ``topo``, ``heights``, ``z``, ``dem``), else the
      only 2-D array in the archive. Georeferencing, if present, is read from

      - coordinate vectors ``longitude``/``latitude``, ``lon``/``lat`` (geographic, degrees)
        or ``x``/``y`` (projected), of lengths ``nx``/``ny``: the cell-centre coordinates of
        the columns/rows. Decreasing vectors flip the array so y (and x) increase with the
        index. The grid is the even one over the same span and count (spacing = span /
        (n - 1)); the heights are kept as stored when every coordinate lies within half a
        cell of it, and are linearly resampled onto it (with a ``UserWarning``) otherwise.
        matplotlib's ``topobathy.npz`` is of the first kind: its latitudes are even in
        Mercator y (row spacing 0.0214..0.0223 deg), at most 0.44 cell off an even grid.
      - scalars ``dx``, ``dy`` (cell size; ``dy`` defaults to ``dx``) and bounds ``xmin``,
        ``xmax``, ``ymin``, ``ymax``. The first value of a pair describes row/column 0, so
        ``ymin > ymax`` means "northern row first" and flips the rows (the layout of
        matplotlib's ``jacksboro_fault_dem.npz``, whose gallery example places row ``i`` at
        ``linspace(ymin, ymax, nrows)[i]`` with ``ymin = 36.73 > ymax = 36.45``). When both
        bounds are given they are taken as outer cell edges if the span is nearer ``n * dx``
        than ``(n - 1) * dx`` (so the first cell centre is half a cell in), else as centres;
        a lone ``xmin``/``ymin`` is the centre of cell 0. Bounds without ``dx``/``dy`` are
        outer cell centres (``spacing = span / (n - 1)``).

      Geographic detection (``geographic=None``): lon/lat vectors are geographic, x/y vectors
      are not; bounds-style metadata is geographic when all bounds lie in longitude
      ``[-180, 360]`` / latitude ``[-90, 90]`` ranges and ``dx``, ``dy`` are at most one
      arc-minute (``1/60`` deg). Geographic grids get metric spacing (module docstring) and
      origin ``(0, 0)``; longitudes may be stored in -180..180 or 0..360 degrees. Without
      georeferencing: spacing 1, origin ``(0, 0)``, no flip.
    * ``.png``, ``.jpg``, ``.jpeg``, ``.bmp``: a grey-scale image (read with Pillow);
      RGB(A) and palette images are converted to luminance ``0.299 R + 0.587 G + 0.114 B``
      (ITU-R 601, as Pillow's ``"L"`` mode, without its rounding), alpha ignored. Heights are
      the pixel values (0..255 for 8-bit, 0..65535 for 16-bit grey) times ``height_scale``.
      Image row 0 is the top (north), so rows are flipped. Spacing 1, origin ``(0, 0)``. JPEG
      is lossy: expect compression noise in the heights.
    * ``.tif``, ``.tiff`` (GeoTIFF), ``.hgt`` (SRTM; the name gives the tile, as
      ``N36W084.hgt``), ``.asc`` (ESRI ASCII grid): band 1, read with rasterio. Its affine
      transform gives the cell size and position (no rotation); its CRS the georeference: a
      projected CRS keeps its metres, a geographic one its grid with metric cell sizes at
      the centre latitude (:mod:`jaxpath.terrain.geo`); ``geographic=False`` takes degrees
      as plain units, without georeference. A transform without a CRS keeps the file's own
      coordinates and units. Nodata cells (the file's nodata value) and NaN cells are
      obstacles: filled with the highest valid height, with a ``UserWarning`` giving the
      count (a void is not taken as open ground); a raster with no valid cell raises
      ``ValueError``.

    Args:
      path: the file. Its extension (case-insensitive) picks the format.
      spacing: the grid spacing ``(dx, dy)`` (one number for both), > 0, in world length
        units, for a file without one, or to override a file's that has no coordinate
        system (the origin still comes from the file). Default: from the file, else 1 with
        a warning. A georeferenced file's spacing cannot be overridden.
      key: the ``.npz`` array to use (only for ``.npz``). Default: see above.
      height_scale: heights are multiplied by this (finite, non-zero; negative turns
        positive-down depths into heights). Default 1.
      geographic: whether an ``.npz``'s or raster's coordinates are longitude/latitude degrees to
        convert to metres. Default ``None``: detect (see above).
      sea_floor: heights below 0 are taken as below the sea surface: ``True`` raises them to
        0 (the sea surface is the floor a path flies above), ``False`` keeps the sea bed.
        Default ``None``: on, with a ``UserWarning``, for a DEM that has heights below 0, so
        that a path never plans under the sea (matplotlib's ``topobathy.npz`` is such a DEM).

    Returns:
      A :class:`Dem`: ``terrain`` with float32 ``heights`` of shape ``(ny, nx)``, and
      ``georef`` (``None`` for a file without a coordinate system).

    Raises:
      FileNotFoundError: ``path`` does not exist.
      ValueError: unknown extension, unreadable file, no suitable 2-D array, non-finite
        heights, bad ``spacing``/``height_scale``/``key``.

    Example:
      >>> from matplotlib.cbook import get_sample_data
      >>> dem = read(get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))
      >>> dem.terrain.shape, dem.georef.name
      ((344, 403), 'WGS 84 (EPSG:4326)')
    """
    p = Path(os.fspath(path))
    if not p.exists():
        raise FileNotFoundError(errno.ENOENT, "terrain file not found", str(p))
    if p.is_dir():
        raise ValueError(f"{p}: is a directory, not a terrain file")
    scale = _check_height_scale(p, height_scale)
    ext = p.suffix.lower()
    if key is not None and ext != ".npz":
        raise ValueError(f"{p}: key={key!r} only applies to .npz files, not {ext or 'no'} files")
    if geographic and ext not in (".npz", *_RASTER_EXTS):
        raise ValueError(
            f"{p}: geographic=True only applies to .npz and GeoTIFF files, not {ext or 'no'} "
            "files (they carry no coordinates)"
        )

    if ext == ".npy":
        grid = _read_npy(p)
    elif ext == ".npz":
        grid = _read_npz(p, key, geographic)
    elif ext in _IMAGE_EXTS:
        grid = _read_image(p)
    elif ext in _RASTER_EXTS:
        grid = _read_raster(p, geographic)
    else:
        raise ValueError(
            f"{p}: unknown terrain file extension {p.suffix!r}; expected one of .npy, .npz, "
            f"{', '.join(_IMAGE_EXTS)}, {', '.join(_RASTER_EXTS)}"
        )
    for note in grid.notes:
        warnings.warn(note, UserWarning, stacklevel=2)

    heights = grid.heights * scale if scale != 1.0 else grid.heights
    if sea_floor not in (None, True, False):
        raise ValueError(f"{p}: sea_floor must be None, True or False, got {sea_floor!r}")
    below = heights < 0
    if below.any() and sea_floor is not False:
        if sea_floor is None:
            warnings.warn(
                f"{p}: {int(below.sum())} cells below 0 (down to {float(heights.min()):g}): "
                "taken as sea, the surface at 0 is the floor (in Python, "
                "jaxpath.terrain.read(path, sea_floor=False) keeps the sea bed)", UserWarning,
                stacklevel=2)
        heights = np.maximum(heights, 0.0)
    if spacing is not None and grid.georef is not None:
        raise ValueError(f"{p}: spacing={spacing!r} cannot override the spacing of a file "
                         f"with a coordinate system ({grid.georef.name})")
    sp = grid.spacing if spacing is None else spacing
    if sp is None:
        warnings.warn(f"{p}: no georeference and no spacing given: cell spacing 1 assumed "
                      "(pass spacing=, on the command line --spacing)", UserWarning,
                      stacklevel=3)
        sp = 1.0
    try:
        return Dem(Terrain.from_array(heights, spacing=sp, origin=grid.origin), grid.georef)
    except ValueError as e:
        raise ValueError(f"{p}: {e}") from None


# ------------------------------------------------------------------------------------ helpers


def _check_height_scale(p: Path, height_scale: object) -> float:
    try:
        s = float(height_scale)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{p}: height_scale must be a number, got {height_scale!r}") from None
    if not math.isfinite(s) or s == 0.0:
        raise ValueError(f"{p}: height_scale must be finite and non-zero, got {height_scale!r}")
    return s


def _as_heights(p: Path, a: object, what: str) -> np.ndarray:
    """Check a loaded array is 2-D and real-numeric; return it as float64."""
    if not isinstance(a, np.ndarray):
        raise ValueError(f"{p}: {what} is not an array (got {type(a).__name__})")
    if a.ndim != 2:
        raise ValueError(f"{p}: {what} must be a 2-D array (ny, nx), got shape {a.shape}")
    if a.dtype == bool or not (
        np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating)
    ):
        raise ValueError(f"{p}: {what} must hold real numbers, got dtype {a.dtype}")
    return a.astype(np.float64)


def _is_2d_real(a: np.ndarray) -> bool:
    return (
        a.ndim == 2
        and a.dtype != bool
        and (np.issubdtype(a.dtype, np.integer) or np.issubdtype(a.dtype, np.floating))
    )


def _geographic_grid(p: Path, h: np.ndarray, step: tuple[float, float],
                     corner: tuple[float, float], crs="EPSG:4326") -> _Grid:
    """A grid in degrees: ``step`` ``(dlon, dlat)``, ``corner`` the south-west cell centre's
    ``(lon, lat)``; metric spacing and the georeference from :class:`Georef`, and a note
    (warning) when its east-west scale error exceeds :data:`MAX_SCALE_ERROR`."""
    ny, nx = h.shape
    lat_c = corner[1] + 0.5 * (ny - 1) * step[1]
    if not (-90.0 < corner[1] and lat_c < 90.0 and corner[1] + (ny - 1) * step[1] <= 90):
        raise ValueError(f"{p}: geographic grid with latitudes from {corner[1]} outside [-90, 90]")
    g = Georef.geographic(crs, lon0=corner[0], lat0=corner[1], lat_centre=lat_c,
                          lon_centre=corner[0] + 0.5 * (nx - 1) * step[0])
    mx, my = g.metres_per_unit
    spacing = (step[0] * mx, step[1] * my)
    extent = (0.0, (nx - 1) * spacing[0], 0.0, (ny - 1) * spacing[1])
    err = g.scale_error(extent)
    if abs(err) <= MAX_SCALE_ERROR:
        return _Grid(h, spacing, (0.0, 0.0), g)
    west, east, south, north = g.lonlat_bounds(extent)
    lon_c = (g.to_lonlat(0.5 * extent[1], 0.0)[0]).item()
    if abs(lat_c) <= 84.0:  # UTM's range
        zone = int((lon_c + 180.0) // 6.0) % 60 + 1
        hemi, code = ("N", 32600 + zone) if lat_c >= 0 else ("S", 32700 + zone)
        advice = f"e.g. UTM zone {zone}{hemi}: gdalwarp -t_srs EPSG:{code} in.tif out.tif"
    else:
        code = 3413 if lat_c > 0 else 3031
        advice = f"e.g. polar stereographic: gdalwarp -t_srs EPSG:{code} in.tif out.tif"
    note = (f"{p}: geographic DEM {(nx - 1) * step[0]:.3g} x {(ny - 1) * step[1]:.3g} degrees "
            f"(lon {west:.4f} to {east:.4f}, lat {south:.4f} to {north:.4f}) planned on its "
            f"grid with the metric cell sizes of its centre latitude {lat_c:.4f}: its "
            f"east-west cell size is off by up to {abs(err):.1%} towards its edges (over "
            f"{MAX_SCALE_ERROR:.1%}). For a metric frame reproject it to a projected CRS first "
            f"({advice})")
    return _Grid(h, spacing, (0.0, 0.0), g, (note,))


# --------------------------------------------------------------------------------------- .npy


def _read_npy(p: Path) -> _Grid:
    try:
        a = np.load(p, allow_pickle=False)
    except Exception as e:  # numpy raises ValueError, OSError, EOFError, ... for bad files
        raise ValueError(f"{p}: not a readable .npy array file ({type(e).__name__}: {e})") from e
    if not isinstance(a, np.ndarray):
        a.close()
        raise ValueError(f"{p}: holds an .npz archive, not a single .npy array; rename it .npz")
    return _Grid(_as_heights(p, a, "the array"))


# --------------------------------------------------------------------------------------- .npz


def _read_npz(p: Path, key: str | None, geographic: bool | None) -> _Grid:
    try:
        archive = np.load(p, allow_pickle=False)
    except Exception as e:
        raise ValueError(f"{p}: not a readable .npz archive ({type(e).__name__}: {e})") from e
    if isinstance(archive, np.ndarray):
        raise ValueError(f"{p}: holds a single .npy array, not an .npz archive; rename it .npy")
    with archive:
        arrays: dict[str, np.ndarray] = {}
        for name in archive.files:
            try:
                arrays[name] = archive[name]
            except Exception as e:
                raise ValueError(
                    f"{p}: cannot read array {name!r} ({type(e).__name__}: {e})"
                ) from e

    listing = ", ".join(f"{k} {v.dtype}{list(v.shape)}" for k, v in arrays.items()) or "none"
    if key is not None:
        if key not in arrays:
            raise ValueError(f"{p}: no array named {key!r} in the archive (arrays: {listing})")
        name = key
    else:
        name = next((k for k in HEIGHT_KEYS if k in arrays and _is_2d_real(arrays[k])), "")
        if not name:
            candidates = [k for k, v in arrays.items() if _is_2d_real(v)]
            if not candidates:
                raise ValueError(f"{p}: no 2-D real array in the archive (arrays: {listing})")
            if len(candidates) > 1:
                raise ValueError(
                    f"{p}: several 2-D arrays ({', '.join(candidates)}) and none named "
                    f"{'/'.join(HEIGHT_KEYS)}; pass key= to choose"
                )
            name = candidates[0]
    h = _as_heights(p, arrays[name], f"array {name!r}")
    ny, nx = h.shape

    # Coordinate vectors.
    for xk, yk, is_geo in _VECTOR_KEYS:
        if xk in arrays and yk in arrays:
            xv, yv = arrays[xk], arrays[yk]
            if xv.shape == (nx,) and yv.shape == (ny,):
                geo = is_geo if geographic is None else bool(geographic)
                return _grid_from_vectors(p, h, xv, yv, (xk, yk), geo)

    scalars: dict[str, float] = {}
    for k in ("dx", "dy", "xmin", "xmax", "ymin", "ymax"):
        if k in arrays:
            v = arrays[k]
            if v.size != 1 or not np.issubdtype(v.dtype, np.number):
                raise ValueError(f"{p}: {k} must be a single number, got {v.dtype}{list(v.shape)}")
            scalars[k] = float(v.reshape(()))
            if not math.isfinite(scalars[k]):
                raise ValueError(f"{p}: {k} must be finite, got {scalars[k]}")
    if not scalars:
        if geographic:
            raise ValueError(
                f"{p}: geographic=True but the archive has no coordinates (lon/lat vectors or "
                "dx/dy/xmin/xmax/ymin/ymax)"
            )
        return _Grid(h)
    return _grid_from_bounds(p, h, scalars, geographic)


def _grid_from_vectors(
    p: Path,
    h: np.ndarray,
    xv: np.ndarray,
    yv: np.ndarray,
    names: tuple[str, str],
    geo: bool,
) -> _Grid:
    coords = []
    for axis, (v, name) in enumerate(((xv, names[0]), (yv, names[1]))):
        v = np.asarray(v, dtype=np.float64)
        d = np.diff(v)
        if not np.all(np.isfinite(v)) or not (np.all(d > 0) or np.all(d < 0)):
            raise ValueError(
                f"{p}: coordinate vector {name!r} must be finite and strictly monotonic"
            )
        if d[0] < 0:  # decreasing: flip so the coordinate increases with the index
            v = v[::-1]
            h = np.flip(h, axis=1 - axis)
        coords.append(v)
    x, y = coords
    # Take each axis as the even grid over its span; resample if it is far from even.
    for axis, v, name in ((1, x, names[0]), (0, y, names[1])):
        even = np.linspace(v[0], v[-1], v.size)
        step = (v[-1] - v[0]) / (v.size - 1)
        off = float(np.max(np.abs(v - even)) / step)
        if off > _UNIFORM_TOL_CELLS:
            h = _resample_axis(h, v, even, axis)
            warnings.warn(
                f"{p}: coordinate vector {name!r} is up to {off:.2f} cells off an even grid; "
                "heights linearly resampled onto the even grid",
                UserWarning,
                stacklevel=4,
            )
    dx = float((x[-1] - x[0]) / (x.size - 1))
    dy = float((y[-1] - y[0]) / (y.size - 1))
    if geo:
        return _geographic_grid(p, h, (dx, dy), (float(x[0]), float(y[0])))
    return _Grid(h, (dx, dy), (float(x[0]), float(y[0])))


def _resample_axis(h: np.ndarray, src: np.ndarray, dst: np.ndarray, axis: int) -> np.ndarray:
    """Linear resampling of ``h`` along ``axis`` from increasing positions ``src`` to ``dst``."""
    j = np.clip(np.searchsorted(src, dst, side="right") - 1, 0, src.size - 2)
    t = np.clip((dst - src[j]) / (src[j + 1] - src[j]), 0.0, 1.0)
    lo = np.take(h, j, axis=axis)
    hi = np.take(h, j + 1, axis=axis)
    shape = [1, 1]
    shape[axis] = -1
    t = t.reshape(shape)
    return lo * (1.0 - t) + hi * t


def _grid_from_bounds(
    p: Path, h: np.ndarray, s: dict[str, float], geographic: bool | None
) -> _Grid:
    ny, nx = h.shape
    dx = s.get("dx", s.get("dy"))
    dy = s.get("dy", s.get("dx"))
    if dx is not None and (dx <= 0 or dy <= 0):
        raise ValueError(f"{p}: dx and dy must be > 0, got dx={dx}, dy={dy}")

    def axis(lo_key: str, hi_key: str, n: int, d: float | None) -> tuple[float | None, float]:
        """(position of the first cell centre or None, step), flipping h when reversed."""
        nonlocal h
        a, b = s.get(lo_key), s.get(hi_key)
        if a is None:
            return None, (d if d is not None else 1.0)
        if b is None:  # a lone minimum: the centre of cell 0
            return a, (d if d is not None else 1.0)
        if a > b:  # first value describes index 0, and it is the larger: reversed axis
            h = np.flip(h, axis=0 if lo_key == "ymin" else 1)
            a, b = b, a
        span = b - a
        if d is None:  # bounds only: outer cell centres
            return a, span / (n - 1)
        edges = abs(span - n * d) < abs(span - (n - 1) * d)
        return (a + 0.5 * d if edges else a), d

    x0, step_x = axis("xmin", "xmax", nx, dx)
    y0, step_y = axis("ymin", "ymax", ny, dy)
    if step_x <= 0 or step_y <= 0:
        raise ValueError(f"{p}: bounds give a non-positive cell size ({step_x}, {step_y})")

    bounds = [s[k] for k in ("xmin", "xmax", "ymin", "ymax") if k in s]
    if geographic is None:
        lons = [s[k] for k in ("xmin", "xmax") if k in s]
        lats = [s[k] for k in ("ymin", "ymax") if k in s]
        geographic = bool(
            lons
            and lats
            and all(-180.0 <= v <= 360.0 for v in lons)
            and all(-90.0 <= v <= 90.0 for v in lats)
            and max(step_x, step_y) <= _MAX_AUTO_GEOGRAPHIC_CELL
        )
    if geographic:
        lats = [s[k] for k in ("ymin", "ymax") if k in s]
        if not lats or not bounds:
            raise ValueError(f"{p}: geographic=True needs ymin/ymax latitudes in the archive")
        if x0 is None or y0 is None:
            raise ValueError(f"{p}: geographic=True needs xmin and ymin in the archive")
        return _geographic_grid(p, h, (step_x, step_y), (x0, y0))
    origin = (x0 if x0 is not None else 0.0, y0 if y0 is not None else 0.0)
    return _Grid(h, (step_x, step_y), origin)


# ------------------------------------------------------------------------------------- images


def _read_image(p: Path) -> _Grid:
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(p) as im:
            im.load()
            mode = im.mode
            if mode == "1":
                im = im.convert("L")
                mode = "L"
            elif mode in ("P", "PA"):
                im = im.convert("RGBA")
                mode = "RGBA"
            elif mode not in ("L", "LA", "I", "F", "RGB", "RGBA") and not mode.startswith("I;16"):
                im = im.convert("RGB")
                mode = "RGB"
            a = np.asarray(im)
    except UnidentifiedImageError as e:
        raise ValueError(f"{p}: not a readable image ({e})") from e
    except (OSError, ValueError, SyntaxError) as e:
        raise ValueError(f"{p}: cannot read image ({type(e).__name__}: {e})") from e

    a = a.astype(np.float64)
    if mode == "LA":
        a = a[..., 0]
    elif mode in ("RGB", "RGBA"):
        a = 0.299 * a[..., 0] + 0.587 * a[..., 1] + 0.114 * a[..., 2]
    if a.ndim != 2:
        raise ValueError(f"{p}: image data must be 2-D after grey conversion, got {a.shape}")
    return _Grid(np.flip(a, axis=0))


# ------------------------------------------------------------------------ rasters (rasterio)


def _read_raster(p: Path, geographic: bool | None) -> _Grid:
    """A GDAL raster (GeoTIFF, SRTM ``.hgt``, ...) through rasterio: band 1, its nodata mask,
    its affine transform and CRS."""
    import rasterio
    from rasterio.errors import NotGeoreferencedWarning, RasterioIOError

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", NotGeoreferencedWarning)
            with rasterio.open(p) as ds:
                if ds.count < 1:
                    raise ValueError(f"{p}: the raster has no band")
                a = ds.read(1, masked=True)
                tf, crs = ds.transform, ds.crs
    except RasterioIOError as e:
        raise ValueError(f"{p}: not a readable raster ({e})") from e
    h = _as_heights(p, np.ma.getdata(a), "the raster")

    # Nodata cells and NaNs -> obstacles as high as the highest valid ground.
    invalid = np.ma.getmaskarray(a) | ~np.isfinite(h)
    n_bad = int(invalid.sum())
    if n_bad:
        if n_bad == h.size:
            raise ValueError(f"{p}: every cell is nodata/NaN; no valid height")
        fill = float(h[~invalid].max())
        h = np.where(invalid, fill, h)
        warnings.warn(
            f"{p}: {n_bad} nodata/NaN cells treated as obstacles: filled with the highest "
            f"valid height {fill}", UserWarning, stacklevel=3)

    if tf.b != 0.0 or tf.d != 0.0:
        raise ValueError(f"{p}: rotated or sheared rasters are not supported (transform {tf})")
    if tf.is_identity:  # no geotransform at all: a plain image, row 0 on top
        if geographic:
            raise ValueError(f"{p}: geographic=True but the raster has no georeference")
        return _Grid(np.flip(h, axis=0))
    ny, nx = h.shape
    # Cell centres in the raster's CRS; flip so x and y increase with the index.
    xs = tf.c + tf.a * (np.arange(nx) + 0.5)
    ys = tf.f + tf.e * (np.arange(ny) + 0.5)
    if tf.a < 0:
        h = np.flip(h, axis=1)
    if tf.e < 0:  # north-up
        h = np.flip(h, axis=0)
    corner = (float(xs.min()), float(ys.min()))
    step = (abs(tf.a), abs(tf.e))
    if crs is None:
        if geographic:
            raise ValueError(f"{p}: geographic=True but the raster names no coordinate system")
        return _Grid(h, step, corner)
    if crs.is_geographic and geographic is not False:
        return _geographic_grid(p, h, step, corner, crs.to_wkt())
    if crs.is_projected:
        g = Georef.projected(crs.to_wkt(), corner)
        mx, my = g.metres_per_unit
        return _Grid(h, (step[0] * mx, step[1] * my), (0.0, 0.0), g)
    return _Grid(h, step, corner)  # geographic=False: degrees as plain units
