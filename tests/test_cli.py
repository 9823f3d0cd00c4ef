"""The ``jaxpath`` command line (``plan``, ``reproduce``), in-process and installed.

Every planning test uses one small problem (33 x 33 terrain, population 20, 20 generations,
S = 32, 2 seeds) with identical settings, so the compiled program is shared between them.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import dataclasses
import io
import json
import os
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import jaxpath
from jaxpath import cli, presets

SETTINGS = ["--population", "20", "--generations", "20", "--samples", "32", "--seeds", "2",
            "--n-init", "6"]
SMALL = ["--size", "33", *SETTINGS]
FILES = ("result.json", "result.npz", "path.csv", "curve.csv", "path3d.png", "profile.png",
         "convergence.png", "plan.toml")


@pytest.fixture(scope="module", autouse=True)
def fast_compile():
    """XLA compilation dominates these tiny runs (the results are not what is tested here):
    compile with fewer optimisations in this module, and restore the setting after it."""
    import jax

    before = jax.config.read("jax_disable_most_optimizations")
    jax.config.update("jax_disable_most_optimizations", True)
    yield
    jax.config.update("jax_disable_most_optimizations", before)


def _main(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = cli.main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    """One ``jaxpath plan`` on the default (generated hill) terrain, progress on."""
    out = tmp_path_factory.mktemp("plan") / "out"
    rc, stdout, stderr = _main(["plan", *SMALL, "--out", out])
    assert rc in (0, cli.NO_SAFE_PATH), stderr
    safe = json.loads((out / "result.json").read_text())["verdict"]["safe"]
    assert rc == (0 if safe else cli.NO_SAFE_PATH)  # the exit status says the verdict
    return out, stdout, stderr


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.asarray(rows[1:], np.float64)


def _check_outputs(out: Path, terrain: jaxpath.Terrain) -> jaxpath.Result:
    for name in FILES:
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    r = jaxpath.load_result(out / "result")
    meta = json.loads((out / "result.json").read_text())
    assert meta["arrays"] == "result.npz"
    assert len(meta["runs"]) == r.seeds.size == 2
    assert meta["dense_samples"] == r.dense_samples
    assert meta["settings"]["cost"]["samples"] == r.cost_settings.samples == 32
    assert meta["settings"]["ga"]["population"] == r.ga_settings.population == 20
    assert meta["settings"]["ga"]["generations"] == r.history.best_cost.shape[1] == 20
    for i, run in enumerate(meta["runs"]):
        assert run["seed"] == int(r.seeds[i])
        assert run["strategy"] == jaxpath.STRATEGIES[int(r.strategies[i])]
        np.testing.assert_allclose(run["control_points"], r.path(i), atol=1e-4)
        assert run["feasible"] == bool(r.feasible[i])
        assert run["dense_feasible"] == bool(r.dense_feasible[i])
        assert list(run["terms"]) == list(r.term_names) == list(meta["term_names"])
        np.testing.assert_allclose(list(run["terms"].values()), r.best_terms[i], rtol=1e-6)
        np.testing.assert_allclose(run["cost"], r.best_cost[i], rtol=1e-6)
        np.testing.assert_allclose(list(run["dense_terms"].values()), r.dense[i], rtol=1e-6)
        assert run["dense_satisfied"] == dict(zip(r.constraint_names,
                                                  map(bool, r.dense_satisfied[i]), strict=True))

    best = cli.best_run(r)
    header, ctrl = _read_csv(out / "path.csv")
    u = "[terrain units]"
    assert header == ["index", *(f"{c} {u}" for c in ("x", "y", "z", "ground", "clearance"))]
    np.testing.assert_allclose(ctrl[:, 1:4], r.path(best), rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(ctrl[:, 5], ctrl[:, 3] - ctrl[:, 4], atol=1e-3)

    header, curve = _read_csv(out / "curve.csv")
    assert header == ["u", *(f"{c} {u}" for c in ("x", "y", "z", "ground", "clearance",
                                                  "distance"))]
    assert curve.shape == (r.dense_samples, 7)
    steps = np.linalg.norm(np.diff(curve[:, 1:4], axis=0), axis=1)
    np.testing.assert_allclose(curve[1:, 6], np.cumsum(steps), rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(curve[-1, 6], r.dense[best, r.term_names.index("length")],
                               rtol=1e-3)
    assert meta["verdict"] == {"safe": bool(r.safe.any()), "safe_runs": int(r.safe.sum()),
                               "runs": 2, "certified_samples": r.certificate.samples}
    for i, run in enumerate(meta["runs"]):
        assert run["safe"] == bool(r.safe[i])
        assert run["clearance"]["certified"] == bool(r.certificate.certified[i])
        np.testing.assert_allclose(run["clearance"]["min"], r.certificate.clearance_min[i])
    np.testing.assert_allclose(curve[[0, -1], 1:4], r.path(best)[[0, -1]], atol=1e-2)
    ground = np.asarray(terrain.height(curve[:, 1], curve[:, 2]))
    np.testing.assert_allclose(curve[:, 4], ground, atol=1e-2)
    np.testing.assert_allclose(curve[:, 5], curve[:, 3] - curve[:, 4], atol=1e-3)
    return r


def test_plan_generated_terrain(planned):
    out, stdout, stderr = planned
    r = _check_outputs(out, presets.default_setup("hill", size=33).terrain)
    assert "generation 20/20" in stderr  # progress is on by default
    assert "feasible:" in stdout and "length" in stdout and "control points" in stdout
    for name in FILES:
        assert name in stdout
    best = cli.best_run(r)
    assert f"seed {int(r.seeds[best])}" in stdout


def test_plan_toml_written_reads_back(planned):
    out, _, _ = planned
    rc, stdout, stderr = _main(["plan", "--config", out / "plan.toml", "--dry-run"])
    assert rc == 0, stderr
    again = tomllib.loads(stdout)
    first = tomllib.loads((out / "plan.toml").read_text())
    assert again == first
    r = jaxpath.load_result(out / "result")
    assert jaxpath.CostSettings(**{k: (None if v == "none" else v)
                                   for k, v in again["cost"].items()}) == r.cost_settings


def test_plan_npz_terrain(tmp_path):
    heights = np.asarray(jaxpath.terrain.midpoint(33, seed=5, height_range=80.0).heights)
    path = tmp_path / "dem.npz"
    np.savez(path, elevation=heights)
    out = tmp_path / "out"
    terrain = jaxpath.terrain.load(path)
    z = float(terrain.height(29, 30)) + 20
    rc, stdout, stderr = _main(["plan", *SETTINGS, "--terrain", path, "--out", out,
                                "--source", 3, 4, "--destination", 29, 30, z])
    assert rc in (0, cli.NO_SAFE_PATH), stderr
    r = _check_outputs(out, terrain)
    src, dst = r.path(0)[0], r.path(0)[-1]
    # Without Z a terrain file's endpoint flies mid-band: (5 + 30) / 2 above the ground.
    np.testing.assert_allclose(src, [3, 4, float(terrain.height(3, 4)) + 17.5], atol=1e-3)
    np.testing.assert_allclose(dst, [29, 30, z], atol=1e-3)
    assert "dem.npz" in stdout


def test_config_honoured_and_flags_override(tmp_path):
    cfg = tmp_path / "plan.toml"
    cfg.write_text(
        '[plan]\nsize = 33\nseeds = 3\naltitude = 20\nterrain = "midpoint"\n\n'
        '[cost]\nd_min = 4.0\nsamples = 48\nweights = [1, 2, 1, 1]\nz_ceiling = 300\n\n'
        '[ga]\npopulation = 30\ngenerations = 7\nstrategy = "threshold_insert_delete"\n'
        'mutation_rate = 0.2\n'
    )
    rc, stdout, stderr = _main(["plan", "--config", cfg, "--dry-run", "--population", "20",
                                "--samples", "40", "--mutation-rate", "none"])
    assert rc == 0, stderr
    eff = tomllib.loads(stdout)
    assert eff["plan"]["size"] == 33 and eff["plan"]["seeds"] == 3
    assert eff["plan"]["terrain"] == "midpoint"
    assert eff["cost"]["d_min"] == 4.0 and eff["cost"]["weights"] == [1.0, 2.0, 1.0, 1.0]
    assert eff["cost"]["z_ceiling"] == 300.0
    assert eff["cost"]["samples"] == 40  # flag over file
    assert eff["ga"]["population"] == 20  # flag over file
    assert eff["ga"]["mutation_rate"] == "none"  # flag over file, None
    assert eff["ga"]["generations"] == 7
    assert eff["ga"]["strategy"] == "threshold_insert_delete"
    terrain = presets.default_setup("midpoint", size=33).terrain
    z = float(terrain.height(2, 2)) + 20
    np.testing.assert_allclose(eff["plan"]["source"], [2, 2, z], atol=1e-4)


def _as_toml(section: str, settings) -> dict:
    """``settings`` as ``--dry-run`` prints it (``"none"`` for None, lists for tuples)."""
    fields = {k: v for k, v in dataclasses.asdict(settings).items() if k != "extra_terms"}
    return tomllib.loads(cli.to_toml({section: fields}))[section]


def test_mode_sets_the_defaults_and_flags_override_it():
    modes = {}
    for mode in ("safe", "paper", "vectorised"):  # vectorised: the old name of safe
        rc, stdout, stderr = _main(["plan", "--mode", mode, "--dry-run", "--size", "33"])
        assert rc == 0, stderr
        modes[mode] = tomllib.loads(stdout)
    rc, stdout, stderr = _main(["plan", "--dry-run", "--size", "33"])
    assert rc == 0, stderr
    assert tomllib.loads(stdout) == modes["safe"]  # the default mode
    assert modes["vectorised"] == modes["safe"] and modes["safe"]["plan"]["mode"] == "safe"
    setup = presets.default_setup("hill", size=33)
    for mode, (cost, ga) in presets.MODES.items():
        eff = modes[mode]
        assert eff["plan"]["mode"] == mode
        # The mode's presets with the terrain setup's overrides (n_init 8 on the hill).
        assert eff["cost"] == _as_toml("cost", cost.replace(**setup.cost))
        assert eff["ga"] == _as_toml("ga", ga.replace(**setup.ga))
        assert eff["ga"]["n_init"] == 8
    safe, paper = modes["safe"], modes["paper"]
    assert safe["cost"]["margin"] == 2.5 and safe["ga"]["offspring_pairs"] == 12
    assert paper["cost"]["margin"] == 0.0 and paper["ga"]["offspring_pairs"] == 1
    assert paper["ga"]["ranking"] == "weighted" and paper["ga"]["strategy"] == "update"
    rc, stdout, _ = _main(["plan", "--dry-run", "--size", "33", "--margin", "1"])
    assert tomllib.loads(stdout)["cost"]["margin"] == 1.0  # a flag over the mode


def test_help_shows_both_modes_defaults():
    """``plan --help`` states each setting's default in the default (safe) mode and, where
    it differs, in the paper mode; the terrain setup's n_init per terrain."""
    rc, stdout, _ = _main(["plan", "--help"])
    assert rc == 0
    text = " ".join(stdout.split())
    assert presets.SAFE_COST.margin == 2.5 and presets.SAFE_GA.offspring_pairs == 12
    assert "[default: safe 12, paper 1]" in text  # --offspring-pairs
    assert "[default: safe 2.5, paper 0.0]" in text  # --margin
    assert "[default: safe feasible_first, paper weighted]" in text  # --ranking
    assert "[default: safe 0.3, paper none]" in text  # --mutation-rate
    assert "[default: 200]" in text and "[default: 1000]" in text  # the same in both
    assert "[default: 8 on the hill terrain (the default); 5 on the midpoint terrain" in text
    assert "--mode safe|paper" in text and "'safe' (the default)" in text


