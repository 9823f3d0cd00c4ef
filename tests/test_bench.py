"""The benchmark script ``scripts/bench.py`` (and the NumPy baseline beside it).

The bench is not part of the library: it is loaded from ``scripts/`` by path. Only small
sizes run here; the figures themselves are not tested, only that every part runs, agrees
with the baseline and reports what it measured.
"""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "bench.py"


def _load_bench():
    spec = importlib.util.spec_from_file_location("jaxpath_scripts_bench", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)  # puts scripts/ on sys.path for its baseline
    return module


bench = _load_bench()


def test_help_from_the_repo_root():
    p = subprocess.run([sys.executable, "scripts/bench.py", "--help"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("usage: bench.py") and "--scaling" in p.stdout


def test_the_bench_uses_only_the_public_api():
    """No library internals: every ``jaxpath.X`` it names is public, and it imports
    neither the command line nor the library's old bench or baseline."""
    text = SCRIPT.read_text()
    allowed = {"run", "evaluate", "CostSettings", "GASettings", "STRATEGIES", "terrain",
               "presets", "backend", "io", "__version__", "__file__"}
    used = set(re.findall(r"\bjaxpath\.(\w+)", text))
    assert used <= allowed, used - allowed
    assert not re.search(r"\bjaxpath\.\w+\._", text)  # nothing private
    assert "from baseline import" in text


def test_quick_cost_json(capsys):
    rc = bench.main(["--quick", "--only", "cost", "--json", "--n", "32", "--min-time", "0.01"])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    report = json.loads(captured.out)
    assert {"machine", "cost", "quick", "jaxpath_version"} <= set(report)
    assert "ga" not in report and report["parts"] == ["cost"]
    for key in ("jax_version", "device", "cpu_count", "platform", "backend"):
        assert key in report["machine"]
    (row,) = report["cost"]["rows"]
    assert row["n"] == 32 and row["samples"] == 100 and row["neighbourhood"] == 1
    for key in ("jax_evaluate_per_s", "jax_device_per_s", "numpy_per_s", "speedup",
                "speedup_device"):
        assert row[key] > 0
    assert row["agree"] and row["max_abs_cost_diff"] <= 1e-3
    assert row["feasible_agree"] == 1.0
    assert row["timing"]["numpy"]["repeats"] >= 5


@pytest.mark.parametrize("argv, needle", [
    (["--only", "everything"], "invalid choice"),
    (["--rep", "5"], "unrecognized arguments: --rep"),  # not taken for --repeats
    (["--repeats", "2"], "--repeats must be >= 5"),
    (["--runs", "0"], "--runs must be >= 1"),
    (["--population", "3"], "population"),  # the library's own check
])
def test_bad_arguments_one_line(capsys, argv, needle):
    assert bench.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("bench.py: error:") and needle in err[0]
    assert err[0].endswith("(see 'python scripts/bench.py --help')")


def test_the_child_processes_run(monkeypatch):
    """The grid and compile children (targets b and c) at tiny sizes: they run in fresh
    processes on the installed API and report their timings."""
    monkeypatch.setenv("JAX_DISABLE_MOST_OPTIMIZATIONS", "1")  # compiles dominate here
    args = {"generations": 2, "population": 10, "seeds": 1, "offspring_pairs": 1,
            "cache_dir": None}
    grid = bench._run_child(bench._GRID_CHILD, args, timeout=300)
    assert grid["wall_s"] > 0
    names = [t["name"] for t in grid["child"]["terrains"]]
    assert names == ["terrain1", "terrain2"]
    assert [t["runs"] for t in grid["child"]["terrains"]] == [4, 4]
    comp = bench._run_child(bench._COMPILE_CHILD, {"generations": 2, "population": 10,
                                                    "seeds": 1},
                            env=bench._child_env(host_devices=False), timeout=300)
    child = comp["child"]
    assert child["setup"] == "terrain1" and child["runs"] == 4 and child["devices"] == 1
    assert child["first_s"] > child["warm_s"] > 0


def _fake_cost_row(n=4096, samples=100, side=128, rate=1e5):
    return {"n": n, "samples": samples, "neighbourhood": 1, "terrain_shape": [side, side],
            "jax_evaluate_per_s": rate, "jax_device_per_s": 2 * rate, "numpy_per_s": rate / 8,
            "speedup": 8.0, "speedup_device": 16.0, "agree": True, "max_abs_cost_diff": 0.0}


def test_scaling_files_and_targets_table(tmp_path):
    """The scaling files and the targets table, from made-up numbers (no timing here)."""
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
    child = {"import_s": 1.0, "terrains": [{"name": "terrain1", "run_s": 3.0, "n_init": 5}]}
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
        "grid": {"cold": proc, "cache_fill": proc, "cached": proc, "cache_bytes": 1e6},
        "compile": {"first_s": 3.5, "warm_s": 0.5, "compile_s": 3.0},
        "linear": {"repeats": 3, **lin}}
    row.update(device=1e6, numpy=1e4)
    targets["rows"].append({**row, "id": "a2", "device": 20.0, "unit": "x"})
    machine = {"jax_version": "x", "device": "cpu", "backend": "cpu", "cpu_usable": 2,
               "cpu_count": 2, "platform": "p"}
    text = bench.format_table({"jaxpath_version": "0", "quick": False, "machine": machine,
                               "targets": targets, "scaling": {**scaling, "files": files}})
    lines = text.splitlines()
    assert any(ln.startswith("a1 ") and " pass " in ln for ln in lines)
    assert any(ln.startswith("c ") and " FAIL " in ln for ln in lines)
    assert "GA wall time vs seeds" in text and "c: first call 3.50 s, warm 0.50 s" in text


