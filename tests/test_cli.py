"""The ``jaxpath`` command line (``plan``, ``reproduce``, ``bench``), in-process and installed.

Every planning test uses one small problem (33 x 33 terrain, population 20, 20 generations,
S = 32, 2 seeds) with identical settings, so the compiled program is shared between them.
"""

from __future__ import annotations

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
from jaxpath import cli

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
    assert rc == 0, stderr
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
        np.testing.assert_allclose([run["f1"], run["f2"], run["f3"], run["length"],
                                    run["cost"]], r.best_terms[i], rtol=1e-6)
        np.testing.assert_allclose([run["dense"][k] for k in ("f1", "f2", "f3", "length")],
                                   r.dense[i, :4], rtol=1e-6)

    best = cli.best_run(r)
    header, ctrl = _read_csv(out / "path.csv")
    assert header == ["index", "x", "y", "z", "ground", "clearance"]
    np.testing.assert_allclose(ctrl[:, 1:4], r.path(best), rtol=1e-5, atol=1e-3)
    np.testing.assert_allclose(ctrl[:, 5], ctrl[:, 3] - ctrl[:, 4], atol=1e-3)

    header, curve = _read_csv(out / "curve.csv")
    assert header == ["u", "x", "y", "z", "ground", "clearance"]
    assert curve.shape == (r.dense_samples, 6)
    np.testing.assert_allclose(curve[[0, -1], 1:4], r.path(best)[[0, -1]], atol=1e-2)
    ground = np.asarray(terrain.height(curve[:, 1], curve[:, 2]))
    np.testing.assert_allclose(curve[:, 4], ground, atol=1e-2)
    np.testing.assert_allclose(curve[:, 5], curve[:, 3] - curve[:, 4], atol=1e-3)
    return r


def test_plan_generated_terrain(planned):
    out, stdout, stderr = planned
    r = _check_outputs(out, cli.default_setup("hill", size=33).terrain)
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
    assert rc == 0, stderr
    r = _check_outputs(out, terrain)
    src, dst = r.path(0)[0], r.path(0)[-1]
    np.testing.assert_allclose(src, [3, 4, float(terrain.height(3, 4)) + 15], atol=1e-3)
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
    terrain = cli.default_setup("midpoint", size=33).terrain
    z = float(terrain.height(2, 2)) + 20
    np.testing.assert_allclose(eff["plan"]["source"], [2, 2, z], atol=1e-4)


def test_mode_sets_the_defaults_and_flags_override_it():
    from jaxpath.experiments import VECTORISED_COST, VECTORISED_GA

    modes = {}
    for mode in ("vectorised", "paper"):
        rc, stdout, stderr = _main(["plan", "--mode", mode, "--dry-run", "--size", "33"])
        assert rc == 0, stderr
        modes[mode] = tomllib.loads(stdout)
    vec, paper = modes["vectorised"], modes["paper"]
    assert vec["plan"]["mode"] == "vectorised"
    assert {k: vec["cost"][k] for k in VECTORISED_COST} == dict(VECTORISED_COST)
    assert {k: vec["ga"][k] for k in VECTORISED_GA} == dict(VECTORISED_GA)
    assert paper["cost"]["margin"] == 0.0 and paper["ga"]["offspring_pairs"] == 1
    assert paper["ga"]["ranking"] == "weighted" and paper["ga"]["strategy"] == "update"
    rc, stdout, _ = _main(["plan", "--dry-run", "--size", "33", "--margin", "1"])
    assert tomllib.loads(stdout)["cost"]["margin"] == 1.0  # a flag over the mode


def test_every_settings_field_is_a_flag():
    rc, stdout, _ = _main(["plan", "--help"])
    assert rc == 0
    for cls in (jaxpath.CostSettings, jaxpath.GASettings):
        for f in dataclasses.fields(cls):
            assert "--" + f.name.replace("_", "-") in stdout, f.name
    for flag in ("--min-angle", "--seeds", "--config", "--out", "--no-progress", "--terrain",
                 "--terrain-seed", "--size", "--source", "--destination", "--altitude"):
        assert flag in stdout


@pytest.mark.parametrize("argv", [[], ["plan"], ["reproduce"], ["bench"]])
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


