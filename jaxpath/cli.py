"""The ``jaxpath`` command line: ``plan`` and ``reproduce``.

``jaxpath plan`` plans a path on a generated terrain (the paper's hill terrain 2 by default)
or on a heightmap file, runs several seeds as one batch, keeps the best dense-feasible path
and writes the result, CSV tables and plots. Every :class:`~jaxpath.CostSettings` and
:class:`~jaxpath.GASettings` field is a flag (generated from the dataclasses, so new
settings appear automatically), and a TOML file can hold any of them::

    jaxpath plan                                   # default terrain, safe mode
    jaxpath plan --mode paper                      # the paper's steady-state GA
    jaxpath plan --terrain midpoint --seeds 8 --generations 500
    jaxpath plan --terrain dem.npz --source 10 10 --destination 300 200 --d-max 60
    jaxpath plan --config plan.toml --population 100   # flags override the file
    jaxpath plan --dry-run                         # print the effective settings as TOML

The modes are :data:`jaxpath.presets.MODES` (``safe``, the default, and ``paper``), the
default problem :func:`jaxpath.presets.default_setup`; ``plan --help`` shows each
setting's default in both modes. Flags are never abbreviated (``--gen`` is not
``--generations``).

A config file has up to three tables, ``[plan]`` (the non-settings options below, with
underscores: ``terrain_seed``, ``seeds``, ...), ``[cost]`` and ``[ga]`` (field names of the
two dataclasses); ``"none"`` stands for ``None``; paths are relative to the current folder.
``plan.toml`` in the output folder is such a file, with the values that were used (a terrain
file by its absolute path).

Errors in the arguments, the config file or the terrain file print one line,
``jaxpath: error: ...`` (for an unknown flag, naming the command's ``--help``), on stderr
and exit with status 2.

The benchmarks are not a command: ``python scripts/bench.py --help``.

``plan`` and ``reproduce`` keep JAX's persistent compilation cache in
``~/.cache/jaxpath/xla`` (``$JAXPATH_CACHE_DIR``; empty turns it off; see
:func:`jaxpath.backend.use_cache`), so a repeated plan loads its programs.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import functools
import io
import math
import os
import re
import sys
import types
import typing
import warnings
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

__all__ = ["ArgumentParser", "best_run", "main"]

PROG = "jaxpath"

class CLIError(Exception):
    """A user error: printed as one ``jaxpath: error: ...`` line, exit status 2."""


def _one_line(message: str) -> str:
    return " ".join(str(message).split())


class ArgumentParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one ``jaxpath: error: ...`` line (status 2)
    and which never takes an abbreviation of a flag for the flag (``allow_abbrev=False``)."""

    def __init__(self, *args: Any, allow_abbrev: bool = False, **kwargs: Any) -> None:
        super().__init__(*args, allow_abbrev=allow_abbrev, **kwargs)

    def error(self, message: str) -> typing.NoReturn:
        self.exit(2, f"{PROG}: error: {_one_line(message)} (see '{self.prog} --help')\n")


class _CommandParser(ArgumentParser):
    """A subcommand's parser: it reports its own unknown arguments, so that the message
    names its ``--help`` (not the top-level one) and a close flag."""

    def parse_known_args(self, args=None, namespace=None):
        ns, extras = super().parse_known_args(args, namespace)
        if extras:
            self.error(f"unrecognized arguments: {' '.join(extras)}{self._suggest(extras)}")
        return ns, extras

    def _suggest(self, extras: Sequence[str]) -> str:
        import difflib

        flags = [f for a in self._actions for f in a.option_strings if f.startswith("--")]
        hints = []
        for token in extras:
            if not token.startswith("--"):
                continue
            name = token.split("=", 1)[0]
            close = ([f for f in flags if f.startswith(name)][:3]  # what it abbreviates
                     or difflib.get_close_matches(name, flags, n=1, cutoff=0.75))
            if close:
                hints.append(f"{name}: did you mean {' or '.join(close)}?")
        return f" ({'; '.join(hints)})" if hints else ""


class _HelpFormatter(argparse.HelpFormatter):
    """Wraps the description and epilog paragraph by paragraph (blank lines kept)."""

    def __init__(self, prog: str) -> None:
        super().__init__(prog, max_help_position=30, width=min(100, _terminal_width()))

    def _fill_text(self, text: str, width: int, indent: str) -> str:
        return "\n\n".join(
            par if par.startswith("  ") else super(_HelpFormatter, self)._fill_text(
                par, width, indent)
            for par in text.split("\n\n"))

    def _format_args(self, action: argparse.Action, default_metavar: str) -> str:
        if action.nargs == "+" and isinstance(action.metavar, str) and " " in action.metavar:
            return action.metavar  # e.g. "X Y [Z]": the count is checked after parsing
        return super()._format_args(action, default_metavar)


def _terminal_width() -> int:
    try:
        return os.get_terminal_size().columns
    except OSError:
        return 100


# ------------------------------------------------------------------ settings <-> flags


@dataclasses.dataclass(frozen=True)
class _Field:
    """One settings field exposed as a flag and a TOML key."""

    section: str  # "cost" or "ga"
    name: str
    flags: tuple[str, ...]
    parse: Callable[[Any], Any]  # a TOML value or a flag's parsed value -> the field's value
    kwargs: dict[str, Any]  # add_argument keyword arguments (type, nargs, choices, ...)
    default: Any
    doc: str

    @property
    def dest(self) -> str:
        return f"{self.section}__{self.name}"


#: Extra (preferred) flag spellings for some fields.
_ALIASES = {"min_angle_deg": ("--min-angle",)}
_NONE = ("none", "None", "null")


def _attribute_docs(cls: type) -> dict[str, str]:
    """``{field: text}`` from the ``Attributes:`` section of a Google-style docstring."""
    doc = cls.__doc__ or ""
    out: dict[str, str] = {}
    lines = doc.splitlines()
    try:
        start = next(i for i, ln in enumerate(lines) if ln.strip() == "Attributes:")
    except StopIteration:
        return out
    indent = None
    names: list[str] = []
    for ln in lines[start + 1 :]:
        if not ln.strip():
            if names:
                continue
            break
        ind = len(ln) - len(ln.lstrip())
        if indent is None:
            indent = ind
        if ind < indent:
            break
        m = re.match(r"^([\w, ]+?):\s+(.*)$", ln.strip()) if ind == indent else None
        if m and all(n.strip().isidentifier() for n in m.group(1).split(",")):
            names = [n.strip() for n in m.group(1).split(",")]
            for n in names:
                out[n] = m.group(2)
        elif names:
            for n in names:
                out[n] += " " + ln.strip()
    return {k: _clean_doc(v) for k, v in out.items()}


def _clean_doc(text: str) -> str:
    text = re.sub(r":\w+:`~?([^`]+)`", r"\1", text)  # :data:`X` -> X
    text = text.replace("``", "")
    return text.replace("%", "%%")


def _number(kind: type) -> Callable[[Any], Any]:
    def parse(v: Any) -> Any:
        if isinstance(v, bool):
            raise ValueError(f"expected a number, got {v!r}")
        if kind is int:
            if isinstance(v, float) and v.is_integer():
                return int(v)
            if isinstance(v, str):
                return int(v.strip())
            if not isinstance(v, int):
                raise ValueError(f"expected an integer, got {v!r}")
            return v
        if isinstance(v, str):
            return float(v)
        if not isinstance(v, (int, float)):
            raise ValueError(f"expected a number, got {v!r}")
        return float(v)

    parse.__name__ = kind.__name__  # argparse names the type in its messages
    return parse


def _boolean(v: Any) -> bool:
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "yes", "1", "false", "no", "0"):
        return v.lower() in ("true", "yes", "1")
    raise ValueError(f"expected true or false, got {v!r}")


_boolean.__name__ = "boolean"


def _optional(inner: Callable[[Any], Any]) -> Callable[[Any], Any]:
    def parse(v: Any) -> Any:
        if v is None or (isinstance(v, str) and v in _NONE):
            return None
        return inner(v)

    parse.__name__ = getattr(inner, "__name__", "value")
    return parse


def _choice(choices: Sequence[Any]) -> Callable[[Any], Any]:
    def parse(v: Any) -> Any:
        if v not in choices:
            raise ValueError(f"invalid choice {v!r} (choose from {', '.join(map(str, choices))})")
        return v

    return parse


def _field_spec(section: str, f: dataclasses.Field, hint: Any, doc: str) -> _Field:
    """How one dataclass field is parsed (flag and TOML) and shown in ``--help``."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    optional = False
    if origin in (typing.Union, types.UnionType) and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        optional = True
        hint = rest[0] if len(rest) == 1 else str
        origin, args = typing.get_origin(hint), typing.get_args(hint)
    kwargs: dict[str, Any] = {}
    if origin is typing.Literal:
        choices = list(args)
        parse = _choice(choices)
        if optional:
            kwargs["metavar"] = "{" + ",".join(map(str, [*choices, "none"])) + "}"
        else:  # argparse checks the choice (and lists them in its message)
            kwargs["choices"] = choices
            kwargs["type"] = type(choices[0]) if choices else str
    elif hint is bool:
        parse = _boolean
        kwargs["type"] = _boolean
        kwargs["metavar"] = "{true,false}"
    elif hint in (int, float):
        parse = _number(hint)
        kwargs["metavar"] = hint.__name__.upper()
    elif origin is tuple:
        item = args[0] if args else float
        n = len(args) if args and args[-1] is not Ellipsis else None
        one = _number(item) if item in (int, float) else (lambda v: v)

        def parse(v: Any, one=one, n=n) -> tuple:
            if isinstance(v, (str, bytes)) or not isinstance(v, Sequence):
                raise ValueError(f"expected a list of {n or 'some'} values, got {v!r}")
            if n is not None and len(v) != n:
                raise ValueError(f"expected {n} values, got {len(v)}")
            return tuple(one(x) for x in v)

        kwargs["nargs"] = n if n is not None else "+"
        kwargs["type"] = one
        kwargs["metavar"] = getattr(item, "__name__", "V").upper()
    else:
        parse = str
        kwargs["metavar"] = "VALUE"
    if optional:
        parse = _optional(parse)
    if "type" not in kwargs:
        kwargs["type"] = parse
    elif optional:
        kwargs["type"] = _optional(kwargs["type"])
    flags = (*_ALIASES.get(f.name, ()), "--" + f.name.replace("_", "-"))
    default = f.default if f.default is not dataclasses.MISSING else None
    return _Field(section, f.name, flags, parse, kwargs, default, _without_defaults(doc))


def _without_defaults(doc: str) -> str:
    """A settings field's docstring without the library's defaults ("(default 0 = the
    paper)", '("update")'): ``--help`` states the defaults of the modes instead."""
    doc = re.sub(r"\(default[^;()]*;\s*", "(", doc)  # "(default 5..16; static)" -> "(static)"
    doc = re.sub(r"\(default,\s*", "(", doc)  # '"weighted" (default, the paper: ...)'
    doc = re.sub(r"\s*\((?:default\b[^()]*|\"[a-z_]+\")\)", "", doc)
    return doc