def test_every_settings_field_is_a_flag():
    rc, stdout, _ = _main(["plan", "--help"])
    assert rc == 0
    for cls in (jaxpath.CostSettings, jaxpath.GASettings):
        for f in dataclasses.fields(cls):
            if f.name != "extra_terms":  # cost terms are code: the Python API takes them
                assert "--" + f.name.replace("_", "-") in stdout, f.name
    for flag in ("--min-angle", "--seeds", "--config", "--out", "--no-progress", "--terrain",
                 "--terrain-seed", "--size", "--source", "--destination", "--altitude"):
        assert flag in stdout


@pytest.mark.parametrize("argv", [[], ["plan"], ["reproduce"]])
def test_help_exits_zero(argv):
    rc, stdout, _ = _main([*argv, "--help"])
    assert rc == 0
    assert "usage:" in stdout


BAD_TOML = "[ga]\npopulation = = 3\n"


@pytest.mark.parametrize("extra, needle", [
    (["--strategy", "nope"], "--strategy"),
    (["--d-max", "3"], "d_max"),
    (["--source", "500", "2"], "outside the terrain"),
    (["--source", "2", "2", "-50"], "not above the ground"),
    (["--terrain", "{tmp}/missing.npz"], "not found"),
    (["--config", "{tmp}/bad.toml"], "invalid TOML"),
    (["--config", "{tmp}/unknown.toml"], "unknown key"),
    (["--population", "x"], "--population"),
    (["--n-init", "40"], "n_init"),
    (["--terrain", "midpoint", "--size", "30"], "midpoint size"),
    (["--nonsense"], "unrecognized"),
    (["--mode", "fast"], "--mode"),
    (["--seeds", "0"], "argument --seeds: must be an integer >= 1, got 0"),
    (["--seeds", "-3"], "argument --seeds: must be an integer >= 1, got -3"),
    (["--first-seed", "-1"], "argument --first-seed: must be an integer >= 0, got -1"),
    (["--terrain", "{tmp}/dem.npz", "--terrain-seed", "3"], "--terrain-seed applies to"),
])
def test_bad_arguments_one_line(tmp_path, capsys, extra, needle):
    (tmp_path / "bad.toml").write_text(BAD_TOML)
    (tmp_path / "unknown.toml").write_text("[ga]\npopulations = 3\n")
    out = tmp_path / "out"
    argv = ["plan", *SETTINGS, *[a.format(tmp=tmp_path) for a in extra], "--out", str(out)]
    rc = cli.main(argv)
    captured = capsys.readouterr()
    assert rc == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("jaxpath: error: ") and needle in lines[0]
    assert "Traceback" not in captured.err + captured.out
    assert not out.exists()


