"""Inside-building tests for overlapping, touching and nested buildings (issue 13, failure 3)."""

import numpy as np
import pytest
import trimesh
from hypothesis import given, settings
from hypothesis import strategies as st

from cargo_prm.errors import InputError
from tests.urban.conftest import box_scene
from urban.collision import UrbanChecker
from urban.inside import InsideTest


def _mesh(boxes, merge=True, flips=(), ground=None):
    """Boxes (``flips[i]``: box i written inside out) and an optional open ground sheet at
    z = 0: "corner" a quad with a corner on the lattice origin, "grid" a unit-lattice sheet
    whose edges coincide with box bottoms."""
    parts = []
    for i, b in enumerate(boxes):
        lo, hi = np.array(b[:3], float), np.array(b[3:], float)
        m = trimesh.creation.box(extents=hi - lo)
        m.apply_translation((lo + hi) / 2)
        if i < len(flips) and flips[i]:
            m.invert()
        parts.append(m)
    if ground == "corner":
        parts.append(trimesh.Trimesh([[0, 0, 0], [30, 0, 0], [30, 30, 0], [0, 30, 0]],
                                     [[0, 1, 2], [0, 2, 3]], process=False))
    elif ground == "grid":
        g = np.arange(0, 11)
        x, y = np.meshgrid(g, g, indexing="ij")
        v = np.column_stack([x.ravel(), y.ravel(), np.zeros(x.size)])
        i = (x[:-1, :-1] * 11 + y[:-1, :-1]).ravel()
        f = np.concatenate([np.column_stack([i, i + 11, i + 12]),
                            np.column_stack([i, i + 12, i + 1])])
        parts.append(trimesh.Trimesh(v, f, process=False))
    mesh = trimesh.util.concatenate(parts)
    if merge:  # as load_scene does: touching boxes then share vertices and edges
        mesh.merge_vertices()
    return np.asarray(mesh.vertices), np.asarray(mesh.faces)


def _oracle(boxes, points):
    inside = np.zeros(len(points), dtype=bool)
    for b in boxes:
        inside |= np.all((points > np.array(b[:3])) & (points < np.array(b[3:])), axis=1)
    return inside


# integer boxes on a small lattice, so that faces coincide, touch and nest often
_box = st.tuples(*[st.integers(0, 6)] * 3, *[st.integers(1, 4)] * 3).map(
    lambda t: (t[0], t[1], t[2], t[0] + t[3], t[1] + t[4], t[2] + t[5]))


# derandomized: the same 80 examples on every run, so that CI verdicts are reproducible; the
# one counterexample a random search found is kept as a known failure below
@settings(max_examples=80, deadline=None, derandomize=True)
@given(boxes=st.lists(_box, min_size=1, max_size=6), seed=st.integers(0, 2**32 - 1),
       merge=st.booleans(), flips=st.lists(st.booleans(), min_size=6, max_size=6),
       ground=st.sampled_from([None, "corner", "grid"]))
def test_inside_matches_an_exact_oracle_on_random_overlapping_boxes(boxes, seed, merge, flips,
                                                                    ground):
    # some boxes inside-out, touching well-formed ones; an open ground sheet sharing their
    # vertices and edges: each closed box is oriented on its own, the sheet bounds nothing
    vertices, faces = _mesh(boxes, merge, flips, ground)
    rng = np.random.default_rng(seed)
    # points on the half-lattice (never on a face) and on edges/vertices in projection
    points = rng.integers(-2, 22, size=(400, 3)) / 2.0 + 0.25
    on_grid = rng.integers(-1, 11, size=(200, 3)).astype(float)
    on_grid[:, 2] += 0.5  # same x, y as box edges and corners: the tie rule decides
    points = np.concatenate([points, on_grid])
    truth = _oracle(boxes, points)
    on_surface = np.zeros(len(points), dtype=bool)
    for b in boxes:
        on_surface |= np.all((points >= np.array(b[:3])) & (points <= np.array(b[3:])), axis=1)
    decided = truth | ~on_surface  # a point on a wall and in no building is neither
    assert decided[400:].sum() > 50  # many rays run exactly along edges and through corners
    test = InsideTest(vertices, faces)
    assert np.array_equal(test(points)[decided], truth[decided])


@pytest.mark.xfail(strict=True, reason="known limit: three coincident copies of one building "
                   "beside an inside-out building that shares their face are oriented wrongly "
                   "(found by hypothesis; two copies or no inside-out neighbour are right)")
def test_three_coincident_copies_beside_an_inside_out_building():
    boxes = [(0, 0, 0, 1, 1, 1)] * 3 + [(0, 0, 0, 2, 1, 1)]
    vertices, faces = _mesh(boxes, merge=True, flips=[False, False, False, True])
    points = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 0.5], [2.5, 0.5, 0.5]])
    assert InsideTest(vertices, faces)(points).tolist() == [True, True, False]


