"""Exact, vectorised collision checks on an occupancy grid.

Points: a configuration is free when the cell containing it (floor convention) is free and
inside the map. Segments: a segment is free when no *closed* occupied cell touches it, found by
exact cell traversal: the segment is split into the grid columns it crosses, and within each
column into the rows its clipped piece spans. Touching a cell's edge or corner counts as
contact. A tolerance of 1e-9 cells errs on the side of collision. A segment whose end points'
clearances (a lower bound from the Euclidean distance transform) add up to more than its length
lies inside two obstacle-free discs and is passed without traversal. Every step is a numpy array
operation over all segments together (ragged ranges are expanded with ``np.repeat``).
"""

from __future__ import annotations

import hashlib

import numpy as np
from scipy.ndimage import distance_transform_edt

from indoor.occupancy import OccupancyMap

EPS = 1e-9  # cells; contact tolerance, always conservative
MAX_CELLS_PER_CHUNK = 4_000_000


def _expand(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For ragged ranges of the given lengths: owner index and offset of every element."""
    counts = np.maximum(counts, 0)
    total = int(counts.sum())
    owner = np.repeat(np.arange(counts.size), counts)
    starts = np.cumsum(counts) - counts
    offset = np.arange(total) - starts[owner]
    return owner, offset


class GridChecker:
    """Collision checker over an (already inflated) :class:`OccupancyMap`.

    Configurations are (x, y) in the map frame (metres); a heading, if present as a third
    coordinate, is ignored (a disc robot).
    """

    def __init__(self, grid: OccupancyMap, compiled: bool | None = None) -> None:
        """``compiled``: use the numba kernel (default: when numba is importable); the numpy
        path gives identical answers and serves as the reference in tests."""
        self.grid = grid
        self._occ = grid.occupied
        from indoor import grid_kernels

        self.compiled = grid_kernels.segments_free_kernel is not None if compiled is None \
            else compiled
        if self.compiled and grid_kernels.segments_free_kernel is None:
            raise RuntimeError("numba is not installed: pip install numba")
        if self._occ.any():
            # lower bound (cells) of the distance from any point of a cell to any occupied cell
            self._clearance = np.maximum(distance_transform_edt(~self._occ) - np.sqrt(2.0), 0.0)
        else:
            self._clearance = np.full(self._occ.shape, np.inf)
        self._fingerprint = hashlib.sha256(
            f"GridChecker|{grid.fingerprint()}".encode()
        ).hexdigest()[:32]

    def fingerprint(self) -> str:
        return self._fingerprint

    def _to_cells(self, points: np.ndarray) -> np.ndarray:
        pts = np.atleast_2d(np.asarray(points, dtype=float))[:, :2]
        return (pts - np.asarray(self.grid.origin)) / self.grid.resolution

    def points_free(self, points: np.ndarray) -> np.ndarray:
        """(n, >=2) points (metres) -> bool (n,)."""
        uv = self._to_cells(points)
        rows, cols = self._occ.shape
        u, v = uv[:, 0], uv[:, 1]
        inside = (u >= -EPS) & (u <= cols + EPS) & (v >= -EPS) & (v <= rows + EPS)  # NaN: False
        # floor convention; a point on the map's upper or right border belongs to the last cell
        ix = np.clip(np.floor(u[inside]), 0, cols - 1).astype(np.int64)
        iy = np.clip(np.floor(v[inside]), 0, rows - 1).astype(np.int64)
        free = np.zeros(len(uv), dtype=bool)
        free[inside] = ~self._occ[iy, ix]
        return free

    def segments_free_indexed(self, points: np.ndarray, pairs: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray]:
        """Segments ``points[pairs[s, 0]] -> points[pairs[s, 1]]`` ((n, >=2) metres, (m, 2)
        indices) -> (free bool (m,), Euclidean length in the plane, metres (m,)): the same
        verdicts as :meth:`segments_free` without gathering the end points first."""
        pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
        if self.compiled:
            from indoor.grid_kernels import pairs_free_metres

            pts = np.asarray(points, dtype=float)[:, :2]
            return pairs_free_metres(self._occ, self._clearance, pts, pairs, self.grid.origin,
                                     self.grid.resolution)
        a, b = points[pairs[:, 0]], points[pairs[:, 1]]
        return self.segments_free(a, b), np.hypot(*(b[:, :2] - a[:, :2]).T)

    def segments_free(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(m, >=2) starts and ends (metres) -> bool (m,): True where no occupied cell touches the
        closed segment and both ends lie in the map."""
        p = self._to_cells(a)
        q = self._to_cells(b)
        if self.compiled:
            from indoor.grid_kernels import segments_free_cells

            return segments_free_cells(self._occ, self._clearance, p, q)
        rows, cols = self._occ.shape
        lo = np.minimum(p, q)
        hi = np.maximum(p, q)
        inside = (lo[:, 0] >= -EPS) & (lo[:, 1] >= -EPS)  # NaN compares False
        inside &= (hi[:, 0] <= cols + EPS) & (hi[:, 1] <= rows + EPS)
        free = np.zeros(len(p), dtype=bool)
        idx = np.flatnonzero(inside)
        if idx.size == 0:
            return free
        p, q, lo, hi = p[idx], q[idx], lo[idx], hi[idx]
        clear = self._cell_values(self._clearance, p) + self._cell_values(self._clearance, q)
        easy = clear > np.hypot(hi[:, 0] - lo[:, 0], hi[:, 1] - lo[:, 1]) + EPS
        free[idx[easy]] = True
        hard = np.flatnonzero(~easy)
        if hard.size == 0:
            return free
        # chunk so that the expanded (segment, cell) arrays stay bounded
        span = np.cumsum((hi[hard] - lo[hard]).sum(axis=1) + 4.0)
        n_chunks = int(span[-1] // MAX_CELLS_PER_CHUNK) + 1
        cuts = np.searchsorted(span, np.arange(1, n_chunks) * MAX_CELLS_PER_CHUNK)
        for part in np.split(hard, cuts):
            if part.size:
                free[idx[part]] = self._segments_free_cells(p[part], q[part])
        return free

    def _cell_values(self, table: np.ndarray, uv: np.ndarray) -> np.ndarray:
        rows, cols = table.shape
        ix = np.minimum(np.maximum(uv[:, 0], 0.0), cols - 1).astype(np.int64)  # floor for >= 0
        iy = np.minimum(np.maximum(uv[:, 1], 0.0), rows - 1).astype(np.int64)
        return table[iy, ix]

    def _segments_free_cells(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        rows, cols = self._occ.shape
        u0, v0 = p[:, 0], p[:, 1]
        du, dv = q[:, 0] - u0, q[:, 1] - v0
        umin, umax = np.minimum(u0, q[:, 0]), np.maximum(u0, q[:, 0])
        vmin, vmax = np.minimum(v0, q[:, 1]), np.maximum(v0, q[:, 1])
        c_lo = np.maximum(np.ceil(umin - 1.0 - EPS), 0).astype(np.int64)
        c_hi = np.minimum(np.floor(umax + EPS), cols - 1).astype(np.int64)
        seg, off = _expand(c_hi - c_lo + 1)
        col = c_lo[seg] + off
        # v-range of the segment's piece inside the closed column strip [col, col + 1]
        steep = np.abs(du[seg]) < 1e-9
        ua = np.maximum(col - EPS, umin[seg])
        ub = np.minimum(col + 1.0 + EPS, umax[seg])
        with np.errstate(divide="ignore", invalid="ignore"):
            ta = np.clip((ua - u0[seg]) / du[seg], 0.0, 1.0)
            tb = np.clip((ub - u0[seg]) / du[seg], 0.0, 1.0)
        va = np.where(steep, vmin[seg], v0[seg] + ta * dv[seg])
        vb = np.where(steep, vmax[seg], v0[seg] + tb * dv[seg])
        v_lo = np.minimum(va, vb) - EPS
        v_hi = np.maximum(va, vb) + EPS
        r_lo = np.maximum(np.ceil(v_lo - 1.0), 0).astype(np.int64)
        r_hi = np.minimum(np.floor(v_hi), rows - 1).astype(np.int64)
        piece, roff = _expand(r_hi - r_lo + 1)
        hit = self._occ[r_lo[piece] + roff, col[piece]]
        blocked = np.bincount(seg[piece], weights=hit, minlength=len(p)) > 0
        return ~blocked
