"""Results and checkpoints on disk: ``.npz`` arrays plus readable JSON, written atomically.

A saved run is ``<stem>.npz`` (every array of the :class:`~jaxpath.result.Result`) and
``<stem>.json`` (format version, settings, a per-run summary). Each file is written to a
temporary name in the same folder, flushed and renamed, so a crash never leaves a half-written
result and never destroys an earlier one.
"""

from __future__ import annotations

import dataclasses
import json
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from jaxpath.certify import Certificate
from jaxpath.costs import CostSettings
from jaxpath.ga import STRATEGIES, GASettings, GAState, Records
from jaxpath.result import Result

__all__ = [
    "FORMAT_VERSION",
    "load_checkpoint",
    "load_result",
    "save_checkpoint",
    "save_result",
    "write_atomic",
]

FORMAT_VERSION = 5
"""4: cost terms by name (``term_names``; raw, normalised and per-constraint feasibility
per term) and ``fold_in(key, g)`` draws. Files of versions 2 and 3 (the fixed four-term
layout) are refused with an error naming their version."""


def write_atomic(path: str | Path, write) -> Path:
    """Call ``write(file_object)`` on a temporary file beside ``path``, then rename it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give a normal file's mode
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def _write_json(path: Path, obj: Any) -> None:
    text = json.dumps(obj, indent=2, sort_keys=False) + "\n"
    write_atomic(path, lambda f: f.write(text.encode()))


def _write_npz(path: Path, arrays: dict[str, np.ndarray]) -> None:
    write_atomic(path, lambda f: np.savez(f, **arrays))


def settings_dict(cs: CostSettings, gs: GASettings) -> dict[str, Any]:
    """Both settings as plain JSON-able dicts (extra cost terms by name and fields)."""
    return {"cost": cs.to_dict(), "ga": dataclasses.asdict(gs)}


def settings_from_dict(d: dict[str, Any]) -> tuple[CostSettings, GASettings]:
    """Inverse of :func:`settings_dict` (validated again). Extra cost terms are code, not
    data: they are not rebuilt (the result's ``term_names`` still name them)."""
    cost = {k: v for k, v in d["cost"].items() if k != "extra_terms"}
    cost["weights"] = tuple(cost["weights"])
    return CostSettings(**cost), GASettings(**d["ga"])


def _stem(path: str | Path) -> Path:
    p = Path(path)
    return p.with_suffix("") if p.suffix in (".npz", ".json") else p


def _flatten(prefix: str, obj) -> dict[str, np.ndarray]:
    return {f"{prefix}.{f.name}": np.asarray(getattr(obj, f.name))
            for f in dataclasses.fields(obj)}


def _unflatten(cls, prefix: str, z) -> Any:
    return cls(**{f.name: np.asarray(z[f"{prefix}.{f.name}"]) for f in dataclasses.fields(cls)})


def save_result(result: Result, path: str | Path, *, georef=None) -> tuple[Path, Path]:
    """Save a :class:`~jaxpath.result.Result` as ``<stem>.npz`` and ``<stem>.json``.

    ``georef`` (a :class:`~jaxpath.terrain.Georef`), when given, is stored in the JSON with
    its CRS, so that the frame's metres can be mapped back to longitude and latitude.

    Returns the two paths. The JSON holds the format version, the plan's verdict (safe when
    any run's best path passes the dense re-check and its clearance is certified), the
    settings, the term names and, per
    run, the seed, strategy, best path (control points), raw and normalised terms by name,
    cost, each constraint's verdict at the GA's samples and on the dense check, and the
    certified clearance (sampled range, bound, verdict).
    """
    stem = _stem(path)
    arrays = {name: np.asarray(getattr(result, name)) for name in _ARRAYS}
    arrays.update(_flatten("history", result.history))
    arrays.update(_flatten("final", result.final))
    arrays.update(_flatten("certificate", result.certificate))
    npz, js = stem.with_suffix(".npz"), stem.with_suffix(".json")
    _write_npz(npz, arrays)
    names, hard = result.term_names, result.constraint_names
    cert = result.certificate

    def by_name(keys, row, cast=float):
        return {k: cast(v) for k, v in zip(keys, row, strict=True)}

    runs = [{
        "seed": int(result.seeds[i]),
        "strategy": STRATEGIES[int(result.strategies[i])],
        "control_points": result.path(i).astype(float).round(4).tolist(),
        "terms": by_name(names, result.best_terms[i]),
        "normalised": by_name(names, result.best_normalised[i]),
        "cost": float(result.best_cost[i]),
        "satisfied": by_name(hard, result.best_satisfied[i], bool),
        "feasible": bool(result.feasible[i]),
        "dense_terms": by_name(names, result.dense[i]),
        "dense_satisfied": by_name(hard, result.dense_satisfied[i], bool),
        "dense_feasible": bool(result.dense_feasible[i]),
        "clearance": {"min": float(cert.clearance_min[i]), "max": float(cert.clearance_max[i]),
                      "at_min": float(cert.at_min[i]), "at_max": float(cert.at_max[i]),
                      "bound": float(cert.bound[i]),
                      "in_band": bool(cert.clearance_min[i] - cert.bound[i]
                                      >= result.cost_settings.d_min
                                      and cert.clearance_max[i] + cert.bound[i]
                                      <= result.cost_settings.d_max),
                      "other_constraints_certified": bool(cert.checks[i]),
                      "certified": bool(cert.certified[i])},
        "safe": bool(result.safe[i]),
        "polished": bool(result.polished[i]),
    } for i in range(result.seeds.size)]
    _write_json(js, {
        "format": "jaxpath-result",
        "format_version": FORMAT_VERSION,
        "arrays": npz.name,
        "verdict": {"safe": bool(result.safe.any()), "safe_runs": int(result.safe.sum()),
                    "runs": int(result.seeds.size), "certified_samples": cert.samples},
        "term_names": list(names),
        "constraint_names": list(hard),
        "settings": settings_dict(result.cost_settings, result.ga_settings),
        "dense_samples": int(result.dense_samples),
        "wall_s": float(result.wall_s),
        **({"georef": georef.to_dict()} if georef is not None else {}),
        "runs": runs,
    })
    return npz, js


_ARRAYS = ("best_points", "best_counts", "best_terms", "best_normalised", "best_cost",
           "best_satisfied", "dense", "dense_satisfied", "seeds", "strategies", "polished")


def _read_json(path: Path, kind: str) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"no {kind} file at {path}")
    try:
        meta = json.loads(path.read_text())
    except json.JSONDecodeError as e:
        raise ValueError(f"{path} is not valid JSON: {e}") from e
    if meta.get("format") != kind:
        raise ValueError(f"{path} is not a {kind} file (format={meta.get('format')!r})")
    if meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(
            f"{path} is a {kind} of format version {meta.get('format_version')!r}; this "
            f"jaxpath reads version {FORMAT_VERSION} only (cost terms by name): re-run the "
            "plan to write it again")
    return meta


