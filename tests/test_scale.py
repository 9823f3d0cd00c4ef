"""Scaling out: runs sharded over several devices, and seeds shared by several processes,
equal the single-device, single-process run.

The device count and ``jax.distributed`` must be set before JAX starts, so every compared
run is a fresh subprocess (the same tiny worker script, compiled as users' programs are:
with XLA's optimisations off, the partitioned program rounds coordinates differently) that
saves its result with
``jaxpath.save_result``; the test compares the files.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import jax
import numpy as np
import pytest

import jaxpath
from jaxpath import distributed, planner

TIMEOUT = 240  # seconds, for each group of subprocesses started together

WORKER = textwrap.dedent('''
    import sys
    import jax
    mode, out = sys.argv[1], sys.argv[2]
    if mode == "dist":
        from jaxpath import distributed
        distributed.initialize(f"127.0.0.1:{sys.argv[3]}", num_processes=2,
                               process_id=int(sys.argv[4]), initialization_timeout=120)
    import jax.numpy as jnp
    import numpy as np
    import jaxpath
    from jaxpath import CostSettings, GASettings

    def hill(seed):
        return jaxpath.terrain.hill(size=16, iterations=10, min_radius=2, max_radius=5,
                                    height_range=20.0, seed=seed)

    t = hill(1)
    H = np.asarray(t.heights)
    src, dst = (2.0, 2.0, float(H[2, 2]) + 7.0), (13.0, 13.0, float(H[13, 13]) + 7.0)
    cs = CostSettings(d_min=2.0, d_max=12.0, samples=16, min_points=4, max_points=8)
    gs = GASettings(population=16, generations=10, n_init=5, offspring_pairs=2)
    seeds, strategies = [0, 1, 2, 3, 4], [0, 1, 2, 3, 3]  # 5: padded on 2 devices/processes
    kw = dict(seeds=seeds, strategies=strategies, chunk=5)
    if mode == "dist":
        distributed.run_distributed(t, src, dst, cs, gs, out=out + "_dist", **kw)
    else:
        assert len(jax.devices()) == int(sys.argv[3]), jax.devices()
        jaxpath.save_result(jaxpath.run(t, src, dst, cs, gs, **kw), out + "_one")
        # A batch of terrains (one per seed), sharded with the seeds.
        ts = jax.tree.map(lambda *x: jnp.stack(x), *[hill(1 + i % 2) for i in seeds])
        top = np.asarray(ts.heights)[:, [2, 13], [2, 13]].max(axis=0) + 7.0
        src, dst = (2.0, 2.0, float(top[0])), (13.0, 13.0, float(top[1]))
        jaxpath.save_result(jaxpath.run(ts, src, dst, cs, gs, **kw), out + "_batch")
''')

# Float sums and divisions may differ in the last bit between a program compiled for one
# device and its SPMD-partitioned form (XLA fuses and simplifies them differently), so the
# costs and raw terms are compared to float tolerance; every decision (the chromosomes,
# counts, verdicts, keys) must still be bit-identical.
FLOATS = ("final.cost", "final.rank", "history.best_cost", "history.mean_cost",
          "final.raw", "final.scaled", "history.best_terms", "best_terms", "best_normalised",
          "best_cost")


def _env(devices: int) -> dict[str, str]:
    env = dict(os.environ)
    flags = [f for f in env.get("XLA_FLAGS", "").split()
             if "xla_force_host_platform_device_count" not in f]
    if devices > 1:
        flags.append(f"--xla_force_host_platform_device_count={devices}")
    env.update(XLA_FLAGS=" ".join(flags), JAX_PLATFORMS="cpu", PYTHONPATH=os.pathsep.join(
        [str(Path(__file__).resolve().parents[1]), env.get("PYTHONPATH", "")]))
    return env


def _run_all(commands: list[tuple[list[str], dict[str, str]]]) -> None:
    """Start the subprocesses together; wait for all (bounded), fail with their output."""
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True) for cmd, env in commands]
    outs, deadline = [], time.monotonic() + TIMEOUT
    try:
        for p in procs:
            outs.append(p.communicate(timeout=max(1.0, deadline - time.monotonic()))[0])
    except subprocess.TimeoutExpired:
        for p in procs:
            p.kill()
        pytest.fail(f"a worker ran past {TIMEOUT} s")
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    for p, out in zip(procs, outs, strict=True):
        assert p.returncode == 0, f"worker {p.args} failed:\n{out[-4000:]}"


def _worker(tmp: Path) -> Path:
    script = tmp / "worker.py"
    script.write_text(WORKER)
    return script


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _arrays(stem: Path) -> dict[str, np.ndarray]:
    with np.load(stem.with_suffix(".npz")) as z:
        return {k: z[k] for k in z.files}


def _assert_same(a: Path, b: Path, exact: bool) -> None:
    x, y = _arrays(a), _arrays(b)
    assert x.keys() == y.keys()
    assert x["seeds"].tolist() == [0, 1, 2, 3, 4]
    for k in x:
        if exact or k not in FLOATS:
            np.testing.assert_array_equal(x[k], y[k], err_msg=k)
        else:
            np.testing.assert_allclose(x[k], y[k], rtol=1e-5, atol=1e-6, err_msg=k)
    ja, jb = (json.loads(p.with_suffix(".json").read_text()) for p in (a, b))
    assert ja["dense_samples"] == jb["dense_samples"]
    if exact:
        assert ja["runs"] == jb["runs"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    """One process with one device (``ref_*``), then one with two (``two_*``; one after the
    other: at the same time they are slower on two cores)."""
    tmp = tmp_path_factory.mktemp("scale")
    script = str(_worker(tmp))
    _run_all([([sys.executable, script, "single", str(tmp / "ref"), "1"], _env(1))])
    _run_all([([sys.executable, script, "single", str(tmp / "two"), "2"], _env(2))])
    return tmp


def test_two_host_devices_equal_one_device(runs):
    for kind in ("one", "batch"):
        _assert_same(runs / f"ref_{kind}", runs / f"two_{kind}", exact=False)


def test_two_processes_equal_one_process(runs, tmp_path):
    script, port = _worker(tmp_path), str(_free_port())
    _run_all([([sys.executable, str(script), "dist", str(tmp_path / "d"), port, str(i)],
               _env(1)) for i in (0, 1)])
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith("d_")) == [
        "d_dist.json", "d_dist.npz"]
    _assert_same(runs / "ref_one", tmp_path / "d_dist", exact=True)
    r = jaxpath.load_result(tmp_path / "d_dist")
    assert r.best_points.shape[0] == 5 and r.history.best_cost.shape == (5, 10)


def test_mesh_and_shares():
    assert planner.run_mesh(None) is None or len(jax.local_devices()) > 1
    assert planner.run_mesh(1) is None
    mesh = planner.run_mesh(jax.local_devices()[:1], runs=3)
    assert mesh.axis_names == (planner.RUNS,) and mesh.size == 1
    for bad in (0, len(jax.local_devices()) + 1, ["cpu"], []):
        with pytest.raises(ValueError):
            planner.run_mesh(bad)
    padded = planner.pad_runs((np.arange(3), np.arange(6).reshape(3, 2)), 4)
    assert padded[0].tolist() == [0, 1, 2, 2] and padded[1][-1].tolist() == [4, 5]
    assert [distributed.share(5, 2, i) for i in (0, 1)] == [slice(0, 3), slice(3, 6)]
    assert distributed.share(4, 4, 3) == slice(3, 4)