def settings_fields() -> list[_Field]:
    """One :class:`_Field` per CostSettings and GASettings field, in declaration order."""
    from jaxpath.costs import CostSettings
    from jaxpath.ga import GASettings

    out: list[_Field] = []
    for section, cls in (("cost", CostSettings), ("ga", GASettings)):
        hints = typing.get_type_hints(cls)
        docs = _attribute_docs(cls)
        for f in dataclasses.fields(cls):
            if not f.init or f.name == "extra_terms":  # terms are code: the Python API's
                continue
            out.append(_field_spec(section, f, hints.get(f.name, str), docs.get(f.name, "")))
    return out


# ---------------------------------------------------------------------------- plan options


@dataclasses.dataclass(frozen=True)
class _Option:
    """A non-settings ``plan`` option: a flag and a ``[plan]`` TOML key."""

    name: str
    flags: tuple[str, ...]
    parse: Callable[[Any], Any]
    help: str
    kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)


def _station_option(v: Any) -> tuple[float, float, float]:
    if isinstance(v, (str, bytes)) or not isinstance(v, Sequence) or len(v) != 3:
        raise ValueError(f"expected 3 numbers (x y height), got {v!r}")
    return tuple(_number(float)(x) for x in v)


def _export_path(v: Any) -> str:
    from jaxpath.export import FORMATS

    if Path(str(v)).suffix.lower() not in FORMATS:
        raise _RangeError(f"{v!r}: the extension must be one of {', '.join(FORMATS)}")
    return str(v)


def _lonlat(v: Any) -> tuple[float, ...]:
    if isinstance(v, (str, bytes)) or not isinstance(v, Sequence) or len(v) not in (2, 3):
        raise ValueError(f"expected 2 or 3 numbers (lat lon [alt]), got {v!r}")
    out = tuple(_number(float)(x) for x in v)
    if not -90.0 <= out[0] <= 90.0:
        raise ValueError(f"latitude {out[0]:g} must lie in [-90, 90] degrees "
                         "(the order is LAT LON)")
    return out


def _point(v: Any) -> tuple[float, ...]:
    if isinstance(v, (str, bytes)) or not isinstance(v, Sequence) or len(v) not in (2, 3):
        raise ValueError(f"expected 2 or 3 numbers (x y [z]), got {v!r}")
    return tuple(_number(float)(x) for x in v)


class _RangeError(ValueError, argparse.ArgumentTypeError):
    """A value of the right type out of its range: argparse prints this message (not
    "invalid int value"), and a config file's check catches it as a ValueError."""


def _positive_int(v: Any) -> int:
    n = _number(int)(v)
    if n < 1:
        raise _RangeError(f"must be an integer >= 1, got {n}")
    return n


def _nonneg_int(v: Any) -> int:
    n = _number(int)(v)
    if n < 0:
        raise _RangeError(f"must be an integer >= 0, got {n}")
    return n


#: ``--mode`` names: :data:`jaxpath.presets.MODES`, safe first (the default).
MODE_NAMES = ("safe", "paper")
#: Earlier names of the modes, still read (e.g. from an older ``plan.toml``).
_MODE_ALIASES = {"vectorised": "safe"}


def _mode(v: Any) -> str:
    v = _MODE_ALIASES.get(v, v)
    if v not in MODE_NAMES:
        raise _RangeError(f"must be one of {', '.join(MODE_NAMES)}, got {v!r}")
    return str(v)


def _mode_help() -> str:
    from jaxpath.polish import PASSES_BAND
    from jaxpath.presets import DEFAULT_MODE, SAFE_COST, SAFE_GA

    g, c = SAFE_GA, SAFE_COST
    default = {m: " (the default)" if m == DEFAULT_MODE else "" for m in MODE_NAMES}
    return (f"'safe'{default['safe']}: jaxpath.presets.SAFE_COST and SAFE_GA, "
            f"{g.offspring_pairs} offspring pairs a generation in {g.islands} islands, "
            f"{g.strategy} at mutation rate "
            f"{g.mutation_rate} with smooth rate {g.smooth_rate}, {g.ranking} ranking, a "
            f"{c.margin} margin inside the band (a tenth of the band on terrain files), curve "
            f"samples at most {c.max_step_cells:g} cells apart and the band's floor over the "
            "ground at each, each run's best path polished "
            f"({len(PASSES_BAND)} passes of {g.polish_steps} steps); or "
            f"'paper'{default['paper']}: "
            "jaxpath.presets.PAPER_COST and PAPER_GA, the paper's steady-state GA (the "
            "library's defaults). The terrain's setup, the config and the settings flags "
            "override either; the settings below show both modes' defaults")


_positive_int.__name__ = "int"
_nonneg_int.__name__ = "int"


