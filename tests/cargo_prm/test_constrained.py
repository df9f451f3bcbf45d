"""The fastest path above a reliability floor (label setting) against brute force."""

import math

import numpy as np
import pytest

from cargo_prm.constrained import constrained_shortest_path, reliability_budget
from cargo_prm.errors import InputError


def _brute_force(n, src, dst, cost, res, s, t, budget):
    """Least cost over every simple path (depth-first enumeration)."""
    out = [[] for _ in range(n)]
    for i, u in enumerate(src):
        out[u].append(i)
    best = (math.inf, None)

    def walk(v, seen, c, r, edges):
        nonlocal best
        if v == t:
            if r <= budget + 1e-9 and c < best[0]:
                best = (c, list(edges))
            return
        for i in out[v]:
            w = dst[i]
            if w not in seen:
                seen.add(w)
                edges.append(i)
                walk(w, seen, c + cost[i], r + res[i], edges)
                edges.pop()
                seen.remove(w)

    walk(s, {s}, 0.0, 0.0, [])
    return best


def _random_graph(rng, n, p):
    pairs = [(u, v) for u in range(n) for v in range(n) if u != v and rng.random() < p]
    src = np.array([u for u, _ in pairs], dtype=np.int64)
    dst = np.array([v for _, v in pairs], dtype=np.int64)
    cost = rng.uniform(0.5, 5.0, len(pairs))
    # fast edges tend to be unreliable, so the floor changes the answer
    rate = np.clip(1.0 - 0.3 * rng.random(len(pairs)) * (5.0 - cost) / 4.5, 0.01, 1.0)
    return src, dst, cost, -np.log(rate)


@pytest.mark.parametrize("seed", range(12))
def test_label_setting_finds_the_brute_force_optimum(seed):
    rng = np.random.default_rng(seed)
    n = 9
    src, dst, cost, res = _random_graph(rng, n, 0.35)
    checked = 0
    for floor in (0.99, 0.9, 0.75, 0.5, 0.2):
        budget = reliability_budget(floor)
        best_cost, _ = _brute_force(n, src, dst, cost, res, 0, n - 1, budget)
        found = constrained_shortest_path(n, src, dst, cost, res, 0, n - 1, budget)
        if math.isinf(best_cost):
            assert found is None
            continue
        checked += 1
        assert found is not None
        assert np.array_equal(dst[found[:-1]], src[found[1:]])  # a connected walk
        assert src[found[0]] == 0 and dst[found[-1]] == n - 1
        assert res[found].sum() <= budget + 1e-9
        assert cost[found].sum() == pytest.approx(best_cost, rel=1e-12)
    assert checked > 0


def test_the_floor_trades_speed_for_reliability():
    # 0 -> 1 -> 3 fast but 0.6 reliable; 0 -> 2 -> 3 slow and sure
    src, dst = np.array([0, 1, 0, 2]), np.array([1, 3, 2, 3])
    cost = np.array([1.0, 1.0, 3.0, 3.0])
    res = -np.log(np.array([0.6, 1.0, 1.0, 1.0]))
    assert constrained_shortest_path(4, src, dst, cost, res, 0, 3, reliability_budget(0.5)) \
        == [0, 1]
    assert constrained_shortest_path(4, src, dst, cost, res, 0, 3, reliability_budget(0.7)) \
        == [2, 3]
    res[2] = -np.log(0.5)
    assert constrained_shortest_path(4, src, dst, cost, res, 0, 3,
                                     reliability_budget(0.7)) is None


def test_floor_must_be_a_probability():
    for bad in (0.0, -0.5, 1.5, math.nan):
        with pytest.raises(InputError, match="min-reliability"):
            reliability_budget(bad)
    assert reliability_budget(1.0) == 0.0
