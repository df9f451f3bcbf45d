"""Edge validation sharded over workers, behind the same ``LocalPlanner.connect`` call.

PRM-RL's edge validation is embarrassingly parallel over edges. :class:`ShardedPlanner` wraps a
local planner: ``connect(a, b)`` cuts the m edges into contiguous shards, has an executor judge
them (each shard by a copy of the wrapped planner) and concatenates the verdicts in order.
:class:`SerialExecutor` judges shards in this process (tests, one core); :class:`RayExecutor`
hands them to Ray (https://www.ray.io) tasks, on a local Ray started with ``num_cpus=N`` or on
an existing cluster joined by address. Ray is imported only when a :class:`RayExecutor` is
made, so the single-machine path never pays for it (``import ray`` measured 0.27-0.31 s here).

Identical roadmaps. A shard's verdicts are those of the wrapped planner on that shard. When the
planner's verdict on an edge does not depend on the other edges of its call (a deterministic
planner such as :class:`~cargo_prm.local_planner.StraightLine`, or a
:class:`~cargo_prm.rollout.PolicyRollout` whose simulator declares ``keyed_noise``: noise
seeded by the edge), the sharded roadmap is identical to the single-process one for the same
seed. Other planners get verdicts that depend on the sharding (as they do on batching).

Clusters. Every worker must import the planner's code: on a local Ray the workers inherit this
process's environment (``PYTHONPATH`` included); on a cluster install the same cargo_prm on
every node.
"""

from __future__ import annotations

import copy
import math
import socket
import sys
import time
from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np

from cargo_prm.errors import InputError
from cargo_prm.local_planner import EdgeBatch, LocalPlanner

Shard = tuple[np.ndarray, np.ndarray]
Verdict = tuple[np.ndarray, np.ndarray, np.ndarray, int, float]


def judge_shard(planner: LocalPlanner, a: np.ndarray, b: np.ndarray) -> Verdict:
    """One shard's verdicts: ``(ok, cost, success_rate, rollout steps simulated, CPU seconds
    spent)``. Torch, when the planner uses it, runs on one thread (a worker owns one core)."""
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)
    cpu0 = time.process_time()
    before = int(getattr(planner, "rollout_steps", 0))
    batch = planner.connect(a, b)
    steps = int(getattr(planner, "rollout_steps", 0)) - before
    return (np.asarray(batch.ok, dtype=bool), np.asarray(batch.cost, dtype=float),
            np.asarray(batch.success_rate, dtype=float), steps, time.process_time() - cpu0)


class Executor(Protocol):
    """Judges shards with a planner, in parallel or not; results in the shards' order."""

    workers: int

    def judge(self, planner: LocalPlanner, shards: Sequence[Shard]) -> list[Verdict]:
        ...


class SerialExecutor:
    """Judges shards one after the other in this process."""

    def __init__(self, workers: int = 1) -> None:
        self.workers = int(workers)  # how many shards a call is cut into (at least)

    def judge(self, planner: LocalPlanner, shards: Sequence[Shard]) -> list[Verdict]:
        return [judge_shard(planner, a, b) for a, b in shards]

    def close(self) -> None:
        pass


def shard_bounds(m: int, workers: int, largest: int) -> list[tuple[int, int]]:
    """Contiguous ``(lo, hi)`` shards covering ``range(m)``: at least one per worker (when
    there are that many edges), none larger than ``largest``, sizes differing by at most one."""
    if m <= 0:
        return []
    count = min(m, max(int(workers), math.ceil(m / max(1, int(largest)))))
    edges = np.linspace(0, m, count + 1).round().astype(np.int64)
    return [(int(lo), int(hi)) for lo, hi in zip(edges[:-1], edges[1:], strict=True) if hi > lo]


class ShardedPlanner:
    """A local planner whose ``connect`` shards the edges over ``executor``'s workers.

    Args:
        planner: the planner that judges each shard. A shallow copy of it (without its
            ``progress`` callback) is made here and shipped to the workers once, so settings
            changed on ``planner`` afterwards (e.g. a per-query start) do not reach them:
            configure the planner before wrapping it.
        executor: :class:`SerialExecutor` or :class:`RayExecutor`.
        largest_shard: most edges per shard (default: the planner's ``batch_edges``, the
            edges one simulated batch holds).
        progress: called as ``progress(edges_done, edges_in_call)`` after each call.
    """

    def __init__(self, planner: LocalPlanner, executor: Executor,
                 largest_shard: int | None = None,
                 progress: Callable[[int, int], None] | None = None) -> None:
        self.planner, self.executor = planner, executor
        self._shipped = copy.copy(planner)  # what workers get: no callbacks into this process
        if hasattr(self._shipped, "progress"):
            self._shipped.progress = None
        self.space, self.checker = planner.space, planner.checker
        self.symmetric = planner.symmetric
        base = int(getattr(planner, "batch_edges", 4096))
        self.largest_shard = int(largest_shard or base)
        self.progress = progress
        self.rollout_steps = 0  # robot-steps simulated by the workers
        self.worker_cpu_s = 0.0  # CPU seconds the workers spent judging
        for name in ("max_distance", "n_rollouts"):  # what lazy building and reports read
            if hasattr(planner, name):
                setattr(self, name, getattr(planner, name))

    @property
    def batch_edges(self) -> int:
        """Edges per call from the roadmap: a full shard for every worker."""
        return self.largest_shard * max(1, self.executor.workers)

    def fingerprint(self) -> str:
        return self.planner.fingerprint()

    def connect(self, a: np.ndarray, b: np.ndarray) -> EdgeBatch:
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        m = len(a)
        bounds = shard_bounds(m, self.executor.workers, self.largest_shard)
        results = self.executor.judge(self._shipped, [(a[lo:hi], b[lo:hi]) for lo, hi in bounds])
        if not results:
            return EdgeBatch(np.zeros(0, dtype=bool), np.zeros(0), np.zeros(0))
        self.rollout_steps += sum(r[3] for r in results)
        self.worker_cpu_s += sum(r[4] for r in results)
        if self.progress is not None:
            self.progress(m, m)
        return EdgeBatch(ok=np.concatenate([r[0] for r in results]),
                         cost=np.concatenate([r[1] for r in results]),
                         success_rate=np.concatenate([r[2] for r in results]))