def test_bench_quick_cost_json(capsys):
    rc = cli.main(["bench", "--quick", "--only", "cost", "--json", "--n", "32",
                   "--min-time", "0.01"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    report = json.loads(captured.out)
    assert {"machine", "cost", "quick", "jaxpath_version"} <= set(report)
    assert "ga" not in report
    for key in ("jax_version", "device", "cpu_count", "platform", "backend"):
        assert key in report["machine"]
    (row,) = report["cost"]["rows"]
    assert row["n"] == 32 and row["samples"] == 100 and row["neighbourhood"] == 1
    for key in ("jax_evaluate_per_s", "jax_kernel_per_s", "numpy_per_s", "speedup"):
        assert row[key] > 0
    assert row["agree"] and row["max_abs_cost_diff"] <= 1e-3
    assert row["timing"]["numpy"]["repeats"] >= 5


def _fake_cost_row(n=4096, samples=100, side=128, rate=1e5):
    return {"n": n, "samples": samples, "neighbourhood": 1, "terrain_shape": [side, side],
            "jax_evaluate_per_s": rate, "jax_kernel_per_s": 2 * rate, "numpy_per_s": rate / 8,
            "speedup": 8.0, "speedup_kernel": 16.0, "agree": True, "max_abs_cost_diff": 0.0}


def test_bench_scaling_files_and_targets_table(tmp_path):
    """The scaling files and the targets table, from made-up numbers (no timing here)."""
    from jaxpath import bench

    ga = [{"runs": r, "population": 64, "generations": 20, "first_s": 10.0 + r / 100,
           "warm_s": r / 100, "generation_runs_per_s": 2000.0} for r in (1, 4, 16)]
    scaling = {"quick": False, "settings": dict(bench.SCALING_FULL),
               "cost_vs_n": [_fake_cost_row(n=n) for n in (256, 1024, 4096)],
               "cost_vs_samples": [_fake_cost_row(samples=s) for s in (50, 100)],
               "cost_vs_terrain": [_fake_cost_row(side=s) for s in (128, 512)],
               "ga_vs_seeds": ga, "load_average": [[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]]}
    files = bench.write_scaling(scaling, tmp_path / "b", {"jax_version": "x", "device": "cpu"})
    assert json.loads(Path(files["json"]).read_text())["ga_vs_seeds"][2]["runs"] == 16
    assert Path(files["png"]).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in (tmp_path / "b").iterdir()) == ["scaling.json",
                                                                  "scaling.png"]
    row = bench._target("a1", "cost", 6e5, 5e5, ">=", "paths/s", "N=4096")
    assert row["pass"] is True
    assert bench._target("b3", "rss", 2e9, 1.5e9, "<", "bytes", "grid")["pass"] is False
    child = {"import_s": 1.0, "scan_programs": 2,
             "terrains": [{"name": "terrain1", "run_s": 3.0, "n_init": 5}]}
    proc = {"wall_s": 9.0, "peak_rss_bytes": 1e9, "child": child}
    lin = {k: {"runs": r, "population": p, "warm_s": 1.0}
           for k, r, p in (("base", 8, 200), ("seeds_x2", 16, 200),
                           ("population_half", 8, 100))}
    targets = {
        "quick": False, "load_average": [[1.0] * 3, [2.0] * 3],
        "rows": [row, bench._target("b3", "rss", 1e9, 1.5e9, "<", "bytes", "grid",
                                    per_process={"cold": 1e9}),
                 bench._target("c", "compile", 3.0, 2.0, "<=", "s", "t1",
                               ga_first_minus_warm_s=None)],
        "grid": {"cold": proc, "cache_fill": proc, "cached": proc, "jax_cache_only": proc,
                 "cache_bytes": 1e6},
        "compile": {"lower_s": 1.0, "compile_s": 2.0, "init_s": 1.0},
        "linear": {"repeats": 3, **lin}}
    row.update(kernel=1e6, numpy=1e4)
    targets["rows"].append({**row, "id": "a2", "kernel": 20.0, "unit": "x"})
    machine = {"jax_version": "x", "device": "cpu", "backend": "cpu", "cpu_usable": 2,
               "cpu_count": 2, "platform": "p"}
    text = bench.format_table({"jaxpath_version": "0", "quick": False, "machine": machine,
                               "targets": targets, "scaling": {**scaling, "files": files}})
    lines = text.splitlines()
    assert any(ln.startswith("a1 ") and " pass " in ln for ln in lines)
    assert any(ln.startswith("c ") and " FAIL " in ln for ln in lines)
    assert "GA wall time vs seeds" in text


def test_bench_bad_argument(capsys):
    assert cli.main(["bench", "--only", "everything"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("jaxpath: error:")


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
    assert "plan" in p.stdout and "reproduce" in p.stdout and "bench" in p.stdout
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
    assert first.returncode == 0, first.stderr
    entries = sorted(p.name for p in cache.iterdir())
    assert any("scan" in e for e in entries) and any("init" in e for e in entries)
    second = subprocess.run([*cmd, "--out", str(tmp_path / "b")], capture_output=True,
                            text=True, timeout=600, env=env)
    assert second.returncode == 0, second.stderr
    assert sorted(p.name for p in cache.iterdir()) == entries  # loaded, nothing new
    for name in ("path.csv", "curve.csv"):
        assert (tmp_path / "a" / name).read_text() == (tmp_path / "b" / name).read_text()


def test_an_unwritable_cache_folder_warns_and_plans_without_it(tmp_path, monkeypatch):
    import jax

    from jaxpath import compiler

    before = jax.config.jax_compilation_cache_dir
    jax.config.update("jax_compilation_cache_dir", None)
    try:
        blocker = tmp_path / "file"
        blocker.write_text("not a folder")
        monkeypatch.setenv("JAXPATH_CACHE_DIR", str(blocker / "cache"))
        with pytest.warns(UserWarning, match="no compilation cache"):
            assert compiler.use_cache() is None
        assert jax.config.jax_compilation_cache_dir is None
        monkeypatch.setenv("JAXPATH_CACHE_DIR", "")
        assert compiler.use_cache() is None  # off
    finally:
        jax.config.update("jax_compilation_cache_dir", before)


def test_use_host_devices_splits_the_cpu_only_before_jax_starts(monkeypatch):
    import jax

    from jaxpath import compiler

    env = {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": ""}
    code = ("from jaxpath.compiler import use_host_devices as u; import jax; "
            "print(u(3), u(5), jax.device_count(), u())")
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=120, env=env)
    assert p.returncode == 0, p.stderr
    assert p.stdout.split() == ["3", "3", "3", "3"]  # set once, then kept; in effect
    jax.devices()  # this process has started its backends: nothing changes any more
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_enable_fast_math=false")
    assert compiler.use_host_devices(4) is None
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_enable_fast_math=false"
    monkeypatch.setenv("XLA_FLAGS", "--xla_force_host_platform_device_count=6")
    assert compiler.use_host_devices() == 6  # the user's count stands
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match=f"count={bad!r}"):
            compiler.use_host_devices(bad)
