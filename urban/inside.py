"""Exact "inside a building" for scenes of closed solids that may overlap, touch or nest.

A ray-parity test over the whole mesh (Open3D's ``compute_occupancy``) counts a point inside two
overlapping buildings as outside (two crossings), and Open3D's all-hits ray query drops one of
two coplanar faces hit at the same distance, which touching and overlapping buildings have.
This test counts the *winding number* along a vertical ray instead: every triangle above the
point that the ray crosses adds the sign of its outward normal's z component (+1 where the ray
leaves a solid, -1 where it enters one). For a scene of closed, outward-oriented solids that is
the number of solids holding the point, whatever their overlaps, so "inside" is winding >= 1.

Exactness: the point-in-triangle test on the horizontal projection uses edge functions computed
on each edge's canonical (lexicographically sorted) end points, so an edge shared by two
triangles gives bit-identical values to both, and a half-plane tie rule assigns a point exactly
on an edge or vertex to exactly one of the triangles around it (a rasteriser's top-left rule).
Vertical triangles (walls) are parallel to the ray and cross nothing. Components whose signed
volume is negative (inside-out exports) are flipped when the test is built.

Triangles are bucketed in a uniform horizontal grid, so a query looks only at the triangles above
its own cell; all work is numpy over batches of points.
"""

from __future__ import annotations

import numpy as np

CHUNK_PAIRS = 4_000_000  # (point, candidate triangle) pairs evaluated per batch


def _component_labels(faces: np.ndarray, n_vertices: int) -> np.ndarray:
    """Face labels of connected components (faces sharing a vertex are connected)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    m = len(faces)
    rows = np.repeat(np.arange(m), 3)
    graph = coo_matrix((np.ones(3 * m), (rows, faces.ravel())), shape=(m, n_vertices)).tocsr()
    vertex_graph = graph.T @ graph  # vertices sharing a face
    _, vertex_labels = connected_components(vertex_graph, directed=False)
    return vertex_labels[faces[:, 0]]


def outward_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Faces with every connected component oriented to a positive signed volume."""
    faces = np.asarray(faces, dtype=np.int64)
    if len(faces) == 0:
        return faces
    tri = vertices[faces]
    centre = vertices.mean(axis=0)
    t = tri - centre
    six_vol = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))
    labels = _component_labels(faces, len(vertices))
    volume = np.bincount(labels, weights=six_vol)
    flip = volume[labels] < 0
    out = faces.copy()
    out[flip] = out[flip][:, ::-1]
    return out