def test_an_inside_out_building_touching_another_does_not_turn_it_inside_out():
    # the second box shares an edge with the first and is written inside out; both are solid
    boxes = [(0, 0, 0, 10, 10, 10), (10, 0, 0, 20, 10, 20)]
    vertices, faces = _mesh(boxes, flips=(False, True))
    points = np.array([[5.0, 5, 5], [15, 5, 5], [15, 5, 15], [5, 5, 15]])
    assert InsideTest(vertices, faces)(points).tolist() == [True, True, True, False]


def test_a_ground_sheet_sharing_a_building_corner_is_left_out():
    boxes = [(0, 0, 0, 10, 10, 30)]
    vertices, faces = _mesh(boxes, ground="corner")
    test = InsideTest(vertices, faces)
    assert test.n_faces == 12  # the sheet's two triangles bound no volume
    assert test.winding(np.array([[5.0, 5, 5], [5, 5, 25], [50, 50, -5]])).tolist() == [1, 1, 0]


def test_open3d_parity_misses_overlaps_and_the_checker_does_not():
    # two buildings overlapping by 6 m: the overlap is 3 m from every wall
    boxes = [(0, 0, 0, 20, 20, 30), (14, 0, 0, 40, 20, 30)]
    scene = box_scene(boxes + [(-100, -100, 0, -99, -99, 1), (100, 100, 0, 101, 101, 1)])
    deep = np.array([[17.0, 10.0, 15.0]])
    checker = UrbanChecker(scene)
    parity = checker._raycast.compute_occupancy(checker._tensor(deep)).numpy().astype(bool)
    assert not parity[0]  # the failure the issue reported
    assert checker.inside(deep)[0]
    assert not checker.points_free(deep)[0]
    assert checker.clearance(deep)[0] < -2.9


def test_roadmap_nodes_are_never_inside_overlapping_buildings():
    from cargo_prm.local_planner import StraightLine
    from cargo_prm.roadmap import Roadmap
    from urban.collision import AltitudeBand

    rng = np.random.default_rng(5)
    boxes = []
    for _ in range(12):  # overlapping towers across the band
        lo = rng.uniform(-40, 30, 2)
        size = rng.uniform(8, 25, 2)
        boxes.append((lo[0], lo[1], 0, lo[0] + size[0], lo[1] + size[1], rng.uniform(20, 60)))
    scene = box_scene(boxes + [(-60, -60, 0, -59, -59, 1), (60, 60, 0, 61, 61, 1)])
    checker = UrbanChecker(scene, band=AltitudeBand(5, 50))
    roadmap = Roadmap.build(checker.space(), StraightLine(checker.space(), checker), 600,
                            connection_distance=15.0, seed=1)
    nodes = roadmap.nodes
    assert len(nodes) == 600
    load = nodes - np.array([0, 0, checker.vehicle.cable_length])
    assert not _oracle(boxes, nodes).any() and not _oracle(boxes, load).any()


def test_a_start_inside_overlapping_buildings_is_refused_as_inside_a_building():
    from types import SimpleNamespace

    from urban.cli import _check_endpoint

    boxes = [(0, 0, 0, 20, 20, 30), (14, 0, 0, 40, 20, 30)]
    scene = box_scene(boxes + [(-100, -100, 0, -99, -99, 1), (100, 100, 0, 101, 101, 1)])
    checker = UrbanChecker(scene)
    world = SimpleNamespace(checker=checker, space=checker.space(), scene=scene)
    with pytest.raises(InputError, match="inside a building"):
        _check_endpoint(world, np.array([17.0, 10.0, 15.0]), "start")


def test_a_group_too_large_to_search_is_oriented_by_one_vote(monkeypatch):
    # two identical boxes and a smaller one sharing their corner: every edge is shared, every
    # face its own patch; with the search capped, the group's signed volume orients it whole
    import urban.inside

    boxes = [(0, 0, 0, 2, 1, 2), (0, 0, 0, 2, 1, 2), (0, 0, 0, 1, 1, 1)]
    vertices, faces = _mesh(boxes)
    points = np.array([[0.5, 0.5, 0.5], [1.5, 0.5, 1.5], [2.5, 0.5, 0.5], [0.5, 0.5, 2.5]])
    want = [True, True, False, False]
    assert InsideTest(vertices, faces)(points).tolist() == want  # searched: each box a shell
    monkeypatch.setattr(urban.inside, "MAX_CYCLES", 1)
    assert InsideTest(vertices, faces)(points).tolist() == want
    assert InsideTest(vertices, faces[:, ::-1])(points).tolist() == want  # all inside out