def _plan_options() -> list[_Option]:
    from jaxpath.presets import paper_setup

    return [
        _Option("terrain", ("--terrain",), str,
                "'hill' (default: the paper's terrain 2), 'midpoint' (terrain 1) or a "
                "heightmap file (.npy, .npz, .png/.jpg/.bmp, GeoTIFF .tif/.tiff, SRTM .hgt, "
                ".asc) read with jaxpath.terrain.read", {"metavar": "hill|midpoint|PATH"}),
        _Option("terrain_seed", ("--terrain-seed",), _nonneg_int,
                "seed of a generated terrain (default: the paper setup's, "
                + ", ".join(f"{paper_setup(k).seed} for {k}" for k in _GENERATED) + ")",
                {"metavar": "INT"}),
        _Option("size", ("--size",), _positive_int,
                "grid points per side of a generated terrain (default 128; midpoint needs "
                "2^N or 2^N + 1). Hill radii scale with size / 128, so the landscape keeps "
                "its shape", {"metavar": "INT"}),
        _Option("height_range", ("--height-range",), _number(float),
                "highest point of a generated terrain (default: the paper setup's, 100)",
                {"metavar": "FLOAT"}),
        _Option("spacing", ("--spacing",), _number(float),
                "grid spacing of the terrain, world units per cell (default 1 for generated "
                "terrains; a file's own spacing for files)", {"metavar": "FLOAT"}),
        _Option("height_scale", ("--height-scale",), _number(float),
                "multiply a terrain file's heights by this (default 1)", {"metavar": "FLOAT"}),
        _Option("source", ("--source",), _point,
                "source point in world units; Z defaults to --altitude above the ground "
                "(default: 2 cells in from the south-west corner)",
                {"nargs": "+", "type": float, "metavar": "X Y [Z]"}),
        _Option("destination", ("--destination",), _point,
                "destination point, as --source (default: 2 cells in from the north-east "
                "corner)", {"nargs": "+", "type": float, "metavar": "X Y [Z]"}),
        _Option("source_lonlat", ("--from",), _lonlat,
                "source as latitude and longitude (degrees, WGS 84) on a georeferenced "
                "terrain; ALT in metres above mean sea level, default --altitude above the "
                "ground. Instead of --source",
                {"nargs": "+", "type": float, "metavar": "LAT LON [ALT]"}),
        _Option("destination_lonlat", ("--to",), _lonlat,
                "destination as latitude and longitude, as --from. Instead of --destination",
                {"nargs": "+", "type": float, "metavar": "LAT LON [ALT]"}),
        _Option("corridor", ("--corridor",), _number(float),
                "plan on the part of the terrain within this distance of the endpoints' "
                "bounding box (terrain units, metres on a georeferenced DEM; default: the "
                "whole terrain): a short mission on a large DEM copies, reduces and "
                "certifies less", {"metavar": "M"}),
        _Option("altitude", ("--altitude",), _number(float),
                "height above the ground of an endpoint given without Z (default: the band's "
                "middle, (d_min + d_max) / 2, on a terrain file; 15 on a generated one)",
                {"metavar": "FLOAT"}),
        _Option("mode", ("--mode",), _mode, _mode_help(), {"metavar": "safe|paper"}),
        _Option("zones", ("--zones",), str,
                "no-fly zones from a GeoJSON file, a hard constraint certified over the whole "
                "curve: Point features with a 'radius' property (metres) are cylinders, "
                "Polygons prisms; optional 'floor' and 'ceiling' properties in metres above "
                "mean sea level; lon/lat on a georeferenced terrain, the terrain's x, y "
                "otherwise (jaxpath.zones.read_geojson)", {"metavar": "FILE.geojson"}),
        _Option("zone_buffer", ("--zone-buffer",), _number(float),
                "how far outside the zones the GA keeps, metres (default: the band margin); "
                "the certificate checks the zones as they are", {"metavar": "M"}),
        _Option("station", ("--station",), _station_option,
                "a ground station at X Y (the frame of --source) with its antenna HEIGHT "
                "metres above the ground; the path keeps in its line of sight, a hard "
                "constraint certified over the whole curve (jaxpath.costs.sight); "
                "repeatable: in sight of any one station is enough",
                {"action": "append", "nargs": 3, "type": float,
                 "metavar": ("X", "Y", "HEIGHT")}),
        _Option("stations", ("--stations",), str,
                "ground stations from a GeoJSON file: Point features with optional "
                "'height' (antenna, metres above the ground, default 2) and 'range' (metres) "
                "properties; lon/lat on a georeferenced terrain (jaxpath.stations)",
                {"metavar": "FILE.geojson"}),
        _Option("sight", ("--sight",), _choice(("hard", "soft")),
                "line of sight as a hard constraint (default) or a soft objective weighed "
                "by --sight-weight", {"metavar": "hard|soft"}),
        _Option("sight_weight", ("--sight-weight",), _number(float),
                "weight of the line-of-sight term (default 1)", {"metavar": "W"}),
        _Option("sweep", ("--sweep",), str,
                "sweep a target area: GeoJSON Polygon features (lon/lat on a georeferenced "
                "terrain), the share of its cells no sample sees is an objective "
                "(jaxpath.costs.coverage); the GA starts from a terrain-following "
                "lawn-mower path (jaxpath.sweep.lawnmower); needs --footprint",
                {"metavar": "FILE.geojson"}),
        _Option("footprint", ("--footprint",), _number(float),
                "the sensor's ground radius for --sweep, metres (terrain units)",
                {"metavar": "M"}),
        _Option("coverage", ("--coverage",), _number(float),
                "the share of the area a sweep must see to be done (default 0.95)",
                {"metavar": "SHARE"}),
        _Option("coverage_weight", ("--coverage-weight",), _number(float),
                "weight of the coverage objective (default 4: coverage before length)",
                {"metavar": "W"}),
        _Option("min_turn_radius", ("--min-turn-radius",), _optional(_number(float)),
                "smallest turn radius the aircraft flies, metres (terrain units): a hard "
                "constraint on the curve's curvature at every sample (default none; "
                "jaxpath.costs.limits.TurnRadius)", {"metavar": "M"}),
        _Option("max_climb", ("--max-climb",), _optional(_number(float)),
                "steepest climb and descent angle, degrees in (0, 90): a hard constraint "
                "on the curve's flight-path angle at every sample (default none; "
                "jaxpath.costs.limits.Climb)", {"metavar": "DEG"}),
        _Option("seed_path", ("--seed-path",), _boolean,
                "put terrain-following paths into the runs' initial populations, each "
                "starting an island in turn: along the straight line (with zones, the "
                "detours round them on either side that are not much longer than the "
                "shortest) and along the ground's two shortest ways apart, where no "
                "longer (jaxpath.presets.seed_paths; default on in the safe mode; "
                "--no-seed-path turns it off)",
                {"action": argparse.BooleanOptionalAction}),
        _Option("seeds", ("--seeds",), _positive_int,
                "independent runs, batched as one program; the best dense-feasible path is "
                "kept (default 4)", {"metavar": "N"}),
        _Option("first_seed", ("--first-seed",), _nonneg_int,
                "seeds are first_seed .. first_seed + N - 1 (default 0)", {"metavar": "INT"}),
        _Option("chunk", ("--chunk",), _positive_int,
                "generations per compiled chunk; progress is printed after each (default: "
                "about a tenth of the generations; all of them with --no-progress)",
                {"metavar": "INT"}),
        _Option("out", ("--out",), str, "output folder (default out/plan)", {"metavar": "DIR"}),
        _Option("export", ("--export",), _export_path,
                "also write the safe path as waypoints an autopilot loads, the format from "
                "the extension: .waypoints (QGroundControl WPL 110), .plan (QGroundControl, "
                "zones as its geofence), .geojson (LineString lon, lat, alt); repeatable; "
                "FILE is relative to the current folder, not --out; needs a georeferenced "
                "terrain. The straight legs between waypoints are "
                "checked exactly against the band",
                {"action": "append", "metavar": "FILE"}),
        _Option("export_altitude", ("--export-altitude",), _choice(("msl", "terrain")),
                "altitudes in the exported files: msl (metres above mean sea level, MAVLink "
                "frame 0; default) or terrain (above this DEM's ground, frame 10)",
                {"metavar": "msl|terrain"}),
        _Option("max_deviation", ("--max-deviation",), _number(float),
                "largest distance of the curve from the exported legs, metres (default a "
                "tenth of the band's width)", {"metavar": "M"}),
        _Option("progress", ("--progress",), _boolean,
                "print progress per chunk on stderr (default on; --no-progress turns it off)",
                {"action": argparse.BooleanOptionalAction}),
    ]


_PLAN_DEFAULTS: dict[str, Any] = {
    "terrain": "hill", "terrain_seed": None, "size": None, "height_range": None,
    "spacing": None, "height_scale": 1.0, "source": None, "destination": None,
    "source_lonlat": None, "destination_lonlat": None, "corridor": None,
    "altitude": None, "mode": "safe", "zones": None, "zone_buffer": None,
    "station": None, "stations": None, "sight": "hard", "sight_weight": 1.0,
    "sweep": None, "footprint": None, "coverage": 0.95, "coverage_weight": 4.0,
    "min_turn_radius": None, "max_climb": None,
    "seed_path": None, "seeds": 4, "first_seed": 0, "chunk": None,
    "out": "out/plan", "export": None, "export_altitude": "msl", "max_deviation": None,
    "progress": True,
}


# ------------------------------------------------------------------------------- the problem


def _plan_setup(plan: dict[str, Any]):
    """The :func:`jaxpath.presets.default_setup` the ``[plan]`` options describe."""
    from jaxpath.presets import default_setup

    terrain = plan["terrain"]
    if terrain not in _GENERATED:
        given = [f"--{k.replace('_', '-')}" for k in ("size", "terrain_seed", "height_range")
                 if plan[k] is not None]
        if given:
            raise CLIError(f"{', '.join(given)} {'applies' if len(given) == 1 else 'apply'} "
                           f"to generated terrains "
                           f"({', '.join(_GENERATED)}), not to the file {terrain}")
    return default_setup(
        terrain, size=plan["size"], seed=plan["terrain_seed"],
        height_range=plan["height_range"], spacing=plan["spacing"],
        height_scale=plan["height_scale"], altitude=plan["altitude"],
    )


_GENERATED = ("hill", "midpoint")


def _endpoint(name: str, given: Sequence[float] | None, default: tuple[float, float, float],
              terrain, altitude: float) -> tuple[float, float, float]:
    if given is None:
        given = default[:2]  # the setup's corner, at this altitude
    if len(given) not in (2, 3) or not all(math.isfinite(v) for v in given):
        raise CLIError(f"--{name} needs 2 or 3 finite numbers (X Y [Z]), got {list(given)}")
    x, y = float(given[0]), float(given[1])
    if not terrain.contains(x, y):
        x0, x1, y0, y1 = terrain.extent
        raise CLIError(f"{name}=({x:g}, {y:g}) lies outside the terrain (x in [{x0:g}, "
                       f"{x1:g}], y in [{y0:g}, {y1:g}])")
    ground = float(terrain.height(x, y))
    z = float(given[2]) if len(given) == 3 else ground + altitude
    if z <= ground:
        raise CLIError(f"{name}=({x:g}, {y:g}, {z:g}) is not above the ground (height "
                       f"{ground:.3f} there)")
    return (x, y, z)


def _read_zones(plan: dict[str, Any], setup, source, destination) -> list[Any]:
    """``--zones``: the file's zones in the planning frame; an endpoint inside one is an
    error."""
    if plan["zones"] is None:
        return []
    import numpy as np

    from jaxpath.zones import point_distances, read_geojson

    try:
        zones = read_geojson(plan["zones"], setup.georef)
    except FileNotFoundError:
        raise CLIError(f"--zones: file not found: {plan['zones']}") from None
    except (OSError, ValueError) as e:
        raise CLIError(f"--zones: {e}") from None
    if not zones:
        raise CLIError(f"--zones: {plan['zones']} holds no zone")
    x0, x1, y0, y1 = setup.terrain.extent
    for i, z in enumerate(zones):  # a zone off the terrain is a mistake in the file
        r = getattr(z, "radius", 0.0)
        v = np.asarray([z.centre] if hasattr(z, "radius") else z.vertices, np.float64)
        (lx, ly), (hx, hy) = v.min(axis=0) - r, v.max(axis=0) + r
        if hx < x0 or lx > x1 or hy < y0 or ly > y1:
            raise CLIError(f"no-fly zone {i + 1} of {plan['zones']} lies outside the terrain: "
                           f"{_zone_text(z, setup.georef)}")
    d = point_distances([source, destination], zones)  # (2, Z)
    for row, name in zip(d, ("source", "destination"), strict=True):
        if (row <= 0).any():
            i = int(np.argmax(row <= 0))
            raise CLIError(f"the {name} lies inside no-fly zone {i + 1} of {plan['zones']}: "
                           f"{_zone_text(zones[i], setup.georef)}")
    return zones


def _check_endpoints_in_band(terrain, source, destination, cs, metres: bool) -> None:
    """A CLIError when an endpoint flies outside the clearance band: no path from it can be
    safe, so refuse before any compiled work (the library only warns)."""
    from jaxpath.planner import endpoints_outside_band

    unit = " m" if metres else ""
    outside = endpoints_outside_band(terrain, source, destination, cs)
    if outside:
        name, above = outside[0]
        raise CLIError(
            f"the {name} flies {above:.4g}{unit} above the ground, outside the clearance "
            f"band [{cs.d_min:g}, {cs.d_max:g}]{unit} (--d-min, --d-max): no path from it "
            "can be safe; give it an altitude in the band (--altitude, or Z/ALT) or widen "
            "the band")