class InsideTest:
    """Batched exact inside test for a scene of closed solids (see the module docstring).

    Args:
        vertices: (n, 3) metres, z up.
        faces: (m, 3) vertex indices; components are re-oriented outward.
        cell: grid cell size in metres (default: chosen from the scene's size).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, cell: float | None = None) -> None:
        v = np.asarray(vertices, dtype=np.float64)
        f = outward_faces(v, faces)
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        normal = np.cross(b - a, c - a)
        # twice the signed projected area; vertical triangles cannot be crossed by the ray
        keep = np.abs(normal[:, 2]) > 1e-12 * np.maximum(1.0, np.linalg.norm(normal, axis=1))
        a, b, c, normal = a[keep], b[keep], c[keep], normal[keep]
        self.n_triangles = len(a)
        self._a = a
        self._slope = -normal[:, :2] / normal[:, 2:3]  # z = a.z + slope . (p - a)
        self._sign = np.sign(normal[:, 2])
        # canonical edges: (u, v) sorted lexicographically by (x, y); side of the third vertex
        us, vs, sides = [], [], []
        for p, q, w in ((a, b, c), (b, c, a), (c, a, b)):
            swap = (q[:, 0] < p[:, 0]) | ((q[:, 0] == p[:, 0]) & (q[:, 1] < p[:, 1]))
            u = np.where(swap[:, None], q[:, :2], p[:, :2])
            e = np.where(swap[:, None], p[:, :2], q[:, :2])
            us.append(u)
            vs.append(e)
            sides.append(np.sign(self._orient(u, e, w[:, :2])))
        self._u = np.stack(us, axis=1)  # (t, 3, 2)
        self._v = np.stack(vs, axis=1)
        self._side = np.stack(sides, axis=1)  # (t, 3)
        self._build_grid(a, b, c, cell)

    @staticmethod
    def _orient(u: np.ndarray, v: np.ndarray, p: np.ndarray) -> np.ndarray:
        return (v[..., 0] - u[..., 0]) * (p[..., 1] - u[..., 1]) \
            - (v[..., 1] - u[..., 1]) * (p[..., 0] - u[..., 0])

    def _build_grid(self, a, b, c, cell: float | None) -> None:
        xy = np.stack([a[:, :2], b[:, :2], c[:, :2]], axis=1)
        lo = xy.min(axis=1)
        hi = xy.max(axis=1)
        if len(xy):
            self._lo = lo.min(axis=0)
            span = np.maximum(hi.max(axis=0) - self._lo, 1e-9)
        else:
            self._lo, span = np.zeros(2), np.ones(2)
        if cell is None:
            cell = float(np.clip(np.sqrt(span[0] * span[1] / max(len(xy), 1)) / 2, 0.25, 20.0))
        self.cell = cell
        self._shape = np.maximum(np.ceil(span / cell).astype(np.int64), 1)
        i0 = self._cell_index(lo)
        i1 = self._cell_index(hi)
        nx = i1[:, 0] - i0[:, 0] + 1
        ny = i1[:, 1] - i0[:, 1] + 1
        count = nx * ny
        tri = np.repeat(np.arange(len(xy)), count)
        local = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
        cx = i0[tri, 0] + local % nx[tri]
        cy = i0[tri, 1] + local // nx[tri]
        cells = cy * self._shape[0] + cx
        order = np.argsort(cells, kind="stable")
        self._cell_tris = tri[order]
        self._cell_start = np.searchsorted(cells[order], np.arange(self._shape.prod() + 1))
        # highest triangle point per cell: a point above it has nothing above it to cross
        top = np.max(np.stack([a[:, 2], b[:, 2], c[:, 2]], axis=1), axis=1) if len(a) else a
        self._cell_top = np.full(self._shape.prod(), -np.inf)
        np.maximum.at(self._cell_top, cells, top[tri])

    def _cell_index(self, xy: np.ndarray) -> np.ndarray:
        idx = np.floor((xy - self._lo) / self.cell).astype(np.int64)
        return np.clip(idx, 0, self._shape - 1)

    def winding(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) -> (n,) winding number: how many (outward-oriented, closed) solids hold each
        point."""
        p = np.atleast_2d(np.asarray(points, dtype=np.float64))[:, :3]
        out = np.zeros(len(p))
        if len(p) == 0 or self.n_triangles == 0:
            return out
        hi = self._lo + self._shape * self.cell
        in_grid = np.all((p[:, :2] >= self._lo) & (p[:, :2] <= hi), axis=1)
        idx = np.flatnonzero(in_grid)
        ij = self._cell_index(p[idx, :2])
        cells = ij[:, 1] * self._shape[0] + ij[:, 0]
        below = p[idx, 2] < self._cell_top[cells]
        idx, cells = idx[below], cells[below]
        start = self._cell_start[cells]
        count = self._cell_start[cells + 1] - start
        csum = np.cumsum(count)
        first = 0
        while first < len(idx):  # batches whose candidate pairs fit in CHUNK_PAIRS
            base = csum[first - 1] if first else 0
            last = max(first + 1, int(np.searchsorted(csum, base + CHUNK_PAIRS, side="right")))
            sl = slice(first, last)
            out[idx[sl]] = self._winding_batch(p[idx[sl]], start[sl], count[sl])
            first = last
        return out

    def _winding_batch(self, p: np.ndarray, start: np.ndarray, count: np.ndarray) -> np.ndarray:
        total = int(count.sum())
        if total == 0:
            return np.zeros(len(p))
        which = np.repeat(np.arange(len(p)), count)
        local = np.arange(total) - np.repeat(np.cumsum(count) - count, count)
        tri = self._cell_tris[np.repeat(start, count) + local]
        q = p[which]
        s = self._orient(self._u[tri], self._v[tri], q[:, None, :2])  # (k, 3)
        side = self._side[tri]
        inside = np.all((s * side > 0) | ((s == 0) & (side > 0)), axis=1)
        a = self._a[tri]
        z = a[:, 2] + np.einsum("ij,ij->i", self._slope[tri], q[:, :2] - a[:, :2])
        cross = inside & (z > q[:, 2])
        return np.bincount(which[cross], weights=self._sign[tri[cross]], minlength=len(p))

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """(n, 3) -> bool (n,): inside at least one solid."""
        return self.winding(points) > 0.5
