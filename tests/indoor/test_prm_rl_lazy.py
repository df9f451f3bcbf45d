"""Lazy PRM-RL on the indoor robot: the shipped agent, a small map, few rollouts. Lazy and eager
validation answer the same queries with paths of the same reliability (and speed), and lazy
validates far fewer edges."""

import numpy as np
import pytest
import torch

from cargo_prm import NoPathError, Roadmap, query
from cargo_prm.lazy import EdgeEstimate, LazyRoadmap, QueryStats, lazy_query
from indoor.prm_rl import ROLLOUT_TASK, RLPlannerConfig, load_policy, make_rl_planner, robot_for
from indoor.world import IndoorWorld


@pytest.fixture(scope="module")
def setting():
    torch.set_num_threads(1)
    world = IndoorWorld.load()  # the shipped env2 map, 26 x 27 m
    robot = robot_for(world)
    planner = make_rl_planner(world, load_policy(None, robot=robot),
                              RLPlannerConfig(n_rollouts=6, threshold=0.6, confidence=None))
    # top speed with a three-sigma margin on the speed noise: never slower than the agent
    estimate = EdgeEstimate(speed=robot.v_max * (1 + 3 * robot.v_noise),
                            goal_radius=ROLLOUT_TASK.goal_radius)
    return world, planner, estimate


def test_lazy_and_eager_give_paths_of_the_same_reliability(setting):
    world, planner, estimate = setting
    eager = Roadmap.build(world.space, planner, 70, connection_distance=4.0, seed=3)
    lazy = LazyRoadmap.build(world.space, planner, 70, estimate=estimate,
                             connection_distance=4.0, seed=3)
    complete = LazyRoadmap.from_validated(eager)  # the eager roadmap, for the floor query
    rng = np.random.default_rng(5)
    free = world.raw.cell_center(*np.nonzero(~world.inflated.occupied)[::-1])
    answered = rounds = 0
    for _ in range(5):
        start, goal = free[rng.integers(len(free), size=2)]
        for objective in ("reliability", "cost"):
            try:
                want = query(eager, planner, start, goal, objective=objective)
            except NoPathError:
                with pytest.raises(NoPathError):
                    lazy_query(lazy, planner, start, goal, objective=objective,
                               estimate=estimate)
                continue
            stats = QueryStats()
            got = lazy_query(lazy, planner, start, goal, objective=objective,
                             estimate=estimate, stats=stats)
            rounds += stats.rounds
            answered += 1
            assert got.success_probability == pytest.approx(want.success_probability)
            assert got.cost == pytest.approx(want.cost)
        # the fastest path above a floor: the same from lazy and from eager verdicts
        try:
            want = lazy_query(complete, planner, start, goal, min_reliability=0.9,
                              estimate=estimate)
        except NoPathError:
            continue
        got = lazy_query(lazy, planner, start, goal, min_reliability=0.9, estimate=estimate)
        assert got.success_probability >= 0.9 and got.cost == pytest.approx(want.cost)
    assert answered >= 4 and rounds > answered  # some queries re-planned around rejections
    assert lazy.n_validated < 0.3 * lazy.n_candidates
