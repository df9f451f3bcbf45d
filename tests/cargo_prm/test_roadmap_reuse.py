import pytest

from cargo_prm import Roadmap, RoadmapFileError
from cargo_prm.roadmap_reuse import load_for_reuse
from tests.conftest import OneWayPlanner


def test_roadmap_of_another_local_planner_is_named_so(tmp_path, disc_world):
    space, checker, straight = disc_world
    one_way = OneWayPlanner(space, checker)
    sl, rl = tmp_path / "sl.npz", tmp_path / "rl.npz"
    Roadmap.build(space, straight, 40, connection_distance=2.0, seed=1).save(sl)
    Roadmap.build(space, one_way, 40, connection_distance=2.0, seed=1).save(rl)
    with pytest.raises(RoadmapFileError, match="holds an undirected roadmap built by another "
                       "local planner .*PRM-SL.*builds directed ones"):
        load_for_reuse(sl, one_way, {}, rebuild=False)
    with pytest.raises(RoadmapFileError, match="holds a directed roadmap.*builds undirected"):
        load_for_reuse(rl, straight, {}, rebuild=False)
    # the matching planner reuses its file; --rebuild never reads it
    assert load_for_reuse(sl, straight, {}, rebuild=False).n_nodes == 40
    assert load_for_reuse(rl, one_way, {}, rebuild=True) is None
