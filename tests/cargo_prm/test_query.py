import numpy as np
import pytest

from cargo_prm import EdgeBatch, InputError, NoPathError, Roadmap, Space, query
from tests.conftest import DiscWorld, OneWayPlanner


def _legs_free(checker, path):
    return checker.segments_free(path.waypoints[:-1], path.waypoints[1:]).all()


def test_path_joins_start_and_goal_through_free_legs(disc_world):
    space, checker, planner = disc_world
    rm = Roadmap.build(space, planner, 400, connection_distance=1.5, seed=0)
    start, goal = np.array([1.0, 1.0]), np.array([9.0, 9.0])
    path = query(rm, planner, start, goal)
    assert np.array_equal(path.waypoints[0], start) and np.array_equal(path.waypoints[-1], goal)
    assert path.node_ids[0] == -1 and path.node_ids[-1] == -1
    assert _legs_free(checker, path)
    assert path.length >= np.linalg.norm(goal - start)
    assert path.cost == pytest.approx(path.length)
    legs = np.linalg.norm(np.diff(path.waypoints, axis=0), axis=1)
    assert np.all(legs <= 1.5 + 1e-9)


def test_shortcut_smoothing_keeps_validity_and_never_lengthens(disc_world):
    space, checker, planner = disc_world
    rm = Roadmap.build(space, planner, 400, connection_distance=1.5, seed=0)
    raw = query(rm, planner, [1.0, 1.0], [9.0, 9.0])
    smooth = query(rm, planner, [1.0, 1.0], [9.0, 9.0], smooth=True)
    assert smooth.length <= raw.length + 1e-9
    assert smooth.n_waypoints < raw.n_waypoints
    assert _legs_free(checker, smooth)


def test_direct_connection_when_start_and_goal_see_each_other(disc_world):
    space, _, planner = disc_world
    rm = Roadmap.build(space, planner, 50, connection_distance=3.0, seed=0)
    path = query(rm, planner, [0.5, 0.5], [2.5, 0.5])
    assert path.n_waypoints == 2 and path.length == pytest.approx(2.0)


def test_bad_endpoints_are_input_errors(disc_world):
    space, _, planner = disc_world
    rm = Roadmap.build(space, planner, 50, connection_distance=2.0)
    with pytest.raises(InputError, match="inside an obstacle"):
        query(rm, planner, [5.0, 5.0], [9.0, 9.0])
    with pytest.raises(InputError, match="outside the map"):
        query(rm, planner, [1.0, 1.0], [11.0, 9.0])
    with pytest.raises(InputError):
        query(rm, planner, [1.0, np.nan], [9.0, 9.0])


def test_unreachable_goal_is_no_path(disc_world):
    space = Space(np.zeros(2), np.array([10.0, 10.0]))
    wall = DiscWorld([[5.0, y] for y in np.arange(-1.0, 11.5, 0.5)], [0.4] * 25)
    from cargo_prm import StraightLine

    planner = StraightLine(space, wall)
    rm = Roadmap.build(space, planner, 300, connection_distance=2.0, seed=0)
    with pytest.raises(NoPathError, match="not connected"):
        query(rm, planner, [1.0, 5.0], [9.0, 5.0])
    sparse = Roadmap.build(space, planner, 3, connection_distance=0.01, seed=0)
    with pytest.raises(NoPathError, match="no roadmap node"):
        query(sparse, planner, [1.0, 5.0], [9.0, 5.0])


def test_directed_roadmap_respects_edge_direction():
    space = Space(np.zeros(2), np.array([10.0, 10.0]))
    checker = DiscWorld([[5.0, 5.0]], [1.0])
    planner = OneWayPlanner(space, checker)
    rm = Roadmap.build(space, planner, 300, connection_distance=2.0, seed=1)
    path = query(rm, planner, [1.0, 5.0], [9.0, 5.0])
    assert np.all(np.diff(path.waypoints[:, 0]) >= 0)
    with pytest.raises(NoPathError):
        query(rm, planner, [9.0, 5.0], [1.0, 5.0])


class FlakyPlanner:
    """Straight lines whose success rate drops above y = 5.5 in the middle of the box."""

    symmetric = True

    def __init__(self, space, checker):
        self.space, self.checker = space, checker

    def connect(self, a, b):
        a, b = np.atleast_2d(a), np.atleast_2d(b)
        ok = self.checker.segments_free(a, b)
        upper = ((a[:, 1] > 5.5) & (np.abs(a[:, 0] - 5) < 2)) | (
            (b[:, 1] > 5.5) & (np.abs(b[:, 0] - 5) < 2))
        return EdgeBatch(ok, self.space.distance(a, b), np.where(upper, 0.6, 1.0) * ok)

    def fingerprint(self):
        return "flaky"


def test_reliability_objective_prefers_reliable_edges():
    space = Space(np.zeros(2), np.array([10.0, 10.0]))
    checker = DiscWorld([[5.0, 4.4]], [1.5])  # the way over the top is shorter but flaky
    planner = FlakyPlanner(space, checker)
    rm = Roadmap.build(space, planner, 600, connection_distance=1.5, seed=2)
    short = query(rm, planner, [1.0, 5.0], [9.0, 5.0])
    safe = query(rm, planner, [1.0, 5.0], [9.0, 5.0], objective="reliability")
    assert short.success_probability < 0.9
    assert safe.success_probability == pytest.approx(1.0)
    assert short.length < safe.length