@pytest.mark.parametrize("argv, flag, hint", [
    (["plan", "--tourn", "3"], "--tourn", "--tournament"),  # not taken for --tournament
    (["plan", "--generation", "5"], "--generation", "--generations"),
    (["plan", "--gen=5"], "--gen", "--generations"),
    (["plan", "--pop", "20"], "--pop", "--population"),
    (["reproduce", "--qui"], "--qui", "--quick"),
])
def test_abbreviations_are_refused(capsys, tmp_path, argv, flag, hint):
    """No flag is taken for a longer one it abbreviates (allow_abbrev=False): the message
    names the unknown flag, the flag meant and the subcommand's help, and exits 2."""
    rc = cli.main([*argv, "--dry-run"] if argv[0] == "plan" else argv)
    err = capsys.readouterr().err
    assert rc == 2
    (line,) = err.strip().splitlines()
    assert line.startswith("jaxpath: error: unrecognized arguments: ")
    assert f"{flag}: did you mean {hint}?" in line
    assert line.endswith(f"(see 'jaxpath {argv[0]} --help')")


def test_every_parser_refuses_abbreviations():
    parser = cli.build_parser()
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    parsers = [parser, *(p for a in subs for p in a.choices.values())]
    assert {p.prog for p in parsers} == {"jaxpath", "jaxpath plan", "jaxpath reproduce"}
    assert all(p.allow_abbrev is False for p in parsers)