def _zone_text(zone, georef) -> str:
    """A zone as a user reads it: its name, shape and place (lat/lon where georeferenced)."""
    def at(x: float, y: float) -> str:
        if georef is None:
            return f"({x:g}, {y:g})"
        lon, lat = (float(v) for v in georef.to_lonlat(x, y))
        return f"lat {lat:.6f}, lon {lon:.6f}"

    unit = " m" if georef is not None else ""
    if hasattr(zone, "radius"):
        shape = f"a cylinder of radius {zone.radius:g}{unit} centred at {at(*zone.centre)}"
    else:
        shape = f"a prism of {len(zone.vertices)} vertices, the first at {at(*zone.vertices[0])}"
    heights = "".join(f", {k} {v:g}{unit}" for k, v in (("floor", zone.floor),
                                                         ("ceiling", zone.ceiling))
                      if v is not None)
    return (f"'{zone.name}', " if zone.name else "") + shape + heights


def _read_stations(plan: dict[str, Any], setup, terrain) -> list[Any]:
    """``--station`` and ``--stations``: the ground stations in the planning frame."""
    from jaxpath.stations import Station, read_geojson

    out = []
    try:
        for i, st in enumerate(plan["station"] or []):
            st = _station_option(st)
            out.append(Station((st[0], st[1]), height=st[2], name=f"station {i + 1}"))
        if plan["stations"] is not None:
            out += read_geojson(plan["stations"], setup.georef)
    except FileNotFoundError:
        raise CLIError(f"--stations: file not found: {plan['stations']}") from None
    except (OSError, ValueError) as e:
        raise CLIError(f"--station/--stations: {e}") from None
    for st in out:
        if not terrain.contains(*st.position):
            x0, x1, y0, y1 = terrain.extent
            raise CLIError(f"{st.name or 'a station'} at ({st.position[0]:g}, "
                           f"{st.position[1]:g}) lies outside the terrain (x in [{x0:g}, "
                           f"{x1:g}], y in [{y0:g}, {y1:g}])")
    return out


def _read_sweep(plan: dict[str, Any], setup, terrain, source, destination, altitude):
    """``--sweep``: the coverage term and the lawn-mower path that seeds the GA, or None."""
    if plan["sweep"] is None:
        for key in ("footprint",):
            if plan[key] is not None:
                raise CLIError(f"--{key} applies to a sweep: give --sweep FILE.geojson")
        return None
    from jaxpath.costs.coverage import Coverage
    from jaxpath.sweep import area_from_geojson, lawnmower

    fp = plan["footprint"]
    if fp is None or not (math.isfinite(fp) and fp > 0):
        raise CLIError(f"--sweep needs --footprint M > 0 (the sensor's ground radius), got {fp}")
    if not 0 < plan["coverage"] <= 1:
        raise CLIError(f"--coverage must lie in (0, 1], got {plan['coverage']}")
    if not (math.isfinite(plan["coverage_weight"]) and plan["coverage_weight"] >= 0):
        raise CLIError(f"--coverage-weight must be a finite number >= 0, got "
                       f"{plan['coverage_weight']}")
    try:
        area = area_from_geojson(plan["sweep"], terrain, setup.georef)
    except FileNotFoundError:
        raise CLIError(f"--sweep: file not found: {plan['sweep']}") from None
    except (OSError, ValueError) as e:
        raise CLIError(f"--sweep: {e}") from None
    lanes, _ = lawnmower(area, terrain, fp, altitude, source=source, destination=destination)
    term = Coverage(area=area, footprint=fp, weight=plan["coverage_weight"],
                    target=plan["coverage"])
    return term, lanes


def _limit_terms(plan: dict[str, Any]) -> tuple[Any, ...]:
    """The flight-limit terms ``--min-turn-radius`` and ``--max-climb`` ask for."""
    from jaxpath.costs.limits import Climb, TurnRadius

    terms: list[Any] = []
    for key, flag, make in (("min_turn_radius", "--min-turn-radius",
                             lambda v: TurnRadius(min_radius=v)),
                            ("max_climb", "--max-climb", lambda v: Climb(max_climb_deg=v))):
        if plan[key] is None:
            continue
        try:
            t = make(plan[key])
            t.check()
        except ValueError as e:
            raise CLIError(f"{flag}: {e}") from None
        terms.append(t)
    return tuple(terms)


def _from_lonlat(flag: str, given: Sequence[float], setup) -> tuple[float, ...]:
    """``(x, y[, z])`` in the planning frame of ``--from``/``--to``'s ``LAT LON [ALT]``."""
    if setup.georef is None:
        raise CLIError(f"{flag} needs a georeferenced terrain (a GeoTIFF or .hgt with a "
                       "coordinate system, or an .npz with longitudes and latitudes); "
                       f"{setup.title or 'this terrain'} has none: give --source/--destination "
                       "in its own x, y")
    lat, lon = given[0], given[1]
    x, y = (float(v) for v in setup.georef.from_lonlat(lon, lat))
    if not setup.terrain.contains(x, y):
        lon_lo, lon_hi, lat_lo, lat_hi = setup.georef.lonlat_bounds(setup.terrain.extent)
        across = " across the antimeridian" if lon_lo > lon_hi else ""
        raise CLIError(f"{flag} {lat:g} {lon:g} lies outside the terrain (lat in "
                       f"[{lat_lo:.5f}, {lat_hi:.5f}], lon in [{lon_lo:.5f}, {lon_hi:.5f}]"
                       f"{across})")
    return (x, y) if len(given) == 2 else (x, y, float(given[2]))


# ------------------------------------------------------------------------------- TOML


