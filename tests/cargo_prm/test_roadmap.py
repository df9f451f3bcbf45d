import json
import zipfile

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from cargo_prm import Roadmap, RoadmapFileError, Space, StraightLine
from tests.conftest import DiscWorld, OneWayPlanner


def test_nodes_are_free_and_every_pair_within_distance_is_tried(disc_world):
    space, checker, planner = disc_world
    rm = Roadmap.build(space, planner, 300, connection_distance=1.5, seed=3)
    assert rm.n_nodes == 300
    assert checker.points_free(rm.nodes).all()
    # brute force: every pair within the distance with a free segment, and nothing else
    d = cdist(rm.nodes, rm.nodes)
    i, j = np.nonzero(np.triu(d <= 1.5, k=1))
    expected = {(a, b) for a, b, ok in zip(i, j, checker.segments_free(rm.nodes[i], rm.nodes[j]),
                                           strict=True) if ok}
    assert {tuple(e) for e in rm.edges.tolist()} == expected
    assert np.allclose(rm.cost, np.linalg.norm(rm.nodes[rm.edges[:, 0]] -
                                               rm.nodes[rm.edges[:, 1]], axis=1))
    assert checker.segments_free(rm.nodes[rm.edges[:, 0]], rm.nodes[rm.edges[:, 1]]).all()
    assert np.all(rm.success_rate == 1.0)


def test_k_nearest_offers_each_node_its_k_neighbours(disc_world):
    space, checker, planner = disc_world
    rm = Roadmap.build(space, planner, 200, k=5, seed=1)
    d = cdist(rm.nodes, rm.nodes)
    np.fill_diagonal(d, np.inf)
    nearest = np.argsort(d, axis=1)[:, :5]
    cand = {tuple(sorted((a, int(b)))) for a in range(200) for b in nearest[a]}
    pairs = np.array(sorted(cand))
    ok = checker.segments_free(rm.nodes[pairs[:, 0]], rm.nodes[pairs[:, 1]])
    assert {tuple(e) for e in rm.edges.tolist()} == {tuple(p) for p in pairs[ok].tolist()}


def test_same_seed_same_roadmap_other_seed_other_roadmap(disc_world):
    space, _, planner = disc_world
    a = Roadmap.build(space, planner, 150, connection_distance=2.0, seed=11)
    b = Roadmap.build(space, planner, 150, connection_distance=2.0, seed=11)
    c = Roadmap.build(space, planner, 150, connection_distance=2.0, seed=12)
    assert np.array_equal(a.nodes, b.nodes) and np.array_equal(a.edges, b.edges)
    assert not np.array_equal(a.nodes, c.nodes)


def test_add_nodes_connects_new_nodes_like_a_full_build(disc_world):
    space, checker, planner = disc_world
    rm = Roadmap.build(space, planner, 100, connection_distance=2.0, seed=5)
    first = rm.edges.copy()
    new = rm.add_nodes(80, planner)
    assert new.tolist() == list(range(100, 180))
    assert rm.n_nodes == 180
    assert {tuple(e) for e in first.tolist()} <= {tuple(e) for e in rm.edges.tolist()}
    d = cdist(rm.nodes, rm.nodes)
    i, j = np.nonzero(np.triu(d <= 2.0, k=1))
    ok = checker.segments_free(rm.nodes[i], rm.nodes[j])
    assert {tuple(e) for e in rm.edges.tolist()} == set(zip(i[ok].tolist(), j[ok].tolist(),
                                                            strict=True))
    # extending is deterministic too
    again = Roadmap.build(space, planner, 100, connection_distance=2.0, seed=5)
    again.add_nodes(80, planner)
    assert np.array_equal(again.nodes, rm.nodes)