@pytest.mark.parametrize("command", ["plan", "reproduce"])
def test_an_unknown_flag_points_to_the_commands_help(capsys, command):
    rc = cli.main([command, "--no-such-flag", "1"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err == ("jaxpath: error: unrecognized arguments: --no-such-flag 1 (see "
                   f"'jaxpath {command} --help')\n")


def test_bench_is_not_a_command(capsys):
    assert cli.main(["bench", "--help"]) == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'bench'" in err and err.count("\n") == 1


def test_library_errors_during_the_run_are_one_line(monkeypatch, tmp_path, capsys):
    def bad_run(*args, **kwargs):
        raise ValueError("GASettings.something=3: a message\nover two lines")

    monkeypatch.setattr(jaxpath, "run", bad_run)
    rc = cli.main(["plan", *SMALL, "--no-progress", "--out", str(tmp_path / "out")])
    captured = capsys.readouterr()
    assert rc == 2
    assert captured.err == "jaxpath: error: GASettings.something=3: a message over two lines\n"


def test_no_command_is_an_error(capsys):
    assert cli.main([]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jaxpath: error:")


def test_reproduce_forwards(monkeypatch, tmp_path, capsys):
    from jaxpath import experiments

    calls = []

    def fake(out_dir, quick=False, progress=False):
        calls.append((out_dir, quick, progress))
        return {"summary": Path(out_dir) / "summary.json"}

    monkeypatch.setattr(experiments, "reproduce", fake)
    assert cli.main(["reproduce", "--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    assert calls == [(tmp_path, True, False)]
    assert cli.main(["reproduce"]) == 0
    assert calls[-1] == (Path("out/reproduce"), False, True)


def test_console_script_help():
    exe = shutil.which("jaxpath")
    if exe is None:
        candidate = Path(sys.executable).with_name("jaxpath")
        exe = str(candidate) if candidate.exists() else None
    if exe is None:
        pytest.skip("the jaxpath console script is not installed (pip install -e .)")
    env = {**os.environ, "JAX_PLATFORMS": "cpu"}
    p = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=120, env=env)
    assert p.returncode == 0, p.stderr
    assert "plan" in p.stdout and "reproduce" in p.stdout and "bench" not in p.stdout
    p = subprocess.run([exe, "plan", "--strategy", "nope"], capture_output=True, text=True,
                       timeout=120, env=env)
    assert p.returncode == 2
    assert p.stderr.startswith("jaxpath: error:") and "Traceback" not in p.stderr


def test_plan_fills_the_compilation_cache_and_reuses_it(tmp_path):
    cache = tmp_path / "cache"
    # Every program is cached (threshold 0): one near the default 0.5 s threshold would
    # be kept by one run and not the other, as their compile times swing.
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "JAXPATH_CACHE_DIR": str(cache),
           "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0"}
    cmd = [sys.executable, "-m", "jaxpath", "plan", *SMALL, "--no-progress"]
    first = subprocess.run([*cmd, "--out", str(tmp_path / "a")], capture_output=True,
                           text=True, timeout=600, env=env)
    assert first.returncode in (0, cli.NO_SAFE_PATH), first.stderr
    entries = sorted(p.name for p in cache.iterdir())
    assert any("scan" in e for e in entries) and any("init" in e for e in entries)
    second = subprocess.run([*cmd, "--out", str(tmp_path / "b")], capture_output=True,
                            text=True, timeout=600, env=env)
    assert second.returncode == first.returncode, second.stderr
    assert sorted(p.name for p in cache.iterdir()) == entries  # loaded, nothing new
    for name in ("path.csv", "curve.csv"):
        assert (tmp_path / "a" / name).read_text() == (tmp_path / "b" / name).read_text()


def test_use_host_devices_splits_the_cpu_only_before_jax_starts(monkeypatch):
    import jax

    from jaxpath import backend

    env = {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": ""}
    code = ("from jaxpath.backend import use_host_devices as u; import jax; "
            "print(u(3), u(5), jax.device_count(), u())")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, env=env)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["3", "3", "3", "3"]  # set once, then kept; in effect
    jax.devices()  # this process has started its backends: nothing changes any more
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    assert backend.use_host_devices(4) is None
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_enable_fast_math=false"
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=6")
    assert backend.use_host_devices() == 6  # the user's count stands
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match=f"count={bad!r}"):
            backend.use_host_devices(bad)


def test_an_impossible_mission_says_so_and_exits_with_its_status(tmp_path, monkeypatch):
    # A wall across the whole terrain, 60 above the ground: with the band 5..30 no path can
    # cross it. Every file is written; summary, result.json and plot titles agree.
    h = np.zeros((33, 33), np.float32)
    h[:, 15:18] = 60.0
    dem = tmp_path / "wall.npy"
    np.save(dem, h)
    titles = []
    from jaxpath import plotting

    real_save = plotting.save_figure

    def save(fig, path, **kw):
        titles.append((Path(path).name, fig._suptitle.get_text() if fig._suptitle else "",
                       [ax.get_title() for ax in fig.axes]))
        return real_save(fig, path, **kw)

    monkeypatch.setattr(plotting, "save_figure", save)
    out = tmp_path / "out"
    rc, stdout, stderr = _main(["plan", "--terrain", dem, "--source", 2, 16, 15,
                                "--destination", 30, 16, 15, "--seeds", 2,
                                "--generations", 20, "--population", 20, "--no-progress",
                                "--out", out])
    assert rc == cli.NO_SAFE_PATH == 3, stderr
    assert stdout.startswith("verdict: NOT SAFE: none of 2 run(s) certified")
    last = stdout.strip().splitlines()[-1]
    assert last.startswith("no safe path found: best run (seed ")
    assert "try " in last
    meta = json.loads((out / "result.json").read_text())
    assert meta["verdict"]["safe"] is False and meta["verdict"]["safe_runs"] == 0
    assert not any(run["dense_feasible"] for run in meta["runs"])
    for name in FILES:
        assert (out / name).is_file(), name
    assert len(titles) == 3
    for name, sup, axes in titles:
        assert "NOT SAFE" in sup or any("NOT SAFE" in t for t in axes), (name, sup, axes)
