"""Scale-out of the Monte Carlo over devices and processes with JAX's own runtime.

* Devices: `monte_carlo` splits every chunk of realisations over the local devices with
  `jax.shard_map` on a 1-D mesh (axis "realisation"), so each device runs its own solver
  loop (an auto-sharded while loop would synchronise the devices at every step; diffrax
  issue 407). On CPU, importing railjax makes one XLA device of every core the process may
  run on (`use_all_cores`: its affinity mask), unless the user chose already:
  `JAX_NUM_CPU_DEVICES=k` (or XLA_FLAGS=--xla_force_host_platform_device_count=k) makes k.
  One device runs through the same shard_map (a mesh of one), so the per-device program is
  the same whatever the device count, and so are the results, bit for bit.
* Processes: after `initialize(...)` (a thin wrapper of `jax.distributed.initialize`, CPU
  collectives by gloo), process p of P computes the chunks whose position in the run's list of
  (speed, chunk) pairs is p modulo P; the per-realisation results are then all-gathered
  (`jax.experimental.multihost_utils.process_allgather`), so every process ends with the whole
  result, identical to a single-process run with the same key.

Launch on one machine (N processes on a loopback coordinator), with the CLI:

    for i in 0 1; do railjax sts ... --coordinator 127.0.0.1:12355 --num-processes 2 --process-id $i & done; wait

On a SLURM cluster, `railjax sts ... --distributed` in an `srun` step: `jax.distributed.initialize()`
reads the coordinator, process count and id from SLURM's environment (README, "Running at scale").
"""

from __future__ import annotations

import os

import jax
import numpy as np


def available_cores() -> int:
    """The number of cores this process may run on (its CPU affinity mask where the OS has one)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def use_all_cores() -> int | None:
    """Make one XLA CPU device of each core this process may run on (`available_cores`).

    Does nothing (returns None) where the user chose already: `JAX_NUM_CPU_DEVICES` (or the
    `jax_num_cpu_devices` config) or `--xla_force_host_platform_device_count` in XLA_FLAGS,
    or where JAX's backends have started (the device count can no longer change). Called on
    `import railjax`; returns the device count it set.
    """
    from jax._src import xla_bridge

    if os.environ.get("JAX_NUM_CPU_DEVICES") or jax.config.jax_num_cpu_devices != -1:
        return None
    if "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return None
    if xla_bridge.backends_are_initialized():
        return None
    cores = available_cores()
    jax.config.update("jax_num_cpu_devices", cores)
    return cores


def initialize(coordinator_address: str | None = None, num_processes: int | None = None, process_id: int | None = None, **kwargs) -> None:
    """Join a multi-process run: `jax.distributed.initialize` with CPU collectives by gloo.

    With no arguments the cluster environment (SLURM, Open MPI, ...) is auto-detected. Must be
    called before any other JAX computation in the process.
    """
    if num_processes is not None and (not isinstance(num_processes, int) or num_processes < 1):
        raise ValueError(f"num_processes = {num_processes!r} is not allowed; it must be an integer >= 1.")
    if process_id is not None and num_processes is not None and not (0 <= process_id < num_processes):
        raise ValueError(f"process_id = {process_id!r} is not allowed; it must be in 0 .. {num_processes - 1}.")
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    jax.distributed.initialize(coordinator_address=coordinator_address, num_processes=num_processes, process_id=process_id, **kwargs)


def process_index() -> int:
    return jax.process_index()


def process_count() -> int:
    return jax.process_count()


def my_items(items: list, index: int | None = None, count: int | None = None) -> list:
    """The items of `items` that this process computes: those at positions p, p + P, ..."""
    index = jax.process_index() if index is None else index
    count = jax.process_count() if count is None else count
    return items[index::count]


def local_mesh(devices=None):
    """1-D mesh (axis "realisation") over the given devices (default: all local devices); a
    mesh of one device too, so that one device runs the same sharded program as many."""
    devices = jax.local_devices() if devices is None else list(devices)
    if not devices:
        raise ValueError("devices = [] is not allowed; give at least one device (default: all local devices).")
    return jax.sharding.Mesh(np.asarray(devices), ("realisation",))


def gather_items(items: list, computed: dict, template: dict) -> dict:
    """All-gather per-item arrays over processes: every process passes the dict {item: arrays}
    of the items it computed (`my_items(items)`) and gets the dict for all `items`.

    template: {name: (shape, dtype)} of one item's arrays, the same on every process; an item
    with fewer rows (the last chunk) is padded with zeros to that shape.
    """
    count = jax.process_count()
    if count == 1:
        return dict(computed)
    from jax.experimental import multihost_utils

    per = -(-len(items) // count)  # items per process, padded
    mine = my_items(items)
    stacked = {}
    for name, (shape, dtype) in template.items():
        buf = np.zeros((per, *shape), dtype=dtype)
        for j, item in enumerate(mine):
            value = computed[item][name]
            buf[j, : len(value)] = value
        stacked[name] = buf
    gathered = multihost_utils.process_allgather(stacked, tiled=False)  # {name: (P, per, ...)}
    out = {}
    for p in range(count):
        for j, item in enumerate(my_items(items, p, count)):
            out[item] = {name: np.asarray(gathered[name][p, j]) for name in template}
    return out