def read_config(path: str | Path, fields: list[_Field]) -> dict[str, dict[str, Any]]:
    """``{"plan": {...}, "cost": {...}, "ga": {...}}`` from a TOML file, values parsed."""
    import tomllib

    p = Path(path)
    try:
        raw = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CLIError(f"config file not found: {p}") from None
    except tomllib.TOMLDecodeError as e:
        raise CLIError(f"{p}: invalid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise CLIError(f"{p}: cannot read the config file: {e}") from None
    by_section: dict[str, dict[str, Callable]] = {
        "plan": {o.name: _each(o.parse) if o.kwargs.get("action") == "append" else o.parse
                 for o in _plan_options()},
        "cost": {f.name: f.parse for f in fields if f.section == "cost"},
        "ga": {f.name: f.parse for f in fields if f.section == "ga"},
    }
    out: dict[str, dict[str, Any]] = {"plan": {}, "cost": {}, "ga": {}}
    for section, table in raw.items():
        if section not in by_section:
            raise CLIError(f"{p}: unknown table [{section}] (expected [plan], [cost], [ga])"
                           if isinstance(table, dict) else
                           f"{p}: key {section!r} outside a table (expected [plan], [cost], "
                           "[ga])")
        if not isinstance(table, dict):
            raise CLIError(f"{p}: {section} must be a table ([{section}])")
        for key, value in table.items():
            parse = by_section[section].get(key)
            if parse is None:
                known = ", ".join(by_section[section])
                raise CLIError(f"{p}: unknown key {key!r} in [{section}] (known: {known})")
            try:
                out[section][key] = parse(value)
            except (ValueError, TypeError) as e:
                raise CLIError(f"{p}: [{section}] {key} = {value!r}: {e}") from None
    return out


def _each(parse: Callable[[Any], Any]) -> Callable[[Any], list]:
    """The ``[plan]`` parser of a repeatable flag: a list of values, each parsed (one value
    alone is taken as a list of one)."""
    def parse_all(v: Any) -> list:
        one = isinstance(v, str) or (isinstance(v, list) and v
                                     and not any(isinstance(x, (list, tuple)) for x in v)
                                     and not all(isinstance(x, str) for x in v))
        return [parse(x) for x in ([v] if one or not isinstance(v, list) else v)]

    return parse_all


def _toml_value(v: Any) -> str:
    if v is None:
        return '"none"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v) if not isinstance(v, float) or math.isfinite(v) else f'"{v}"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    s = str(v).replace("\\", "\\\\").replace('"', '\\"')
    return f'"{s}"'


def to_toml(sections: dict[str, dict[str, Any]]) -> str:
    """A TOML text of ``{table: {key: value}}`` (readable back by ``--config``)."""
    buf = io.StringIO()
    for name, table in sections.items():
        buf.write(f"[{name}]\n")
        for k, v in table.items():
            buf.write(f"{k} = {_toml_value(v)}\n")
        buf.write("\n")
    return buf.getvalue()


# ------------------------------------------------------------------------------- parsers


def _add_plan_arguments(p: argparse.ArgumentParser, fields: list[_Field]) -> None:
    g = p.add_argument_group("terrain and endpoints")
    mission = p.add_argument_group("mission: zones, line of sight, sweeping, flight limits")
    run = p.add_argument_group("runs, output and export")
    for o in _plan_options():
        group = g if o.name in ("terrain", "terrain_seed", "size", "height_range", "spacing",
                                "height_scale", "source", "destination", "source_lonlat",
                                "destination_lonlat", "corridor", "altitude") else (
            mission if o.name in ("zones", "zone_buffer", "station", "stations", "sight",
                                  "sight_weight", "sweep", "footprint", "coverage",
                                  "coverage_weight", "min_turn_radius", "max_climb")
            else run)
        kw = {"type": o.parse, **o.kwargs}
        if kw.get("action") not in (None, "append"):  # a switch takes no value to parse
            kw.pop("type", None)
        group.add_argument(*o.flags, dest=f"plan__{o.name}", help=o.help,
                           default=argparse.SUPPRESS, **kw)
    run.add_argument("--config", metavar="FILE.toml", default=None,
                     help="TOML file with [plan], [cost] and [ga] tables; flags override it")
    run.add_argument("--dry-run", action="store_true",
                     help="check everything, print the effective settings as TOML and exit")
    titles = {"cost": "cost settings (jaxpath.CostSettings)",
              "ga": "GA settings (jaxpath.GASettings)"}
    note = ("[default: ...] is --mode safe's value (the default mode) or, where the modes "
            "differ, 'safe X, paper Y' (jaxpath.presets.MODES); where a generated terrain's "
            "setup (jaxpath.presets.PAPER_SETUPS) sets a field, its value on each terrain. "
            "On a terrain file, samples, max_points and margin are sized to the mission "
            "(jaxpath.presets.fit_to_mission: samples about a cell apart, a control point "
            "per five cells, the margin a tenth of the band) unless given; --dry-run shows "
            "them.")
    groups = {s: p.add_argument_group(t, note) for s, t in titles.items()}
    for f in fields:
        doc = f.doc.rstrip(".") if f.doc else f.name
        groups[f.section].add_argument(
            *f.flags, dest=f.dest, default=argparse.SUPPRESS,
            help=f"{doc} [default: {_default_text(f.section, f.name)}]", **f.kwargs)


def _default_text(section: str, name: str) -> str:
    """A field's default as the help shows it: per mode where the modes differ, per terrain
    where a generated terrain's setup sets it (what ``plan`` would use, flags aside)."""
    from jaxpath.presets import DEFAULT_MODE, MODES

    order = [DEFAULT_MODE, *(m for m in MODES if m != DEFAULT_MODE)]
    by_mode = {m: getattr(MODES[m][0 if section == "cost" else 1], name) for m in order}
    if len({repr(v) for v in by_mode.values()}) == 1:
        base = _show(by_mode[DEFAULT_MODE])
    else:
        base = ", ".join(f"{m} {_show(v)}" for m, v in by_mode.items())
    changes = _setup_overrides().get((section, name), {})
    if not changes:
        return base
    where: dict[str, list[str]] = {}
    for kind in _GENERATED:
        label = f"the {kind} terrain" + (" (the default)" if kind == _PLAN_DEFAULTS["terrain"]
                                         else "")
        where.setdefault(_show(changes[kind]) if kind in changes else base, []).append(label)
    where.setdefault(base, []).append("terrain files")
    return "; ".join(f"{v} on {' and '.join(ws)}" for v, ws in where.items())


def _show(v: Any) -> str:
    if v is None:
        return "none"
    if isinstance(v, tuple):
        return " ".join(map(str, v))
    return str(v)


@functools.cache
def _setup_overrides() -> dict[tuple[str, str], dict[str, Any]]:
    """``{(section, field): {terrain kind: value}}`` of the generated terrains' setups
    (:data:`jaxpath.presets.PAPER_SETUPS`) where a value differs from a mode's."""
    from jaxpath.presets import MODES, paper_setup

    out: dict[tuple[str, str], dict[str, Any]] = {}
    for kind in _GENERATED:
        setup = paper_setup(kind)
        for section, changes in (("cost", setup.cost_overrides()), ("ga", setup.ga_changes())):
            for name, v in changes.items():
                modes = {getattr(m[0 if section == "cost" else 1], name) for m in MODES.values()}
                if modes != {v}:
                    out.setdefault((section, name), {})[kind] = v
    return out


def build_parser() -> ArgumentParser:
    """The ``jaxpath`` parser (subcommands ``plan`` and ``reproduce``)."""
    fields = settings_fields()
    parser = ArgumentParser(
        prog=PROG, formatter_class=_HelpFormatter,
        description="JAX-vectorised GA planning of 3-D UAV paths over terrain.",
        epilog="Run 'jaxpath COMMAND --help' for a command's options.",
    )
    from jaxpath import __version__

    parser.add_argument("--version", action="version", version=f"jaxpath {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_CommandParser)
    sub.required = True
    plan = sub.add_parser(
        "plan", help="plan a path and write the result, CSVs and plots",
        formatter_class=_HelpFormatter,
        description=(
            "Plan a 3-D path with the GA on a generated or loaded terrain. Runs --seeds seeds "
            "as one batch and keeps the best safe path (certified; else the best "
            "dense-feasible one; lowest cost; with "
            "population normalisation, whose costs do not compare across runs, the "
            "shortest). Writes, into --out: result.json + result.npz (every run, "
            "jaxpath.save_result), path.csv (control points), curve.csv (dense curve: u, x, "
            "y, z, ground, clearance, distance), path3d.png, profile.png, convergence.png and "
            "plan.toml (the settings used, reusable with --config).\n\n"
            "Exit status: 0 when a run's best path is safe (it passes the dense re-check and "
            "its clearance is certified inside the band over the whole curve, "
            "jaxpath.certify); "
            f"{NO_SAFE_PATH} when no run found one (every file is still written, with the "
            "verdict in result.json and 'NOT SAFE' in the plot titles); "
            f"{NOT_EXPORTED} when a safe path was found but --export could not write it; 2 "
            "for bad arguments.\n\n"
            "Defaults: the paper's terrain 2 (hill 128x128, jaxpath.presets.PAPER_SETUPS; "
            "jaxpath.presets.default_setup) and the settings of --mode (safe by default, "
            "or paper; jaxpath.presets.MODES) with the terrain setup's overrides (n_init "
            "and the band); precedence: mode < terrain setup < --config < flags. Endpoints "
            "given without Z fly --altitude above the ground. Errors print one line "
            "'jaxpath: error: ...' and exit 2."),
        epilog=(
            "examples:\n\n"
            "  jaxpath plan\n"
            "  jaxpath plan --terrain midpoint --seeds 8 --strategy threshold_insert_delete\n"
            "  jaxpath plan --terrain dem.npz --source 10 10 --destination 300 200 250\n"
            "  jaxpath plan --config my.toml --generations 200 --out out/my\n\n"
            "config file (TOML; keys are the options above with underscores, 'none' for "
            "None):\n\n"
            "  [plan]\n  terrain = \"hill\"\n  size = 128\n  seeds = 8\n"
            "  source = [2, 2]        # Z: --altitude above the ground\n\n"
            "  [cost]\n  d_min = 5.0\n  d_max = 30.0\n\n"
            "  [ga]\n  population = 200\n  strategy = \"update\"\n  mutation_rate = "
            "\"none\""),
    )
    _add_plan_arguments(plan, fields)
    rep = sub.add_parser(
        "reproduce", help="reproduce the paper's experiments (jaxpath.experiments)",
        formatter_class=_HelpFormatter,
        description="Run the paper's experiments (section 4: convergence, control points, "
                    "strategy tables, sample paths) with jaxpath.experiments.reproduce and "
                    "write its figures and tables.",
    )
    rep.add_argument("--out", default="out/reproduce", metavar="DIR",
                     help="output folder (default out/reproduce)")
    rep.add_argument("--quick", action="store_true",
                     help="small sizes: a smoke test in minutes, not the paper's numbers")
    rep.add_argument("--progress", action=argparse.BooleanOptionalAction, default=True,
                     help="print progress (default on)")
    return parser


# ------------------------------------------------------------------------------- plan


NO_SAFE_PATH = 3
"""``jaxpath plan``'s exit status when no run's best path is safe (certified)."""

NOT_EXPORTED = 4
"""``jaxpath plan``'s exit status when a safe path was found but ``--export`` could not
write it (the summary says why; the other files are written)."""


def _along(v: float, unit: str) -> str:
    """A distance along the path, in km from 1 km where ``unit`` is metres."""
    if unit == "m" and abs(v) >= 1000:
        return f"{v / 1000:.3g} km"
    return f"{v:.4g} {unit}".rstrip()


def failure_report(cs, result, best: int, unit: str = "") -> str:
    """One line naming each way run ``best``'s path fails (its certificate, its terms'
    certificates and its dense check, with the measured figure against the limit) and what
    would help. ``unit``: the terrain's length unit in the text ("m" on a georeferenced DEM,
    "" otherwise).

    Example: ``no safe path found: best run (seed 1) dips 10.2 m below the ground at 11.1 km
    along the path; turns at a radius of 395 m (--min-turn-radius 20000 m); try ...``
    """
    import numpy as np

    from jaxpath.costs.limits import Climb, TurnRadius, curvature, flight_path_angle

    c = result.certificate
    lo, hi, bound = c.clearance_min[best], c.clearance_max[best], c.bound[best]
    u = f" {unit}" if unit else ""
    faults: list[str] = []
    advice: list[str] = []
    more_points = f"more control points (--max-points, now {cs.max_points})"
    if lo <= 0:
        faults.append(f"dips {-lo:.4g}{u} below the ground at {_along(c.at_min[best], unit)} "
                      "along the path")
        advice += [more_points, "a larger --margin"]
    elif lo < cs.d_min:
        faults.append(f"comes within {lo:.4g}{u} of the ground (d_min {cs.d_min:g}) at "
                      f"{_along(c.at_min[best], unit)} along the path")
        advice += [more_points, "a smaller --d-min"]
    if hi > cs.d_max:
        faults.append(f"flies {hi - cs.d_max:.4g}{u} above the band (d_max {cs.d_max:g}) at "
                      f"{_along(c.at_max[best], unit)} along the path")
        advice += ["a wider band (--d-max)", more_points]
    if not faults and not c.certified[best] and c.checks[best]:
        faults.append(f"stays in the band at all {c.samples} checked samples, but between "
                      f"them its clearance is only certified within {bound:.3g}{u} of them "
                      f"({lo - bound:.4g} to {hi + bound:.4g})")
        advice += ["a larger --margin", "a wider band"]
    pts = result.best_points[best:best + 1]
    n = np.asarray(result.best_counts[best:best + 1])
    if not c.checks[best]:
        failed = [t.name for t in cs.terms() if t.constraint and hasattr(t, "certify")
                  and not t.certify(pts, n)[0]]
        faults.append(f"is not certified over its whole curve for "
                      f"{', '.join(failed) or 'its constraints'}")
        advice += ((["a larger --zone-buffer"] if "no_fly" in failed else [])
                   + (["another --station or a higher antenna"] if "sight" in failed else []))
    broken = {name for name, ok in zip(result.constraint_names, result.dense_satisfied[best],
                                       strict=True) if not ok}
    shapes = (cs.min_points, cs.max_points, result.dense_samples)
    for t in cs.terms():
        if t.name not in broken:
            continue
        if isinstance(t, TurnRadius):
            kappa = float(np.max(np.asarray(curvature(pts, n, *shapes))))
            turn = (f"turns at a radius of {1.0 / kappa:.4g}{u}" if math.isfinite(kappa)
                    else "stops and turns on the spot (stacked control points)")
            faults.append(f"{turn} (--min-turn-radius {t.min_radius:g}{u})")
            advice.append("a smaller --min-turn-radius")
        elif isinstance(t, Climb):
            gamma = np.degrees(np.asarray(flight_path_angle(pts, n, *shapes)))
            descent = t.max_climb_deg if t.max_descent_deg is None else t.max_descent_deg
            faults.append(f"climbs at up to {gamma.max():.3g} and descends at up to "
                          f"{-gamma.min():.3g} degrees (--max-climb {t.max_climb_deg:g}, "
                          f"descent {descent:g})")
            advice.append("a larger --max-climb")
        elif t.name == "turning":
            faults.append(f"turns more sharply than --min-angle {cs.min_angle_deg:g} allows")
            advice.append("a smaller --min-angle")
        elif t.name not in ("collision", "clearance") or not faults:
            faults.append(f"breaks {t.name} on the dense check")
    advice.append("more --generations")
    seed = int(result.seeds[best])
    return (f"no safe path found: best run (seed {seed}) {'; '.join(faults)}; try "
            f"{', '.join(dict.fromkeys(advice))}")


def _choose_chunk(generations: int, chunk: int | None, progress: bool) -> int | None:
    """Generations per compiled chunk: every distinct chunk length compiles once, so prefer a
    divisor of ``generations`` near a tenth of it (or all of them at once)."""
    if chunk is not None:
        return chunk
    if not progress:
        return None
    target = max(1, math.ceil(generations / 10))
    for d in range(target, 0, -1):
        if generations % d == 0:
            return d if d >= generations / 50 else generations
    return generations


def best_run(result) -> int:
    """Index of the best run: safe (certified) first, then dense-feasible, then feasible at S
    samples, then the
    lowest cost (bounds normalisation) or the shortest path (population normalisation,
    whose costs are relative to each run's population)."""
    import numpy as np

    terms = np.asarray(result.best_terms)
    hard = [result.term_names.index(c) for c in result.constraint_names]
    violation = terms[:, hard].sum(axis=1)
    if result.cost_settings.normalisation == "population" and "length" in result.term_names:
        score = np.where(result.feasible, terms[:, result.term_names.index("length")], np.inf)
        score = np.where(np.isfinite(score), score, violation)
    else:
        score = np.asarray(result.best_cost)
    order = np.lexsort((score, ~np.asarray(result.feasible), ~np.asarray(result.dense_feasible),
                        ~np.asarray(result.safe)))
    return int(order[0])


def _write_csv(path: Path, header: Sequence[str], rows) -> Path:
    from jaxpath.io import write_atomic

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([f"{v:.12g}" if isinstance(v, float) else v for v in r])  # 1e-8 deg, 1e-6 m
    data = buf.getvalue().encode()
    return write_atomic(path, lambda f: f.write(data))


def _curve_table(terrain, points, count, cs, samples: int):
    """``(samples, 7)``: u, x, y, z, ground, clearance and distance along the dense curve."""
    import numpy as np

    from jaxpath.costs import sample_curve

    pts = np.asarray(points, np.float32)[None]
    c = np.asarray(sample_curve(pts, np.asarray([count], np.int32),
                                cs.replace(samples=samples)))[0]
    ground = np.asarray(terrain.height(c[:, 0], c[:, 1]), np.float64)
    u = np.linspace(0.0, 1.0, samples)
    c = c.astype(np.float64)
    distance = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))]
    return np.column_stack([u, c, ground, c[:, 2] - ground, distance])


