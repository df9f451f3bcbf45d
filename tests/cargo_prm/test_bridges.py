"""Query-time bridge nodes: an end with no roadmap node in reach is joined through bridges
drawn around it, every bridge leg judged by the planner."""

import numpy as np
import pytest

from cargo_prm import NoPathError, Space, StraightLine
from cargo_prm.bridges import BridgeRule, bridge_nodes
from cargo_prm.errors import InputError
from cargo_prm.lazy import LazyRoadmap, QueryStats, lazy_query
from cargo_prm.query import _neighbours
from tests.conftest import DiscWorld

R = 1.5  # connection distance


@pytest.fixture(scope="module")
def sparse():
    """A 10 x 10 map with two discs, 60 nodes, 1.5 connection distance, and two free points
    with no node in reach but one within 2 x 1.5 (an end the roadmap misses)."""
    space = Space(np.array([0.0, 0.0]), np.array([10.0, 10.0]))
    checker = DiscWorld([[5.0, 5.0], [2.0, 8.0]], [2.0, 1.0])
    planner = StraightLine(space, checker, max_distance=R)
    lazy = LazyRoadmap.build(space, planner, 60, connection_distance=R, seed=3)
    grid = np.stack(np.meshgrid(np.linspace(0, 10, 101), np.linspace(0, 10, 101)), -1)
    grid = grid.reshape(-1, 2)
    grid = grid[checker.points_free(grid)]
    d = lazy.base.neighbour_tree().query(grid, k=1)[0]
    lonely = grid[(d > R) & (d < 1.8 * R)]
    assert len(lonely) >= 2  # the fixture's premise
    start = lonely[0]
    goal = lonely[np.argmax(np.linalg.norm(lonely - start, axis=1))]
    return space, checker, planner, lazy, start, goal


def test_bridges_lie_in_reach_free_and_are_drawn_from_the_end_alone(sparse):
    space, checker, _, lazy, start, _ = sparse
    rule = BridgeRule(count=12)
    pts = bridge_nodes(lazy.base, checker, start, rule)
    assert 0 < len(pts) <= 12
    assert np.all(space.distance(pts, start[None]) <= R)
    assert space.contains(pts).all() and checker.points_free(pts).all()
    assert all(len(_neighbours(lazy.base, p)) >= 1 for p in pts)
    assert np.array_equal(pts, bridge_nodes(lazy.base, checker, start.copy(), rule))
    assert not np.array_equal(pts, bridge_nodes(lazy.base, checker, start + 1e-9, rule))
    with pytest.raises(InputError, match="1 or more"):
        BridgeRule(count=0)


def test_an_end_out_of_reach_is_joined_through_judged_bridges(sparse):
    space, checker, planner, lazy, start, goal = sparse
    with pytest.raises(NoPathError, match="no roadmap node"):
        lazy_query(lazy, planner, start, goal)
    stats = QueryStats()
    path = lazy_query(lazy, planner, start, goal, bridges=BridgeRule(), stats=stats)
    assert stats.bridge_nodes > 0 and stats.validated_attach_edges > 0
    wp = path.waypoints
    assert np.array_equal(wp[0], start) and np.array_equal(wp[-1], goal)
    # start -> bridge -> node ... node -> bridge -> goal: bridges are not roadmap nodes
    assert path.node_ids[1] == -1 and path.node_ids[-2] == -1
    assert path.node_ids[2] >= 0 and path.node_ids[-3] >= 0
    assert np.all(space.distance(wp[:-1], wp[1:]) <= R + 1e-12)
    assert checker.segments_free(wp[:-1], wp[1:]).all()
    # an end with nodes in reach gets none: only the lonely goal's are offered
    crowded = [p for p in lazy.base.nodes if len(_neighbours(lazy.base, p)) >= 4]
    stats = QueryStats()
    lazy_query(lazy, planner, crowded[0], goal, bridges=BridgeRule(), stats=stats)
    assert stats.bridge_nodes == len(bridge_nodes(lazy.base, checker, goal, BridgeRule())) > 0