def test_asymmetric_planner_gives_directed_edges():
    space = Space(np.zeros(2), np.array([10.0, 10.0]))
    checker = DiscWorld([[5.0, 5.0]], [1.0])
    planner = OneWayPlanner(space, checker)
    rm = Roadmap.build(space, planner, 120, connection_distance=2.0, seed=2)
    assert rm.directed
    src, dst = rm.nodes[rm.edges[:, 0]], rm.nodes[rm.edges[:, 1]]
    assert np.all(dst[:, 0] >= src[:, 0])
    # both directions were offered: edges do not all go from lower to higher index
    assert (rm.edges[:, 0] > rm.edges[:, 1]).any() and (rm.edges[:, 0] < rm.edges[:, 1]).any()


def test_save_load_round_trip_without_pickle(tmp_path, disc_world):
    space, _, planner = disc_world
    rm = Roadmap.build(space, planner, 120, connection_distance=2.0, seed=4, meta={"map": "x"})
    path = tmp_path / "rm.npz"
    rm.save(path)
    with np.load(path, allow_pickle=False) as archive:
        header = json.loads(bytes(archive["header"]).decode())
    assert header["format"] == "cargo_prm.roadmap" and header["version"] == 1
    back = Roadmap.load(path, expected_fingerprint=planner.fingerprint())
    for name in ("nodes", "edges", "cost", "success_rate"):
        assert np.array_equal(getattr(back, name), getattr(rm, name))
    assert back.params == rm.params and back.meta == {"map": "x"}
    assert back.summary()["components"] == rm.summary()["components"]


def test_roadmap_for_another_map_is_refused(tmp_path, disc_world):
    space, _, planner = disc_world
    rm = Roadmap.build(space, planner, 50, connection_distance=2.0)
    rm.save(tmp_path / "rm.npz")
    other = StraightLine(space, DiscWorld([[1.0, 1.0]], [0.5]))
    with pytest.raises(RoadmapFileError, match="another map"):
        Roadmap.load(tmp_path / "rm.npz", expected_fingerprint=other.fingerprint())
    with pytest.raises(RoadmapFileError, match="another map"):
        rm.add_nodes(5, other)


def test_corrupt_truncated_and_foreign_files_are_clear_errors(tmp_path, disc_world):
    space, _, planner = disc_world
    rm = Roadmap.build(space, planner, 50, connection_distance=2.0)
    good = tmp_path / "good.npz"
    rm.save(good)
    data = good.read_bytes()
    (tmp_path / "trunc.npz").write_bytes(data[: len(data) // 2])
    (tmp_path / "text.npz").write_text("hello")
    np.savez(tmp_path / "foreign.npz", nodes=np.zeros((3, 2)))
    for name in ("trunc.npz", "text.npz", "foreign.npz", "missing.npz"):
        with pytest.raises(RoadmapFileError):
            Roadmap.load(tmp_path / name)
    # arrays that do not fit together
    with zipfile.ZipFile(good) as z:
        members = {n: z.read(n) for n in z.namelist()}
    np.save(tmp_path / "edges.npy", np.array([[0, 999]]))
    members["edges.npy"] = (tmp_path / "edges.npy").read_bytes()
    with zipfile.ZipFile(tmp_path / "bad_edges.npz", "w") as z:
        for n, blob in members.items():
            z.writestr(n, blob)
    with pytest.raises(RoadmapFileError, match="damaged"):
        Roadmap.load(tmp_path / "bad_edges.npz")


def test_failed_save_leaves_previous_file_intact(tmp_path, disc_world, monkeypatch):
    space, _, planner = disc_world
    rm = Roadmap.build(space, planner, 40, connection_distance=2.0)
    target = tmp_path / "rm.npz"
    rm.save(target)
    before = target.read_bytes()

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(OSError):
        rm.save(target)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["rm.npz"]


def test_folder_given_as_roadmap_is_named_a_folder(tmp_path):
    folder = tmp_path / "dir.npz"
    folder.mkdir()
    with pytest.raises(RoadmapFileError, match="is a folder, not a roadmap file"):
        Roadmap.load(folder)
    with pytest.raises(RoadmapFileError, match="does not exist"):
        Roadmap.load(tmp_path / "missing.npz")