def check_address(address: str, timeout: float = 5.0) -> None:
    """A ``host:port`` (or ``ray://host:port``) Ray address must answer a TCP connection within
    ``timeout`` seconds; raises :class:`InputError` saying what to fix. ``auto`` is left to
    Ray (the cluster started on this machine)."""
    if address == "auto":
        return
    text = address.removeprefix("ray://")
    host, sep, port = text.rpartition(":")
    if not sep or not host or not port.isdigit() or not (0 < int(port) < 65536):
        raise InputError(f"--ray-address {address!r} is not HOST:PORT (e.g. 10.0.0.5:6379, "
                         "ray://10.0.0.5:10001 or auto)")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as exc:
        raise InputError(f"no Ray cluster answers at {address} ({exc.strerror or exc}); start "
                         "one with `ray start --head` or give its address") from None


class RayExecutor:
    """Judges shards as Ray tasks (one core each).

    Args:
        workers: start a local Ray with this many CPUs (None with ``address``).
        address: join the running cluster at this address instead (``HOST:PORT``,
            ``ray://HOST:PORT`` or ``auto``).
        object_store_bytes: object store of a local Ray (small: shards are small arrays).

    Raises:
        InputError: Ray is not installed, or no cluster answers at ``address``.
    """

    def __init__(self, workers: int | None = None, address: str | None = None,
                 object_store_bytes: int = 128 * 2**20) -> None:
        if (workers is None) == (address is None):
            raise InputError("give either --workers N (a local Ray) or --ray-address ADDR")
        if workers is not None and workers < 1:
            raise InputError(f"--workers must be at least 1, got {workers}")
        try:
            import ray
        except ImportError:
            raise InputError("Ray is not installed; install it with `pip install "
                             "'cargo-prm[ray]'` (or `pip install ray`)") from None
        import logging

        self._ray = ray
        self._started = False
        if address is not None:
            check_address(address)
            try:
                ray.init(address=address, logging_level=logging.ERROR, log_to_driver=False)
            except Exception as exc:  # Ray raises ConnectionError, RuntimeError, ...
                raise InputError(f"could not join the Ray cluster at {address}: "
                                 f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
                                 ) from None
            self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))
        else:
            # Ray nices its workers by 15 by default: on a machine shared with other work
            # they would get a fraction of the cores the user asked for. Here they run at
            # the command's own priority (``nice cargo-prm ...`` still applies to them).
            ray.init(num_cpus=int(workers), include_dashboard=False,
                     logging_level=logging.ERROR, log_to_driver=False,
                     object_store_memory=int(object_store_bytes),
                     _system_config={"worker_niceness": 0})
            self._started = True
            self.workers = int(workers)
        self._task = ray.remote(num_cpus=1)(judge_shard)
        self._planner_ref = None
        self._planner = None  # the planner behind _planner_ref (kept: no id reuse)

    def judge(self, planner: LocalPlanner, shards: Sequence[Shard]) -> list[Verdict]:
        ray = self._ray
        if self._planner is not planner:  # ship the planner once, not with every shard
            self._planner_ref, self._planner = ray.put(planner), planner
        futures = [self._task.remote(self._planner_ref, a, b) for a, b in shards]
        return ray.get(futures)

    def close(self) -> None:
        """Shut down the local Ray this executor started (a joined cluster keeps running)."""
        if self._ray.is_initialized():
            self._ray.shutdown()

    def __enter__(self) -> RayExecutor:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def sharded(planner: LocalPlanner, workers: int | None = None, address: str | None = None
            ) -> tuple[LocalPlanner, Callable[[], None]]:
    """The planner a command uses for ``--workers N`` / ``--ray-address ADDR``: ``planner``
    itself when neither is given (no Ray imported), else a :class:`ShardedPlanner` on a
    :class:`RayExecutor`. Returns it with the function that releases the workers."""
    if workers is None and address is None:
        return planner, lambda: None
    executor = RayExecutor(workers=workers, address=address)
    return ShardedPlanner(planner, executor), executor.close