def _write_plots(out: Path, terrain, ctrl, result, best: int, title: str, *,
                 units: str = "", zones: Sequence[Any] = (), stations: Sequence[Any] = (),
                 sweep=None) -> tuple[list[Path], str | None]:
    """The three figures, titled "NOT SAFE" when no run is safe; returns the paths written
    and a warning naming any that failed."""
    try:
        from jaxpath import plotting
    except ImportError as e:
        return [], f"plots not written: jaxpath.plotting is not available ({e})"

    seed = int(result.seeds[best])
    cs = result.cost_settings
    runs = int(result.seeds.size)
    safe = bool(result.safe.any())
    if not safe:
        title = f"NOT SAFE: {title}"

    def convergence():
        names = {"names": result.term_names, "constraints": result.constraint_names}
        fig = plotting.plot_convergence(
            result.history, run=best, label=f"seed {seed}", **names,
            title=("" if safe else "NOT SAFE (no run passed the dense check): ")
            + f"cost per generation ({cs.normalisation} normalisation)")
        if runs > 1:
            plotting.plot_convergence(result.history, ax=fig.axes[0], run=None,
                                      label="all runs", series=("best",), **names)
        return fig

    figures = {
        "path3d.png": lambda: plotting.plot_path_3d(
            terrain, [ctrl], title=title, labels=[f"best path (seed {seed})"],
            band=(cs.d_min, cs.d_max), units=units, crop=True, stations=stations,
            zones=zones),
        "profile.png": lambda: plotting.plot_plan_profile(
            terrain, ctrl, cs, title=f"{title}: best path, seed {seed}", units=units,
            zones=zones, stations=stations, crop=True,
            area=None if sweep is None else (sweep.area, sweep.footprint)),
        "convergence.png": convergence,
    }
    written, failed = [], []
    for name, make in figures.items():
        try:
            written.append(plotting.save_figure(make(), out / name))
        except Exception as e:  # a figure must not lose the results already written
            failed.append(f"{name} ({type(e).__name__}: {e})")
    return written, (f"plots not written: {'; '.join(failed)}" if failed else None)


def _yes(b) -> str:
    return "yes" if bool(b) else "no"


