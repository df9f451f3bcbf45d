"""A build that would not fit in memory is refused with its estimate before it allocates."""

import numpy as np
import pytest

from cargo_prm.errors import InputError
from cargo_prm.local_planner import StraightLine
from cargo_prm.memory import available_bytes, check_fits, format_bytes
from cargo_prm.roadmap import Roadmap
from cargo_prm.space import Space


class Free:
    def points_free(self, p):
        return np.ones(len(p), dtype=bool)

    def segments_free(self, a, b):
        return np.ones(len(a), dtype=bool)

    def fingerprint(self):
        return "free"


def planner():
    space = Space(np.zeros(2), np.full(2, 10.0))
    return space, StraightLine(space, Free())


def test_node_count_alone_is_refused_before_sampling():
    space, pl = planner()
    with pytest.raises(InputError, match=r"1,000,000,000 nodes .* needs about .* [GT]iB .* "
                                         r"available; use fewer --nodes"):
        Roadmap.build(space, pl, 10**9, connection_distance=1.0)  # would take minutes to sample


def test_candidate_pairs_are_counted_and_refused_past_the_limit():
    space, pl = planner()
    rm = Roadmap.build(space, pl, 2000, connection_distance=1.0)
    needed = rm.estimate_build_bytes(2000, rm.stats["candidates"])
    # the count before listing equals the pairs then listed (all 2,000 nodes counted) ...
    assert rm.count_candidates(0, sample=4096) == rm.stats["candidates"]
    # ... and an estimate from 500 of them is within a few percent
    assert rm.count_candidates(0, sample=500) == pytest.approx(rm.stats["candidates"], rel=0.05)
    node_only = rm.estimate_build_bytes(2000, 0)
    with pytest.raises(InputError,
                       match=r"connection distance 1: [0-9,]+ candidate edges, needs about"):
        Roadmap.build(space, pl, 2000, connection_distance=1.0,
                      memory_limit=(node_only + needed) / 2)
    Roadmap.build(space, pl, 2000, connection_distance=1.0, memory_limit=needed * 1.01)


def test_pairs_too_many_for_memory_are_refused_before_sampling(monkeypatch):
    import cargo_prm.roadmap

    def no_sampling(*args, **kwargs):
        raise AssertionError("sampled before refusing")

    monkeypatch.setattr(cargo_prm.roadmap, "sample_free", no_sampling)
    space, pl = planner()
    with pytest.raises(InputError, match=r"at least [0-9,]+ candidate edges, needs about"):
        Roadmap.build(space, pl, 10**7, connection_distance=5.0)  # ~4e12 pairs in a 10 x 10 box
    with pytest.raises(InputError, match=r"a smaller --k"):
        Roadmap.build(space, pl, 10**8, k=200, memory_limit=100 * 2**30)


def test_limit_and_formatting():
    assert available_bytes() > 2**20
    assert format_bytes(35.8 * 2**30) == "35.8 GiB"
    with pytest.raises(InputError, match="about 2.0 KiB of memory, more than the 1.0 KiB"):
        check_fits(2048, "x", "y", limit=1024)


def test_refusal_suggests_only_the_options_of_this_build():
    space, pl = planner()
    with pytest.raises(InputError) as radius:
        Roadmap.build(space, pl, 10**7, connection_distance=5.0)
    assert "--connection-distance" in str(radius.value) and "--k" not in str(radius.value)
    with pytest.raises(InputError) as knn:
        Roadmap.build(space, pl, 10**8, k=200, memory_limit=100 * 2**30)
    assert "--k" in str(knn.value) and "--connection-distance" not in str(knn.value)
    rm = Roadmap.build(space, pl, 2000, connection_distance=1.0)
    node_only = rm.estimate_build_bytes(2000, 0)
    with pytest.raises(InputError) as counted:  # the second check, after counting the pairs
        Roadmap.build(space, pl, 2000, connection_distance=1.0, memory_limit=node_only * 1.01)
    assert "--connection-distance" in str(counted.value) and "--k" not in str(counted.value)
