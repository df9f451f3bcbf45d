"""Grid collision checker: points by look-up, segments by exact cell traversal."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from indoor import GridChecker, OccupancyMap


def _segment_touches_box(p, q, lo, hi, tol):
    """Liang-Barsky: does the closed segment p-q meet the closed box [lo - tol, hi + tol]?"""
    t0, t1 = 0.0, 1.0
    d = q - p
    for axis in range(2):
        a, b = lo[axis] - tol, hi[axis] + tol
        if abs(d[axis]) < 1e-15:
            if p[axis] < a or p[axis] > b:
                return False
            continue
        ta, tb = (a - p[axis]) / d[axis], (b - p[axis]) / d[axis]
        ta, tb = min(ta, tb), max(ta, tb)
        t0, t1 = max(t0, ta), min(t1, tb)
        if t0 > t1:
            return False
    return True


def exact_oracle(grid: OccupancyMap, p, q, tol=0.0):
    """Blocked when any closed occupied cell meets the segment (brute force over cells)."""
    for iy, ix in zip(*np.nonzero(grid.occupied), strict=True):
        lo = np.array(grid.origin) + np.array([ix, iy]) * grid.resolution
        if _segment_touches_box(p, q, lo, lo + grid.resolution, tol):
            return True
    return False


def dense_oracle(checker: GridChecker, p, q, samples=4000):
    """Blocked when any of many points along the segment is in an occupied cell."""
    t = np.linspace(0.0, 1.0, samples)[:, None]
    return not checker.points_free(p + t * (q - p)).all()


coord = st.floats(0.0, 1.0, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    occ=arrays(bool, st.tuples(st.integers(1, 8), st.integers(1, 8))),
    res=st.sampled_from([1.0, 0.1, 0.25]),
    origin=st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
    ends=st.lists(st.tuples(coord, coord, coord, coord), min_size=1, max_size=6),
)
def test_segments_match_exact_and_dense_oracles(occ, res, origin, ends):
    grid = OccupancyMap(occ, res, origin)
    checker = GridChecker(grid)
    size = np.array([grid.width, grid.height])
    e = np.asarray(ends)
    a = np.array(origin) + e[:, :2] * size
    b = np.array(origin) + e[:, 2:] * size
    ours = checker.segments_free(a, b)
    # the compiled kernel and the vectorised numpy path agree exactly
    assert np.array_equal(ours, GridChecker(grid, compiled=False).segments_free(a, b))
    for i in range(len(e)):
        if dense_oracle(checker, a[i], b[i]):
            assert not ours[i], "a sampled point of the segment is occupied but it was passed"
        if exact_oracle(grid, a[i], b[i], tol=0.0):
            assert not ours[i], "the segment touches an occupied cell but it was passed"
        if not ours[i]:
            assert exact_oracle(grid, a[i], b[i], tol=1e-6 * res), "rejected a clear segment"


@settings(max_examples=200, deadline=None)
@given(
    occ=arrays(bool, st.tuples(st.integers(1, 8), st.integers(1, 8))),
    x=st.integers(0, 7), y=st.integers(0, 7),
    dx=st.sampled_from([-1, 0, 1]), dy=st.sampled_from([-1, 0, 1]),
)
def test_segments_along_grid_lines_and_through_corners(occ, x, y, dx, dy):
    """Segments that run along cell edges or through cell corners touch the cells beside them."""
    grid = OccupancyMap(occ, 1.0)
    checker = GridChecker(grid)
    x, y = min(x, grid.cols), min(y, grid.rows)
    p = np.array([x, y], float)
    q = np.clip(p + np.array([dx, dy]) * 3, 0, [grid.cols, grid.rows])
    ours = checker.segments_free(p[None], q[None])[0]
    assert ours == (not exact_oracle(grid, p, q, tol=1e-12))


def test_brief_corner_contact_is_rejected():
    occ = np.zeros((3, 3), bool)
    occ[2, 2] = True  # top-right cell [2,3] x [2,3]
    checker = GridChecker(OccupancyMap(occ, 1.0))
    # passes exactly through the cell's lower-left corner (2, 2)
    assert not checker.segments_free(np.array([[1.0, 3.0]]), np.array([[3.0, 1.0]]))[0]
    # clears the corner by a hair
    assert checker.segments_free(np.array([[1.0, 2.999]]), np.array([[2.999, 1.0]]))[0]


def test_points_free_uses_floor_cells_and_rejects_outside():
    occ = np.zeros((2, 2), bool)
    occ[0, 1] = True  # bottom-right cell
    checker = GridChecker(OccupancyMap(occ, 0.5, (10.0, 20.0)))
    pts = np.array([[10.1, 20.1], [10.6, 20.1], [10.6, 20.6], [9.9, 20.1], [11.01, 20.1]])
    assert checker.points_free(pts).tolist() == [True, False, True, False, False]


def test_segment_leaving_the_map_is_not_free():
    checker = GridChecker(OccupancyMap(np.zeros((4, 4), bool)))
    assert not checker.segments_free(np.array([[1.0, 1.0]]), np.array([[5.0, 1.0]]))[0]
    assert checker.segments_free(np.array([[0.0, 0.0]]), np.array([[4.0, 4.0]]))[0]


@pytest.mark.parametrize("compiled", [True, False])
def test_long_batches_match_small_batches(compiled):
    rng = np.random.default_rng(3)
    occ = rng.random((200, 300)) < 0.02
    checker = GridChecker(OccupancyMap(occ, 0.1), compiled=compiled)
    a = rng.uniform([0, 0], [30, 20], size=(3000, 2))
    b = rng.uniform([0, 0], [30, 20], size=(3000, 2))
    whole = checker.segments_free(a, b)
    parts = np.concatenate([checker.segments_free(a[i:i + 7], b[i:i + 7])
                            for i in range(0, 3000, 7)])
    assert np.array_equal(whole, parts)
    assert 0 < whole.sum() < len(whole)


@settings(max_examples=150, deadline=None)
@given(
    occ=arrays(bool, st.tuples(st.integers(1, 8), st.integers(1, 8))),
    res=st.sampled_from([1.0, 0.1, 0.25]),
    origin=st.tuples(st.floats(-5, 5), st.floats(-5, 5)),
    ends=st.lists(st.tuples(coord, coord), min_size=2, max_size=8),
)
def test_indexed_pairs_give_the_same_verdicts_and_lengths(occ, res, origin, ends):
    """The roadmap's fused path (index pairs into the nodes) == gathered segments."""
    grid = OccupancyMap(occ, res, origin)
    pts = np.array(origin) + np.asarray(ends) * np.array([grid.width, grid.height])
    i, j = np.triu_indices(len(pts), 1)
    pairs = np.stack([i, j], axis=1)
    for compiled in (True, False):
        checker = GridChecker(grid, compiled=compiled)
        ok, length = checker.segments_free_indexed(pts, pairs)
        assert np.array_equal(ok, checker.segments_free(pts[i], pts[j]))
        assert np.allclose(length, np.linalg.norm(pts[j] - pts[i], axis=1), rtol=1e-12)
