"""PRM-RL edges from policy rollouts, on a toy point robot with a noisy proportional agent."""

import numpy as np

from cargo_prm import Roadmap, Space, query
from cargo_prm.rollout import PolicyRollout
from tests.conftest import DiscWorld


class PointSim:
    """Point robots moving at the commanded velocity (m/s) plus noise and an eastward drift."""

    def __init__(self, batch, drift=0.0, dt=0.1, horizon=60):
        self.batch, self.drift, self.dt, self.horizon = batch, drift, dt, horizon

    def reset(self, starts, goals, rng):
        self.x, self.goal, self.rng, self.k = starts.copy(), goals.copy(), rng, 0
        return self.goal - self.x

    def step(self, actions):
        v = np.clip(actions, -1.0, 1.0) + self.rng.normal(0, 0.05, actions.shape)
        v[:, 0] += self.drift
        self.x = self.x + v * self.dt
        self.k += 1
        rel = self.goal - self.x
        ok = np.linalg.norm(rel, axis=1) < 0.2
        done = np.full(self.batch, self.k >= self.horizon)
        return rel, done, ok, np.zeros(self.batch, bool)

    def positions(self):
        return self.x

    def elapsed(self):
        return np.full(self.batch, self.k * self.dt)


class Proportional:
    def act(self, obs):
        return 2.0 * obs


def _planner(drift=0.0):
    space = Space(np.zeros(2), np.array([10.0, 10.0]))
    checker = DiscWorld([[5.0, 5.0]], [1.5])
    return PolicyRollout(space, checker, lambda b: PointSim(b, drift), Proportional(),
                         n_rollouts=10, threshold=0.8, max_distance=3.0, seed=1)


def test_free_edges_pass_blocked_and_far_edges_fail():
    planner = _planner()
    a = np.array([[1.0, 1.0], [3.0, 5.0], [1.0, 1.0]])
    b = np.array([[3.0, 2.0], [7.0, 5.0], [1.0, 9.0]])  # free, through the disc, too far
    res = planner.connect(a, b)
    assert res.ok.tolist() == [True, False, False]
    assert res.success_rate[0] == 1.0 and res.success_rate[1] == 0.0
    assert 0.5 < res.cost[0] < 3.0  # seconds of flight


def test_same_seed_same_verdicts_and_directed_edges_with_drift():
    planner = _planner(drift=0.6)  # against the drift the agent is slower but still arrives
    a = np.array([[2.0, 2.0], [4.0, 2.0]])
    b = np.array([[4.0, 2.0], [2.0, 2.0]])
    first, again = planner.connect(a, b), planner.connect(a, b)
    assert np.array_equal(first.success_rate, again.success_rate)
    assert first.cost[0] < first.cost[1]  # with the drift is faster than against it


def test_prm_rl_roadmap_is_directed_and_answers_queries():
    planner = _planner()
    roadmap = Roadmap.build(planner.space, planner, 120, connection_distance=2.5, seed=0)
    assert roadmap.directed and roadmap.n_edges > 0
    assert np.all(roadmap.success_rate >= 0.8)
    path = query(roadmap, planner, np.array([1.0, 1.0]), np.array([9.0, 9.0]))
    assert planner.checker.segments_free(path.waypoints[:-1], path.waypoints[1:]).all()
    assert path.success_probability >= 0.8 ** (path.n_waypoints - 1)


def test_a_rule_that_passes_nothing_rolls_nothing_and_is_batch_independent():
    """N = 6 at a 95 % bound of 0.85: even 6 of 6 (lower bound 0.61) fails, so every edge is
    refused unrolled, with success rate 0 whatever its batch (not cut by another edge's
    failure)."""
    space = Space(np.zeros(2), np.array([10.0, 10.0]))
    planner = PolicyRollout(space, DiscWorld([[5.0, 5.0]], [1.5]), lambda b: PointSim(b),
                            Proportional(), n_rollouts=6, threshold=0.85, max_distance=3.0,
                            seed=1, confidence=0.95)
    a = np.array([[1.0, 1.0], [3.0, 5.0]])
    b = np.array([[3.0, 2.0], [1.0, 5.0]])
    assert planner.min_successes() == 7
    res = planner.connect(a, b)
    assert not res.ok.any() and np.all(res.success_rate == 0.0) and planner.rollout_steps == 0
    assert np.array_equal(planner.connect(a[1:], b[1:]).success_rate, res.success_rate[1:])
