"""Narrow-passage node sampling (bridge test and flank nodes) on an analytic wall with a door."""

import numpy as np
import pytest

from cargo_prm.errors import InputError
from cargo_prm.roadmap import sample_free
from cargo_prm.sampling import NodeSampler, bridge_points, passages, perpendicular
from cargo_prm.space import Space

WALL = (4.75, 5.25)  # x-range of a wall across the 10 m x 10 m box
DOOR = (4.7, 5.3)  # y-range of the gap in it (0.6 m wide)


class DoorChecker:
    """A wall x in WALL with a door y in DOOR, plus a 1 m block (8.5, 8.5)-(9.5, 9.5) too far
    from the wall for a bridge: exact points, segments checked at 1 mm steps."""

    def points_free(self, p):
        p = np.atleast_2d(p)
        x, y = p[:, 0], p[:, 1]
        wall = (x >= WALL[0]) & (x <= WALL[1]) & ~((y > DOOR[0]) & (y < DOOR[1]))
        block = (x >= 8.5) & (x <= 9.5) & (y >= 8.5) & (y <= 9.5)
        return ~(wall | block)

    def segments_free(self, a, b):
        if not len(a):
            return np.zeros(0, dtype=bool)
        t = np.linspace(0.0, 1.0, 2001)
        pts = a[:, None, :] + t[None, :, None] * (b - a)[:, None, :]
        return self.points_free(pts.reshape(-1, 2)).reshape(len(a), -1).all(axis=1)

    def fingerprint(self):
        return "door"


class _Planner:
    checker = DoorChecker()


SPACE = Space(np.zeros(2), np.full(2, 10.0))


def test_bridge_midpoints_lie_in_gaps_between_obstacles():
    checker = DoorChecker()
    mids, dirs = bridge_points(SPACE, checker, 300, np.random.default_rng(0), sigma=0.6)
    assert len(mids) == 300
    assert checker.points_free(mids).all()
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0)
    # a midpoint is either in the door or at a corner or end of an obstacle
    near_door = (np.abs(mids[:, 0] - 5.0) < 1.0) & (np.abs(mids[:, 1] - 5.0) < 1.0)
    # a convex obstacle holds the midpoint of any two of its points: no bridge near the block
    near_wall = np.abs(mids[:, 0] - 5.0) < 1.5  # the door, the wall's ends at the border
    assert near_wall.all()
    assert near_door.sum() > 10


def test_passages_keep_the_door_and_drop_corners():
    checker = DoorChecker()
    rng = np.random.default_rng(1)
    mids, dirs = bridge_points(SPACE, checker, 2000, rng, sigma=0.6)
    m, plus, minus = passages(checker, SPACE, mids, dirs, 1.0, rng)
    assert 0 < len(m) < len(mids)
    # every kept passage crosses the wall through the door, its flanks on either side
    assert ((m[:, 1] > DOOR[0]) & (m[:, 1] < DOOR[1])).all()
    assert (np.sign(plus[:, 0] - 5.0) != np.sign(minus[:, 0] - 5.0)).all()
    assert checker.segments_free(plus, minus).all()
    np.testing.assert_allclose(np.linalg.norm(plus - m, axis=1), 1.0)
    np.testing.assert_allclose(np.linalg.norm(minus - m, axis=1), 1.0)


def test_node_sampler_mix_is_seeded_and_free():
    checker = DoorChecker()
    sampler = NodeSampler("bridge", bridge_share=0.3, sigma=0.6, flank=1.0)
    nodes, kind = sampler.sample(SPACE, checker, 200, np.random.default_rng(5))
    again, kind2 = sampler.sample(SPACE, checker, 200, np.random.default_rng(5))
    np.testing.assert_array_equal(nodes, again)
    np.testing.assert_array_equal(kind, kind2)
    assert nodes.shape == (200, 2) and checker.points_free(nodes).all()
    assert np.count_nonzero(kind) == 60  # 30 % from bridges: 20 passages x (mid + 2 flanks)
    assert np.count_nonzero(kind == 1) == 20 and np.count_nonzero(kind == 2) == 40
    mids = nodes[kind == 1]
    assert ((mids[:, 1] > DOOR[0]) & (mids[:, 1] < DOOR[1])).all()
    # a uniform sample of the same area puts about 0.6 * 0.5 / 100 of its nodes in the door
    uniform, k0 = NodeSampler().sample(SPACE, checker, 200, np.random.default_rng(5))
    np.testing.assert_array_equal(uniform, sample_free(SPACE, _Planner(), 200,
                                                       np.random.default_rng(5)))
    assert not k0.any()


def test_no_narrow_passage_falls_back_to_uniform_nodes():
    class Empty(DoorChecker):
        def points_free(self, p):
            return np.ones(len(np.atleast_2d(p)), dtype=bool)

    nodes, kind = NodeSampler("bridge", bridge_share=0.5).sample(
        SPACE, Empty(), 50, np.random.default_rng(0))
    assert nodes.shape == (50, 2) and not kind.any()


def test_perpendicular_in_two_and_three_dimensions():
    rng = np.random.default_rng(2)
    u = np.array([[1.0, 0.0], [0.6, 0.8]])
    np.testing.assert_allclose(perpendicular(u, rng), [[0.0, 1.0], [-0.8, 0.6]])
    u3 = rng.normal(size=(50, 3))
    u3 /= np.linalg.norm(u3, axis=1, keepdims=True)
    w = perpendicular(u3, rng)
    np.testing.assert_allclose(np.sum(w * u3, axis=1), 0.0, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), 1.0)
    with pytest.raises(InputError):
        perpendicular(np.ones((1, 1)), rng)


@pytest.mark.parametrize("kwargs", [dict(kind="gaussian"), dict(kind="bridge", bridge_share=1.5),
                                    dict(kind="bridge", sigma=0.0),
                                    dict(kind="bridge", flank=-1.0)])
def test_bad_sampler_settings_are_input_errors(kwargs):
    with pytest.raises(InputError):
        NodeSampler(**kwargs)


def test_without_flanks_the_bridge_share_is_bare_midpoints():
    checker = DoorChecker()
    nodes, kind = NodeSampler("bridge", bridge_share=0.2, flank=0.0).sample(
        SPACE, checker, 100, np.random.default_rng(3))
    assert nodes.shape == (100, 2) and checker.points_free(nodes).all()
    assert np.count_nonzero(kind == 1) == 20 and not (kind == 2).any()
    assert (np.abs(nodes[kind == 1, 0] - 5.0) < 1.5).all()  # all at the wall (door, ends)