def load_result(path: str | Path) -> Result:
    """Load a result saved by :func:`save_result` (give the ``.json``, ``.npz`` or stem)."""
    stem = _stem(path)
    meta = _read_json(stem.with_suffix(".json"), "jaxpath-result")
    cs, gs = settings_from_dict(meta["settings"])
    with np.load(stem.with_suffix(".npz")) as z:
        return Result(
            term_names=tuple(meta["term_names"]),
            constraint_names=tuple(meta["constraint_names"]),
            **{name: z[name] for name in _ARRAYS},
            history=_unflatten(Records, "history", z),
            final=_unflatten(GAState, "final", z),
            dense_samples=int(meta["dense_samples"]),
            certificate=dataclasses.replace(_unflatten(Certificate, "certificate", z),
                                            samples=int(meta["verdict"]["certified_samples"])),
            cost_settings=cs,
            ga_settings=gs,
            wall_s=float(meta["wall_s"]),
        )


def save_checkpoint(path, state: GAState, history: list[Records], seeds, strategies,
                    cs: CostSettings, gs: GASettings) -> Path:
    """Write a resumable checkpoint (one ``.npz`` with the settings as embedded JSON)."""
    import jax

    hist = jax.tree.map(lambda *h: np.concatenate(h, axis=1), *history)
    meta = {"format": "jaxpath-checkpoint", "format_version": FORMAT_VERSION,
            "settings": settings_dict(cs, gs)}
    arrays = {
        "meta": np.asarray(json.dumps(meta)),
        "seeds": np.asarray(seeds),
        "strategies": np.asarray(strategies),
        **_flatten("state", jax.device_get(state)),
        **_flatten("history", hist),
    }
    path = Path(path)
    _write_npz(path, arrays)
    return path


def load_checkpoint(path, seeds, strategies, cs: CostSettings, gs: GASettings):
    """Read a checkpoint for a run with exactly these seeds, strategies and settings.

    Returns ``(state, [history])``. A mismatch raises ``ValueError`` naming what differs.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}")
    with np.load(path) as z:
        meta = json.loads(str(z["meta"]))
        if meta.get("format") != "jaxpath-checkpoint" or meta.get("format_version") != (
            FORMAT_VERSION
        ):
            raise ValueError(f"{path} is not a jaxpath checkpoint of version {FORMAT_VERSION} "
                             f"(version {meta.get('format_version')!r})")
        # A GA field added since the checkpoint was written (islands) takes its default,
        # which is the GA the checkpoint ran.
        stored = json.loads(json.dumps(
            {"cost": meta["settings"]["cost"],
             "ga": {**dataclasses.asdict(GASettings()), **meta["settings"]["ga"]}}))
        want = json.loads(json.dumps(settings_dict(cs, gs)))
        if stored != want:
            differ = [f"{part}.{k}" for part in ("cost", "ga")
                      for k in sorted(set(want[part]) | set(stored[part]))
                      if want[part].get(k) != stored[part].get(k)]
            raise ValueError(f"{path} was written with other settings ({', '.join(differ)} "
                             f"differ): {meta['settings']}")
        if not np.array_equal(z["seeds"], seeds) or not np.array_equal(z["strategies"],
                                                                       strategies):
            raise ValueError(f"{path} was written for other seeds or strategies")
        state = _unflatten(GAState, "state", z)
        history = _unflatten(Records, "history", z)
    return state, [history]