def _plan(ns: argparse.Namespace, fields: list[_Field]) -> int:
    import numpy as np

    from jaxpath.costs import CostSettings
    from jaxpath.ga import GASettings
    from jaxpath.presets import FIT_MARGIN_SHARE, fit_to_mission, seed_paths
    from jaxpath.sweep import polyline_length

    given = vars(ns)
    config = read_config(ns.config, fields) if ns.config else {"plan": {}, "cost": {},
                                                                "ga": {}}
    plan = dict(_PLAN_DEFAULTS)
    plan.update(config["plan"])
    plan.update({k[len("plan__"):]: v for k, v in given.items() if k.startswith("plan__")})
    for key, flag, parse in (("source", "--source", _point),
                             ("destination", "--destination", _point),
                             ("source_lonlat", "--from", _lonlat),
                             ("destination_lonlat", "--to", _lonlat)):
        if plan[key] is not None:
            try:
                plan[key] = parse(plan[key])
            except ValueError as e:
                raise CLIError(f"{flag}: {e}") from None
    for key, flag, other in (("source", "--source", "--from"),
                             ("destination", "--destination", "--to")):
        if plan[key] is not None and plan[f"{key}_lonlat"] is not None:
            raise CLIError(f"give {flag} or {other}, not both")

    exports = plan["export"] or []
    if isinstance(exports, str):
        exports = [exports]
    try:
        exports = [_export_path(e) for e in exports]
    except ValueError as e:
        raise CLIError(f"--export {e}") from None
    if plan["max_deviation"] is not None and not plan["max_deviation"] > 0:
        raise CLIError(f"--max-deviation must be > 0 metres, got {plan['max_deviation']}")

    setup = _plan_setup(plan)  # the terrain, its default endpoints and its setup's overrides
    terrain = setup.terrain
    # Precedence: the mode's presets < the terrain setup's overrides < --config < flags.
    mode_cost, mode_ga = setup.settings(plan["mode"])
    values: dict[str, dict[str, Any]] = {"cost": _fields_of(mode_cost),
                                         "ga": _fields_of(mode_ga)}
    for section in ("cost", "ga"):
        values[section].update(config[section])
    for f in fields:
        if f.dest in given:
            values[f.section][f.name] = f.parse(given[f.dest])
    is_file = plan["terrain"] not in _GENERATED
    altitude = setup.altitude
    d_min, d_max = values["cost"]["d_min"], values["cost"]["d_max"]
    if is_file and plan["altitude"] is None and 0 < d_min < d_max:
        altitude = 0.5 * (d_min + d_max)  # on a DEM the endpoints fly mid-band (a bad
        # band keeps the setup's altitude, and CostSettings names it below)
    if exports and setup.georef is None:
        raise CLIError("--export needs a georeferenced terrain (a GeoTIFF or .hgt with a "
                       "coordinate system, or an .npz with longitudes and latitudes): an "
                       "autopilot takes latitudes and longitudes")
    for key, flag in (("source", "--from"), ("destination", "--to")):
        if plan[f"{key}_lonlat"] is not None:
            plan[key] = _from_lonlat(flag, plan[f"{key}_lonlat"], setup)
    source = _endpoint("source", plan["source"], setup.source, terrain, altitude)
    destination = _endpoint("destination", plan["destination"], setup.destination, terrain,
                            altitude)
    if plan["corridor"] is not None:
        m = plan["corridor"]
        if not (math.isfinite(m) and m >= 0):
            raise CLIError(f"--corridor must be a finite distance >= 0, got {m}")
        terrain = terrain.crop(min(source[0], destination[0]) - m,
                               max(source[0], destination[0]) + m,
                               min(source[1], destination[1]) - m,
                               max(source[1], destination[1]) + m)

    # On a terrain file, samples, capacity and margin follow the mission unless the user
    # set them (the paper's generated terrains keep their setups' numbers).
    user_set = set(config["cost"]) | {f.name for f in fields
                                      if f.section == "cost" and f.dest in given}
    c = values["cost"]
    if "margin" not in user_set and c["margin"] > 0 and 0 < c["d_min"] < c["d_max"] and (
            c["d_min"] + c["margin"] >= c["d_max"] - c["margin"]):
        if not is_file:  # the mode's margin, which the user never gave, leaves no band
            raise CLIError(f"the band [{c['d_min']:g}, {c['d_max']:g}] is too narrow for the "
                           f"{plan['mode']} mode's margin {c['margin']:g}, kept inside it on "
                           f"both sides: give --margin below {(c['d_max'] - c['d_min']) / 2:g} "
                           "or widen the band")
        c["margin"] = FIT_MARGIN_SHARE * (c["d_max"] - c["d_min"])  # fit_to_mission's
    cs = CostSettings(**c)
    if is_file:
        cs = fit_to_mission(cs, terrain, source, destination, fixed=user_set)
    _check_endpoints_in_band(terrain, source, destination, cs, setup.georef is not None)
    zones = _read_zones(plan, setup, source, destination)
    if exports and plan["export_altitude"] == "terrain":
        # Between waypoints the autopilot then follows its terrain data, so the legs' climb
        # and their altitude above sea level are the ground's, which no check here covers.
        vertical = [i + 1 for i, z in enumerate(zones)
                    if z.floor is not None or z.ceiling is not None]
        if plan["max_climb"] is not None or vertical:
            why = ("--max-climb" if plan["max_climb"] is not None else
                   f"no-fly zone {vertical[0]}'s floor or ceiling (metres above mean sea level)")
            raise CLIError(f"--export-altitude terrain cannot keep {why}: between waypoints "
                           "the autopilot follows the ground, so the legs climb as the ground "
                           "does; export with --export-altitude msl")
    zone_buffer = None
    if zones:
        from jaxpath.costs.zones import no_fly

        buffer = cs.margin if plan["zone_buffer"] is None else plan["zone_buffer"]
        if not (math.isfinite(buffer) and buffer >= 0):
            raise CLIError(f"--zone-buffer must be a finite number >= 0, got {buffer}")
        cs = cs.replace(extra_terms=cs.extra_terms + (no_fly(zones, buffer=buffer),))
        zone_buffer = buffer
    stations = _read_stations(plan, setup, terrain)
    if stations:
        from jaxpath.costs.sight import sight

        if not (math.isfinite(plan["sight_weight"]) and plan["sight_weight"] >= 0):
            raise CLIError(f"--sight-weight must be a finite number >= 0, got "
                           f"{plan['sight_weight']}")
        cs = cs.replace(extra_terms=cs.extra_terms + (sight(
            # Half of d_min: room for the ray march and the curve between samples, and
            # still below an endpoint flown at d_min (its ray must reach it).
            stations, terrain, weight=plan["sight_weight"], buffer=cs.d_min / 2,
            constraint=plan["sight"] == "hard"),))
        if plan["sight"] == "hard":  # a path must start and end in sight: check up front
            from jaxpath.stations import covered

            seen = covered(cs.extra_terms[-1].stations, terrain, [source, destination])
            for name, ok, p in zip(("source", "destination"), seen, (source, destination),
                                   strict=True):
                if not ok:
                    raise CLIError(
                        f"the {name} {_where(p, setup.georef)} is out of sight of every "
                        "station (or out of their range): no path from it can stay in sight; "
                        "move a station, raise its antenna, or use --sight soft")
    sweep = _read_sweep(plan, setup, terrain, source, destination, 0.5 * (cs.d_min + cs.d_max))
    if sweep is not None:
        term, lanes = sweep
        grow = {"max_points": max(cs.max_points, len(lanes) + 8),
                "samples": max(cs.samples, min(2000, math.ceil(
                    4 * polyline_length(lanes) / plan["footprint"])))}
        user_set = set(config["cost"]) | {f.name for f in fields
                                          if f.section == "cost" and f.dest in given}
        cs = cs.replace(extra_terms=cs.extra_terms + (term,),
                        **{k: v for k, v in grow.items() if k not in user_set})
    cs = cs.replace(extra_terms=cs.extra_terms + _limit_terms(plan))
    from jaxpath.reach import turn_radius_refusal

    why = turn_radius_refusal(terrain, source, destination, cs, zones,
                              unit=" m" if setup.georef is not None else "")
    if why:
        more = [f for f, given in (("a larger --max-climb", plan["max_climb"]),
                                   ("a wider --corridor", plan["corridor"])) if given is not None]
        raise CLIError(f"{why}; give a smaller --min-turn-radius"
                       + "".join(f" or {m}" for m in more))
    gs = GASettings(**values["ga"])
    gs.check(cs)
    seeds = np.arange(plan["first_seed"], plan["first_seed"] + plan["seeds"])
    chunk = _choose_chunk(gs.generations, plan["chunk"], plan["progress"])
    out = Path(plan["out"])

    seed_path = plan["seed_path"] if plan["seed_path"] is not None else plan["mode"] == "safe"
    effective = {
        "plan": {
            "terrain": str(Path(plan["terrain"]).resolve()) if is_file else plan["terrain"],
            **({k: plan[k] for k in ("terrain_seed", "size", "height_range") if plan[k]
                is not None}),
            **({k: plan[k] for k in ("spacing", "height_scale", "corridor")
                if plan[k] is not None}),
            "source": list(source), "destination": list(destination),
            "altitude": altitude, "mode": plan["mode"], "seeds": plan["seeds"],
            **({"seed_path": seed_path} if sweep is None else {}),  # a sweep seeds its own
            **({k: plan[k] for k in ("zones", "zone_buffer", "station", "stations",
                                     "min_turn_radius", "max_climb", "max_deviation")
                if plan[k] is not None}),
            **({"sight": plan["sight"], "sight_weight": plan["sight_weight"]}
               if plan["station"] or plan["stations"] else {}),
            **({k: plan[k] for k in ("sweep", "footprint", "coverage", "coverage_weight")}
               if plan["sweep"] else {}),
            **({"export": exports, "export_altitude": plan["export_altitude"]}
               if exports else {}),
            "first_seed": plan["first_seed"],
            "out": str(out), "progress": plan["progress"],
            **({"chunk": plan["chunk"]} if plan["chunk"] is not None else {}),
        },
        "cost": {k: v for k, v in cs.to_dict().items() if k != "extra_terms"},
        "ga": dataclasses.asdict(gs),
    }
    if ns.dry_run:
        print(f"# terrain: {setup.description}")
        print(to_toml(effective), end="")
        return 0

    import jaxpath

    try:  # before the run, not after it
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise CLIError(f"cannot create the output folder {out}: {e.strerror or e}") from None
    if plan["progress"]:
        print(f"planning on {setup.description}: {seeds.size} run(s) x {gs.generations} "
              f"generations, population {gs.population}, strategy {gs.strategy} "
              "(the first chunk includes compilation)", file=sys.stderr, flush=True)
    initial = None
    if sweep is not None:  # a sweep starts from its lawn-mower path
        initial = [sweep[1]]
    elif seed_path:  # with zones, the detours round them that are not much longer
        initial = seed_paths(terrain, source, destination, cs, zones=zones,
                             buffer=zone_buffer)[:gs.islands * (gs.population // gs.islands)]
    result = jaxpath.run(terrain, source, destination, cs, gs, seeds=seeds,
                         chunk=chunk, progress=plan["progress"], initial_paths=initial)
    best = best_run(result)
    ctrl = result.path(best)

    georef = setup.georef
    npz, js = jaxpath.save_result(result, out / "result", georef=georef)
    path_tab = np.column_stack([ctrl.astype(np.float64),
                                np.asarray(terrain.height(ctrl[:, 0], ctrl[:, 1]), np.float64)])
    path_tab = np.column_stack([path_tab, path_tab[:, 2] - path_tab[:, 3]])
    curve = _curve_table(terrain, result.best_points[best], int(result.best_counts[best]), cs,
                         result.dense_samples)
    length = "m" if georef is not None else "terrain units"
    height = "m above mean sea level" if georef is not None else "terrain units"
    columns = [f"x [{length}]", f"y [{length}]", f"z [{height}]", f"ground [{height}]",
               f"clearance [{length}]"]
    path_head, curve_head = ["index", *columns], ["u", *columns, f"distance [{length}]"]
    if georef is not None:  # the frame's metres on the Earth as well
        path_tab = np.column_stack([path_tab, *georef.to_lonlat(path_tab[:, 0],
                                                                path_tab[:, 1])[::-1]])
        curve = np.column_stack([curve, *georef.to_lonlat(curve[:, 1], curve[:, 2])[::-1]])
        path_head += ["lat [deg]", "lon [deg]"]
        curve_head += ["lat [deg]", "lon [deg]"]
    written = [js, npz]
    written.append(_write_csv(out / "path.csv", path_head,
                              ([i, *map(float, row)] for i, row in enumerate(path_tab))))
    written.append(_write_csv(out / "curve.csv", curve_head,
                              (map(float, row) for row in curve)))
    written.append(_write_text(out / "plan.toml",
                               f"# jaxpath plan: {setup.description}\n# best run: index "
                               f"{best}, seed {int(result.seeds[best])}\n"
                               + to_toml(effective)))
    plots, warning = _write_plots(out, terrain, ctrl, result, best, setup.title,
                                  units="m" if georef is not None else "", zones=zones,
                                  stations=stations,
                                  sweep=None if sweep is None else sweep[0])
    written += plots
    export_note = None
    if exports and not result.safe[best]:
        export_note = f"not exported ({', '.join(exports)}): no safe path to fly"
    elif exports:
        deviation = plan["max_deviation"] or (cs.d_max - cs.d_min) / 10.0
        try:
            _, export_note = _export(exports, terrain, georef, curve[:, 1:4], cs,
                                     deviation, plan["export_altitude"], zones)
        except ValueError as e:
            export_note = f"not exported: {e}"

    t, d = result.terms(best), result.terms(best, dense=True)

    def terms_text(values: dict[str, float]) -> str:
        return ", ".join(f"{k} {v:.4g}" for k, v in values.items() if k != "length")

    unit = " m" if georef is not None else ""
    length = (f"length {t['length']:.2f}{unit} (dense {d['length']:.2f}{unit}), "
              if "length" in t else "")
    n_dense = int(np.sum(result.dense_feasible))
    n_feas = int(np.sum(result.feasible))
    n_safe = int(np.sum(result.safe))
    cert = result.certificate
    verdict = (f"SAFE: {n_safe} of {seeds.size} run(s) certified" if n_safe
               else f"NOT SAFE: none of {seeds.size} run(s) certified")
    lines = [
        f"verdict: {verdict}",
        f"terrain: {setup.description}",
        _frame_line(terrain, georef),
        f"source {_where(source, georef)} -> destination {_where(destination, georef)}, "
        f"{_distance(math.dist(source[:2], destination[:2]), georef)} apart",
        f"best of {seeds.size} run(s): seed {int(result.seeds[best])} "
        f"(strategy {jaxpath.STRATEGIES[int(result.strategies[best])]})",
        f"  feasible: {_yes(result.feasible[best])} at the GA's S={cs.samples} samples"
        + (f" (its band narrowed by the {cs.margin:g}{unit} margin"
           + ("; polished, so nearer the band's edges" if result.polished[best] else "")
           + ")" if cs.margin else "")
        + f", {_yes(result.dense_feasible[best])} on the dense check ({result.dense_samples} "
        "samples, the true band)",
        f"  {length}{len(ctrl)} control points, cost {result.best_cost[best]:.5f}",
        f"  terms: {terms_text(t)}; dense: {terms_text(d)}",
        f"  clearance over the whole curve: {cert.clearance_min[best]:.4g} to "
        f"{cert.clearance_max[best]:.4g}{unit} above the ground at {cert.samples} samples, "
        f"within {cert.bound[best]:.3g}{unit} between them (band [{cs.d_min:g}, "
        f"{cs.d_max:g}]{unit}): "
        f"{'certified' if cert.certified[best] else 'not certified'}",
        f"  runs: {n_feas}/{seeds.size} feasible at the GA's samples, {n_dense}/{seeds.size} "
        f"on the dense check, {n_safe}/{seeds.size} certified (safe)"
        + (f", {int(result.polished.sum())}/{seeds.size} polished" if result.polished.any()
           else ""),
        f"  wall time {result.wall_s:.1f} s (compilation included)",
    ]
    if sweep is not None:
        term = sweep[0]
        share = float(term.shares(result.best_points[best:best + 1],
                                  result.best_counts[best:best + 1])[0])
        lines.insert(-1, f"  coverage of the sweep area: {100 * share:.1f}% of "
                     f"{term.area.count} cells within {term.footprint:g}{unit} of the path ("
                     + ("done" if share >= term.target else "not done")
                     + f": target {100 * term.target:g}%)")
        if share < term.target:
            lines[0] += f"; coverage {100 * share:.1f}% short of its {100 * term.target:g}% target"
    lines.append(f"wrote {len(written)} files to {out}/:")
    lines += [f"  {p.name}" for p in written]
    if export_note:
        lines.append(export_note)
    if n_safe == 0:
        lines.append(failure_report(cs, result, best, "m" if georef is not None else ""))
    print("\n".join(lines))
    if warning:
        print(f"{PROG}: warning: {warning}", file=sys.stderr)
    if not n_safe:
        return NO_SAFE_PATH
    exported = not exports or (export_note or "").startswith("exported")
    return 0 if exported else NOT_EXPORTED


def _export(paths: Sequence[str], terrain, georef, curve, cs, deviation: float,
            altitude: str, zones: Sequence[Any] = ()) -> tuple[list[Path], str]:
    """Waypoints of the dense ``curve`` (``(M, 3)``) whose straight legs stay in the band
    and clear of ``zones``, written to each of ``paths`` (a ``.plan`` carries the zones as
    its geofence); returns the files and a line for the summary."""
    import numpy as np

    from jaxpath import export
    from jaxpath.zones import Cylinder, segment_distances

    def legs_clear(v):
        return (segment_distances(v, zones) > 0).all(axis=1) if zones else np.ones(
            len(v) - 1, bool)

    v = export.safe_waypoints(terrain, curve, d_min=cs.d_min, d_max=cs.d_max,
                              max_deviation=deviation, leg_ok=legs_clear)
    lo, hi, _ = export.leg_clearance(terrain, v)
    lon, lat = georef.to_lonlat(v[:, 0], v[:, 1])
    ground = np.asarray(terrain.height(v[:, 0], v[:, 1]), np.float64)
    frame = 10 if altitude == "terrain" else 0
    alt = v[:, 2] - ground if frame == 10 else v[:, 2]
    lla = np.column_stack([lon, lat, alt])
    circles, polygons = [], []
    # A QGroundControl fence has no height: a zone with a floor or a ceiling, which the
    # path may fly under or over, would be breached by the path itself, so it stays out.
    vertical = [i + 1 for i, z in enumerate(zones)
                if z.floor is not None or z.ceiling is not None]
    for z in zones:
        if z.floor is not None or z.ceiling is not None:
            continue
        if isinstance(z, Cylinder):
            lon_c, lat_c = georef.to_lonlat(*z.centre)
            circles.append((float(lon_c), float(lat_c), z.radius))
        else:
            ring = np.asarray(z.vertices, np.float64)
            polygons.append(list(zip(*(a.tolist() for a in georef.to_lonlat(ring[:, 0],
                                                                               ring[:, 1])),
                                     strict=True)))
    files = []
    for p in paths:
        fence = ({"fence_circles": circles, "fence_polygons": polygons}
                 if Path(p).suffix.lower() == ".plan" else {})
        files.append(Path(export.export(p, lla, frame=frame, home_alt=float(v[0, 2]),
                                        **fence)))
    if frame == 10:  # the autopilot holds a height above its own terrain data
        legs = (f"heights {alt.min():.4g} to {alt.max():.4g} m above this DEM's ground at the "
                "waypoints, held above the autopilot's terrain data between them")
    else:
        legs = (f"clearance {lo.min():.4g} to {hi.max():.4g} m along the straight legs; "
                "altitudes in metres above mean sea level")
    fenced = ""
    if vertical and any(Path(p).suffix.lower() == ".plan" for p in paths):
        fenced = (f"; zone{'s' * (len(vertical) > 1)} {', '.join(map(str, vertical))} (with a "
                  "floor or ceiling) not in the .plan's geofence, which has no height")
    return files, (f"exported {len(v)} waypoints (legs within {deviation:.3g} m of the curve, "
                   f"{legs}{fenced}): {', '.join(str(p) for p in files)}")


def _fields_of(settings) -> dict[str, Any]:
    """A settings object's init fields, ``{name: value}`` (shallow: tuples stay tuples)."""
    return {f.name: getattr(settings, f.name) for f in dataclasses.fields(settings) if f.init}


def _frame_line(terrain, georef) -> str:
    """The coordinate system, the grid's spacing and its extent."""
    import numpy as np

    ny, nx = terrain.shape
    dx, dy = (float(v) for v in np.asarray(terrain.spacing))
    x0, x1, y0, y1 = terrain.extent
    unit = "m" if georef is not None else "units"
    grid = (f"grid {nx} x {ny} cells of {dx:.4g} x {dy:.4g} {unit}, extent "
            f"{_distance(x1 - x0, georef)} x {_distance(y1 - y0, georef)}")
    if georef is None:
        return f"frame: local x, y (no coordinate system); {grid}"
    lon, lat = (float(v) for v in georef.to_lonlat(0.0, 0.0))
    return (f"frame: {georef.name}, planned in metres east/north of the south-west cell "
            f"centre (lat {lat:.5f}, lon {lon:.5f}), z in metres above mean sea level; {grid}")


def _distance(d: float, georef) -> str:
    if georef is None:
        return f"{d:.4g}"
    return f"{d / 1000:.3g} km" if d >= 1000 else f"{d:.4g} m"


def _where(p, georef) -> str:
    if georef is None:
        return _fmt(p)
    lon, lat = (float(v) for v in georef.to_lonlat(p[0], p[1]))
    return f"{_fmt(p)} (lat {lat:.6f}, lon {lon:.6f}, {p[2]:.1f} m)"


def _fmt(p) -> str:
    return "(" + ", ".join(f"{v:.2f}" for v in p) + ")"


def _write_text(path: Path, text: str) -> Path:
    from jaxpath.io import write_atomic

    data = text.encode()
    return write_atomic(path, lambda f: f.write(data))


def _reproduce(ns: argparse.Namespace) -> int:
    try:
        from jaxpath import experiments
    except ImportError as e:
        raise CLIError(f"jaxpath.experiments is not available ({e})") from None
    written = experiments.reproduce(Path(ns.out), quick=ns.quick, progress=ns.progress)
    count = f"{len(written)} files" if isinstance(written, (dict, list, tuple)) else "files"
    print(f"reproduce{' (quick)' if ns.quick else ''}: wrote {count} to {ns.out}/")
    return 0


def _error(message: str) -> int:
    print(f"{PROG}: error: {_one_line(message)}", file=sys.stderr)
    return 2


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """Library warnings as one ``jaxpath: warning: ...`` line (no source line)."""
    print(f"{PROG}: warning: {_one_line(str(message))}", file=file or sys.stderr, flush=True)


def _os_message(e: OSError) -> str:
    if e.strerror and e.filename:
        return f"{e.strerror}: {e.filename}"
    return str(e)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``jaxpath`` console script. Returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        parser = build_parser()
        ns = parser.parse_args(argv)
    except SystemExit as e:  # --help, --version, argument errors (already printed)
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    try:
        with warnings.catch_warnings():
            warnings.showwarning = _show_warning
            if ns.command in ("plan", "reproduce"):
                from jaxpath.backend import use_cache, use_host_devices

                use_cache()  # repeated plans load their compiled programs
                use_host_devices()  # the runs side by side on every core
            if ns.command == "plan":
                return _plan(ns, settings_fields())
            if ns.command == "reproduce":
                return _reproduce(ns)
    except CLIError as e:
        return _error(str(e))
    except FileNotFoundError as e:
        return _error(_os_message(e))
    except ValueError as e:
        return _error(str(e))
    except OSError as e:
        return _error(_os_message(e))
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    return _error(f"unknown command {ns.command!r}")


if __name__ == "__main__":
    sys.exit(main())
