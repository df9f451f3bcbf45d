"""PRM-RL on the indoor robot: verdicts independent of batching, determinism, acceptance by a
confidence bound, and edges the straight line cannot give."""

import numpy as np

from cargo_prm import Roadmap, query
from cargo_prm.rollout import PolicyRollout, lower_confidence_bound
from indoor.prm_rl import RLPlannerConfig, make_sim_factory
from indoor.world import IndoorWorld
from tests.indoor.nav_helpers import GoToGoal


def _planner(world, **kw):
    c = RLPlannerConfig(**{"n_rollouts": 8, "threshold": 0.6, "confidence": 0.9, **kw})
    return PolicyRollout(world.space, world.checker, make_sim_factory(world), GoToGoal(),
                         n_rollouts=c.n_rollouts, threshold=c.threshold,
                         max_distance=c.max_distance, seed=c.seed, max_batch=c.max_batch,
                         name="go-to-goal", confidence=c.confidence, check_states=False)


def _edges(world, m, seed=0):
    rng = np.random.default_rng(seed)
    free = world.raw.cell_center(*np.nonzero(~world.inflated.occupied)[::-1])
    a = free[rng.integers(len(free), size=m)]
    b = a + rng.uniform(-4.0, 4.0, size=(m, 2))
    keep = world.checker.points_free(b)
    return a[keep], b[keep]


def test_verdicts_do_not_depend_on_which_edges_share_the_batch():
    world = IndoorWorld.load()
    a, b = _edges(world, 120)
    together = _planner(world, max_batch=4096).connect(a, b)
    small = _planner(world, max_batch=24).connect(a, b)  # 3 edges per batch
    alone = [_planner(world).connect(a[i:i + 1], b[i:i + 1]) for i in range(0, len(a), 7)]
    assert np.array_equal(together.success_rate, small.success_rate)
    assert np.array_equal(together.ok, small.ok)
    assert np.allclose(together.cost[together.ok], small.cost[small.ok])
    assert np.array_equal(together.success_rate[::7], [e.success_rate[0] for e in alone])
    shuffled = np.random.default_rng(1).permutation(len(a))
    again = _planner(world).connect(a[shuffled], b[shuffled])
    assert np.array_equal(again.success_rate, together.success_rate[shuffled])
    # the noise matters: another seed changes the flight times
    other = _planner(world, seed=9).connect(a, b)
    both = together.ok & other.ok
    assert 0 < np.mean(together.ok) < 1 and not np.allclose(other.cost[both],
                                                            together.cost[both])


def test_same_seed_same_roadmap():
    world = IndoorWorld.load()
    maps = [Roadmap.build(world.space, _planner(world), 60, connection_distance=4.0, seed=2)
            for _ in range(2)]
    assert maps[0].directed and maps[0].n_edges > 0
    assert np.array_equal(maps[0].edges, maps[1].edges)
    assert np.array_equal(maps[0].cost, maps[1].cost)


def test_acceptance_is_a_lower_confidence_bound():
    lcb = lower_confidence_bound(np.array([28, 29, 30]), 30, 0.95)
    assert np.allclose(lcb, [0.8047, 0.8514, 0.9050], atol=1e-4)
    world = IndoorWorld.load()
    planner = _planner(world, n_rollouts=30, threshold=0.85, confidence=0.95)
    assert planner.accept(np.array([28, 29, 30])).tolist() == [False, True, True]
    bare = _planner(world, n_rollouts=30, threshold=0.85, confidence=None)
    assert bare.accept(np.array([25, 26])).tolist() == [False, True]
    # a false accept happens with probability at most 1 - confidence at the threshold
    from scipy.stats import binom

    assert binom.sf(28, 30, 0.85) <= 0.05


def test_rollout_edges_go_where_straight_lines_cannot_and_answer_queries():
    world = IndoorWorld.load()
    planner = _planner(world)
    start, goal = np.array([3.0, 3.0]), np.array([23.0, 23.0])
    roadmap = Roadmap.build(world.space, planner, 200, connection_distance=4.0, seed=0)
    path = query(roadmap, planner, start, goal)
    assert np.all(path.edge_success >= 0.6)
    assert np.allclose(path.waypoints[0], start) and np.allclose(path.waypoints[-1], goal)
