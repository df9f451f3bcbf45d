"""The robot-agnostic executive on toy point robots: switching inside the radius, stopping on
collision and time-out, many paths at once."""

import numpy as np

from cargo_prm.executive import COLLISION, REACHED, TIMEOUT, Executive


class PointRobots:
    """Point robots moving at up to 1 m/s towards the commanded direction; a wall at x = 10."""

    def __init__(self, batch, dt=0.1, leg_limit=30.0):
        self.batch, self.dt, self.leg_limit = batch, dt, leg_limit
        self.switches = []

    def reset(self, starts, goals, rng=None):
        self.x, self.goal = starts.astype(float).copy(), goals.astype(float).copy()
        self.t, self.limit = np.zeros(len(starts)), np.full(len(starts), self.leg_limit)
        return self.goal - self.x

    def step(self, actions):
        v = np.clip(actions, -1, 1)
        self.x = self.x + v * self.dt
        self.t = self.t + self.dt
        bad = self.x[:, 0] >= 10.0
        ok = np.linalg.norm(self.goal - self.x, axis=1) < 0.05
        done = ok | bad | (self.t >= self.limit)
        return self.goal - self.x, done, ok, bad

    def positions(self):
        return self.x

    def elapsed(self):
        return self.t

    def set_goals(self, index, goals):
        self.switches.append((self.t[index].copy(), goals.copy()))
        self.goal[index] = goals
        self.limit[index] = self.t[index] + self.leg_limit
        return self.goal - self.x

    def select(self, keep):
        self.x, self.goal = self.x[keep], self.goal[keep]
        self.t, self.limit = self.t[keep], self.limit[keep]


class Straight:
    def act(self, obs):
        n = np.linalg.norm(obs, axis=1, keepdims=True)
        return obs / np.maximum(n, 1e-9) * np.minimum(n, 1.0)


def test_switches_inside_the_radius_and_stops_at_the_goal():
    path = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 4.0], [0.0, 4.0]])
    exe = Executive(switch_radius=0.5, goal_radius=0.2)
    res = exe.run(PointRobots(1), Straight(), [path], record=True)
    assert res.outcome.tolist() == [REACHED] and res.legs_done.tolist() == [3]
    trace = res.traces[0]
    # each intermediate waypoint is approached to within the switch radius, never much closer
    for wp in path[1:-1]:
        d = np.linalg.norm(trace - wp, axis=1)
        assert 0.4 < d.min() <= 0.5
    assert np.linalg.norm(trace[-1] - path[-1]) < 0.2
    # cutting corners: shorter than the polyline, longer than the chord
    assert 10 - 2 < res.path_length[0] < 10.0


def test_many_paths_at_once_with_collision_and_timeout():
    paths = [np.array([[0.0, 0.0], [2.0, 0.0]]),
             np.array([[8.0, 0.0], [12.0, 0.0]]),  # through the wall at x = 10
             np.array([[0.0, 0.0], [0.0, 50.0]]),  # 50 m leg, 30 s leg limit
             np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 0.0], [0.0, 0.0]])]
    sim = PointRobots(4)
    res = Executive(switch_radius=0.3, goal_radius=0.2, time_limit=100.0).run(
        sim, Straight(), paths)
    assert res.outcome.tolist() == [REACHED, COLLISION, TIMEOUT, REACHED]
    assert 1.5 < res.time[0] < 3.0 and 1.9 < res.time[1] < 2.2
    assert np.isclose(res.time[2], 30.0, atol=0.11)
    assert res.summary()["success"] == 0.5 and res.summary()["collisions"] == 1


def test_overall_time_limit():
    res = Executive(time_limit=5.0).run(PointRobots(1), Straight(),
                                        [np.array([[0.0, 0.0], [0.0, 20.0]])])
    assert res.outcome.tolist() == [TIMEOUT] and np.isclose(res.time[0], 5.0, atol=0.11)


def test_arrive_on_success_waits_for_the_simulator():
    """With ``arrive_on_success`` the last waypoint counts only when the simulator reports
    success (here: within 0.05 m), not when the robot is inside ``goal_radius``."""
    path = np.array([[0.0, 0.0], [3.0, 0.0]])
    plain = Executive(switch_radius=0.5, goal_radius=0.5).run(PointRobots(1), Straight(), [path])
    strict = Executive(switch_radius=0.5, goal_radius=0.5, arrive_on_success=True).run(
        PointRobots(1), Straight(), [path], record=True)
    assert plain.outcome.tolist() == strict.outcome.tolist() == [REACHED]
    assert plain.time[0] < strict.time[0]
    assert np.linalg.norm(strict.traces[0][-1] - path[-1]) < 0.05
