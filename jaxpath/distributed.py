"""Several processes (on one host or many) share a batch of seeds through ``jax.distributed``.

Every process takes a contiguous share of the seeds and runs it locally with
:func:`jaxpath.run`'s program (over its own devices; no collectives inside the GA). The final
states and records are then gathered to every process with
``jax.experimental.multihost_utils.process_allgather``; process 0 re-checks the best paths on
the dense curve and writes one result with :func:`jaxpath.save_result` (atomically). The
result equals a single-process run of the same seeds.

Usage, one command per process (``i`` = 0 .. N-1)::

    import jaxpath
    from jaxpath import distributed
    distributed.initialize("10.0.0.1:12345", num_processes=N, process_id=i)
    result = distributed.run_distributed(terrain, src, dst, cs, gs, range(64), "out/run")
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Sequence
from pathlib import Path

import jax
import numpy as np

from jaxpath import io, planner
from jaxpath.costs import CostSettings
from jaxpath.ga import GASettings
from jaxpath.result import Result
from jaxpath.terrain import Terrain

__all__ = ["initialize", "run_distributed", "share"]


def initialize(coordinator_address: str, num_processes: int, process_id: int, *,
               cpu_collectives: str | None = "gloo", **kwargs) -> None:
    """``jax.distributed.initialize`` for a CPU or GPU process, before any other JAX work.

    ``coordinator_address`` is ``host:port`` of process 0 (it listens there). On CPU the
    gather needs cross-process collectives: ``cpu_collectives`` sets
    ``jax_cpu_collectives_implementation`` (``"gloo"``; ``None`` leaves it alone).
    ``kwargs`` go to ``jax.distributed.initialize`` (e.g. ``local_device_ids``,
    ``initialization_timeout``).
    """
    if cpu_collectives is not None:
        jax.config.update("jax_cpu_collectives_implementation", cpu_collectives)
    jax.distributed.initialize(coordinator_address=coordinator_address,
                               num_processes=num_processes, process_id=process_id, **kwargs)


def share(runs: int, num_processes: int, process_id: int) -> slice:
    """Process ``process_id``'s contiguous share of ``runs`` runs padded to a multiple of
    ``num_processes``: ``slice(process_id * k, (process_id + 1) * k)``, ``k = ceil(runs /
    num_processes)`` (indices past ``runs - 1`` are copies of the last run)."""
    k = -(-runs // num_processes)
    return slice(process_id * k, (process_id + 1) * k)


def run_distributed(
    terrain: Terrain,
    source,
    destination,
    cost_settings: CostSettings,
    ga_settings: GASettings,
    seeds: int | Sequence[int] | np.ndarray,
    out: str | Path | None,
    *,
    strategies: str | int | Sequence[str | int] | None = None,
    chunk: int | None = None,
    progress: bool = False,
    devices: int | Sequence[jax.Device] | None = None,
) -> Result | None:
    """:func:`jaxpath.run` with the seeds shared out over the ``jax.distributed`` processes.

    Call it in every process with the same arguments (after :func:`initialize`; in a single
    process it is ``jaxpath.run`` plus ``save_result``). Process ``p`` of ``P`` runs the
    seeds ``share(len(seeds), P, p)`` (padded with copies of the last seed) on its local
    ``devices`` (as in :func:`jaxpath.run`), the final states and records are gathered, and
    process 0 picks the best paths, writes ``out`` (``out.npz`` + ``out.json``, via
    :func:`jaxpath.save_result`, unless ``out`` is ``None``) and returns the
    :class:`~jaxpath.Result`; the other processes return ``None`` once it is written.
    A batch of terrains (one per seed) is shared out with its seeds.
    """
    from jax.experimental import multihost_utils

    t0 = time.perf_counter()
    # Every process checks everything it is given, so a bad input fails everywhere instead
    # of leaving the others waiting in the gather.
    inputs = planner.check_inputs(terrain, source, destination, cost_settings, ga_settings,
                                  seeds, strategies)
    seeds, strat = inputs.seeds, inputs.strategies
    batched = terrain.heights.ndim == 3
    n_proc, pid = jax.process_count(), jax.process_index()
    part = share(seeds.size, n_proc, pid)
    size = part.stop - part.start
    padded = planner.pad_runs((seeds, strat, terrain) if batched else (seeds, strat),
                              size * n_proc)
    mine = jax.tree.map(lambda x: x[part], padded)
    local = dataclasses.replace(inputs, seeds=mine[0], strategies=mine[1],
                                terrain=mine[2] if batched else terrain)
    # Only process 0 picks the results, from all the runs.
    evo = planner.evolve(local, chunk=chunk, progress=progress and pid == 0, devices=devices,
                         result_runs=seeds.size if pid == 0 else 0)
    state, history = evo.state, evo.history
    if n_proc > 1:
        state, history = multihost_utils.process_allgather((state, history), tiled=True)
    state, history = jax.tree.map(lambda x: np.asarray(x)[: seeds.size], (state, history))
    result = None
    if pid == 0:
        result = planner.result_of(planner.Evolution(inputs, state, history), t0)
        if out is not None:
            io.save_result(result, out)
    if n_proc > 1:  # the file exists when any process returns
        multihost_utils.sync_global_devices("jaxpath.run_distributed: result written")
    return result
