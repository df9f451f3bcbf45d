"""Sharding edge validation behind ``LocalPlanner.connect``: the logic, without Ray (the
2-worker Ray build is tests/indoor/test_prm_rl_ray.py, marked slow)."""

import socket
import subprocess
import sys

import numpy as np
import pytest

from cargo_prm import EdgeBatch, Roadmap, StraightLine
from cargo_prm.errors import InputError
from cargo_prm.sharding import (
    SerialExecutor,
    ShardedPlanner,
    check_address,
    shard_bounds,
    sharded,
)


class CountingPlanner(StraightLine):
    """Straight lines that count the edges judged (as ``rollout_steps``) and the calls."""

    batch_edges = 7

    def __init__(self, space, checker):
        super().__init__(space, checker)
        self.rollout_steps = 0
        self.calls = []
        self.progress = lambda done, total: None

    def connect(self, a, b):
        self.calls.append(len(np.atleast_2d(a)))
        self.rollout_steps += 10 * len(np.atleast_2d(a))
        return super().connect(a, b)


@pytest.mark.parametrize("m,workers,largest", [(0, 2, 5), (1, 4, 5), (10, 2, 100), (10, 3, 100),
                                               (101, 2, 10), (7, 7, 1), (1000, 1, 64)])
def test_shards_cover_every_edge_once_in_order(m, workers, largest):
    bounds = shard_bounds(m, workers, largest)
    covered = np.concatenate([np.arange(lo, hi) for lo, hi in bounds]) if bounds else []
    assert np.array_equal(covered, np.arange(m))
    sizes = [hi - lo for lo, hi in bounds]
    if m:
        assert max(sizes) <= max(largest, 1) and max(sizes) - min(sizes) <= 1
        assert len(bounds) >= min(m, workers)


def test_sharded_build_equals_the_single_process_build(disc_world):
    space, checker, _ = disc_world
    alone = CountingPlanner(space, checker)
    single = Roadmap.build(space, alone, 150, connection_distance=2.0, seed=5)
    inner = CountingPlanner(space, checker)
    wrapped = ShardedPlanner(inner, SerialExecutor(workers=3))
    assert wrapped.batch_edges == 21 and wrapped.fingerprint() == alone.fingerprint()
    shard = Roadmap.build(space, wrapped, 150, connection_distance=2.0, seed=5)
    for key in ("nodes", "edges", "cost", "success_rate"):
        assert np.array_equal(getattr(shard, key), getattr(single, key))
    shipped = wrapped._shipped
    assert shipped is not inner and shipped.progress is None  # no callback goes to workers
    assert max(shipped.calls) <= 7 and sum(shipped.calls) == single.stats["candidates"]
    assert wrapped.rollout_steps == 10 * single.stats["candidates"]


def test_empty_and_odd_calls(disc_world):
    space, checker, planner = disc_world
    wrapped = ShardedPlanner(planner, SerialExecutor(workers=4), largest_shard=3)
    empty = wrapped.connect(np.zeros((0, 2)), np.zeros((0, 2)))
    assert empty.ok.shape == (0,)
    a = np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 9.0]])
    b = np.array([[9.0, 9.0], [1.0, 2.0], [3.0, 9.0]])
    got, want = wrapped.connect(a, b), planner.connect(a, b)
    assert isinstance(got, EdgeBatch)
    assert np.array_equal(got.ok, want.ok) and np.array_equal(got.cost, want.cost)


def test_ray_addresses_are_checked_before_ray_is_asked():
    for bad in ("nonsense", "host:", ":6379", "host:99999"):
        with pytest.raises(InputError, match="HOST:PORT"):
            check_address(bad)
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(InputError, match="no Ray cluster answers"):
        check_address(f"127.0.0.1:{port}", timeout=2.0)


def test_the_single_machine_path_never_imports_ray(disc_world):
    _, _, planner = disc_world
    same, release = sharded(planner)
    assert same is planner
    release()
    code = ("import sys, cargo_prm.sharding, cargo_prm.lazy, cargo_prm.cli; "
            "assert 'ray' not in sys.modules, 'ray imported'")
    subprocess.run([sys.executable, "-c", code], check=True)
