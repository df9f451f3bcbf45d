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
Vertical triangles (walls) are parallel to the ray and cross nothing.

Orientation is decided per closed shell (:func:`outward_faces`), not per vertex-connected
part: after ``merge_vertices`` an inside-out building, or an open ground sheet, may share a
vertex or an edge with a well-formed building, and must not flip it. Open surfaces bound no
volume and are left out of the count.

Triangles are bucketed in a uniform horizontal grid, so a query looks only at the triangles above
its own cell; all work is numpy over batches of points.
"""

from __future__ import annotations

import numpy as np

# bumped whenever the inside test can answer differently, so checker fingerprints (and the
# roadmap files keyed on them) made with an older test are not trusted
VERSION = "inside-2: closed shells oriented one by one, open surfaces left out"
CHUNK_PAIRS = 4_000_000  # (point, candidate triangle) pairs evaluated per batch


def _edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Half-edges of ``faces``: (3m,) undirected edge ids, (3m,) direction (True where the face
    runs from the smaller to the larger vertex index) and the number of edges."""
    i = faces.ravel()
    j = faces[:, [1, 2, 0]].ravel()
    key = np.stack([np.minimum(i, j), np.maximum(i, j)], axis=1)
    _, edge, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    return edge.ravel(), i < j, len(counts)


def _patches(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orientation-consistent patches: faces joined across edges that exactly two faces use.

    Returns (face labels, faces re-oriented consistently within each patch, half-edge ids).
    The orientation of each patch is propagated from its lowest face over a breadth-first
    spanning tree (a face adjacent to another through an edge it runs in the same direction
    is flipped).
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import breadth_first_order, connected_components

    m = len(faces)
    edge, forward, n_edges = _edges(faces)
    uses = np.bincount(edge, minlength=n_edges)
    order = np.argsort(edge, kind="stable")
    sorted_edge = edge[order]
    two = uses[sorted_edge] == 2
    first = order[two][0::2]  # half-edges of manifold edges, in pairs
    second = order[two][1::2]
    pairs = np.stack([first // 3, second // 3, forward[first] == forward[second]], axis=1)
    pairs = np.unique(pairs[pairs[:, 0] != pairs[:, 1]].astype(np.int64), axis=0)
    fa, fb, same = pairs[:, 0], pairs[:, 1], pairs[:, 2]  # same: inconsistent, flip one
    root_node = m  # a virtual root joined to every patch, so one search spans the forest
    n_labels, labels = connected_components(
        coo_matrix((np.ones(len(fa)), (fa, fb)), shape=(m, m)), directed=False)
    roots = np.full(n_labels, m, dtype=np.int64)
    np.minimum.at(roots, labels, np.arange(m))
    rows = np.concatenate([fa, fb, np.full(n_labels, root_node)])
    cols = np.concatenate([fb, fa, roots])
    data = np.concatenate([same, same, np.zeros(n_labels, np.int8)]).astype(np.float64) + 1.0
    graph = coo_matrix((data, (rows, cols)), shape=(m + 1, m + 1)).tocsr()
    graph.sum_duplicates()
    _, pred = breadth_first_order(graph, root_node, directed=False, return_predecessors=True)
    pred = pred[:m].astype(np.int64)
    parent = np.where(pred == root_node, np.arange(m), pred)
    flip = np.zeros(m, dtype=np.int8)
    child = np.flatnonzero(parent != np.arange(m))
    if len(child):
        flip[child] = (np.asarray(graph[child, parent[child]]).ravel() > 1.5).astype(np.int8)
    ptr = parent.copy()
    while np.any(ptr != ptr[ptr]):  # pointer jumping: flip parity along the path to the root
        flip ^= flip[ptr]
        ptr = ptr[ptr]
    out = faces.copy()
    out[flip == 1] = out[flip == 1][:, ::-1]
    return labels, out, edge


def _six_volume(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray,
                n_labels: int) -> np.ndarray:
    """Six times the signed volume of each labelled set of faces (metres cubed)."""
    t = vertices[faces] - vertices.mean(axis=0)
    six_vol = np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2]))
    return np.bincount(labels, weights=six_vol, minlength=n_labels)


def _closed(labels: np.ndarray, edge: np.ndarray, n_labels: int) -> np.ndarray:
    """(n_labels,) bool: every edge a labelled set of faces uses, it uses exactly twice."""
    key = labels[np.arange(len(edge)) // 3].astype(np.int64) * (int(edge.max()) + 1) + edge
    uniq, counts = np.unique(key, return_counts=True)
    bad = np.zeros(n_labels, dtype=bool)
    bad[(uniq[counts != 2] // (int(edge.max()) + 1))] = True
    return ~bad


MAX_CYCLES = 16  # independent closed sets of a group searched exhaustively for shells


def _null_space_mod2(matrix: np.ndarray) -> np.ndarray:
    """Basis (d, k) of the vectors x in GF(2)^k with x @ matrix = 0 (mod 2)."""
    k = len(matrix)
    rows = np.concatenate([matrix % 2, np.eye(k, dtype=matrix.dtype)], axis=1).astype(np.uint8)
    n = matrix.shape[1]
    pivot_row = 0
    for col in range(n):
        hits = np.flatnonzero(rows[pivot_row:, col]) + pivot_row
        if len(hits) == 0:
            continue
        rows[[pivot_row, hits[0]]] = rows[[hits[0], pivot_row]]
        others = np.flatnonzero(rows[:, col])
        others = others[others != pivot_row]
        rows[others] ^= rows[pivot_row]
        pivot_row += 1
        if pivot_row == k:
            break
    return rows[pivot_row:, n:]


class _Patches:
    """Per-patch lookups for :func:`_orient_groups`: faces, half-edges, a probe point pair."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray,
                 edge: np.ndarray) -> None:
        self.vertices, self.faces, self.edge = vertices, faces, edge
        n_p = int(labels.max()) + 1
        self.face_order = np.argsort(labels, kind="stable")
        self.face_start = np.searchsorted(labels[self.face_order], np.arange(n_p + 1))
        self.size = np.diff(self.face_start)
        tri = vertices[faces]
        normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        twice_area = np.linalg.norm(normal, axis=1)
        flat = np.abs(normal[:, 2]) > 1e-12 * np.maximum(1.0, twice_area)  # not a wall
        self.flat = np.bincount(labels, weights=flat, minlength=n_p).astype(np.int64)
        # the largest face of each patch: probes just off its centre, on both sides
        starts = zip(self.face_start[:-1], self.face_start[1:], strict=True)
        best = self.face_order[self.face_start[:-1] + np.array(
            [np.argmax(twice_area[self.face_order[a:b]]) if b > a else 0 for a, b in starts],
            dtype=np.int64)]
        unit = normal[best] / np.maximum(twice_area[best], 1e-300)[:, None]
        offset = 1e-4 * np.sqrt(twice_area[best] / 2)[:, None] * unit
        centre = tri[best].mean(axis=1)
        self.probe_out, self.probe_in = centre + offset, centre - offset
        _, triple = np.unique(np.sort(faces, axis=1), axis=0, return_inverse=True)
        self.triple = triple.ravel()  # faces with the same three vertices share an id

    def face_index(self, patches: np.ndarray) -> np.ndarray:
        return np.concatenate([self.face_order[self.face_start[p]:self.face_start[p + 1]]
                               for p in patches])

    def half_edges(self, patches: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(edge ids, owning patch) of the patches' half-edges."""
        f = self.face_index(patches)
        owner = np.repeat(np.repeat(patches, self.size[patches]), 3)
        return self.edge[(3 * f[:, None] + np.arange(3)).ravel()], owner


def _parity_orient(pt: _Patches, members: np.ndarray) -> tuple[list[np.ndarray], bool]:
    """Orient each patch in ``members`` (a closed surface mod 2) by ray parity within it.

    A patch's outward side is the one outside the members' surface; a patch with the same
    parity on both sides lies inside (or outside) the whole surface on both sides and bounds
    nothing (one of two coincident faces, or a wall between two touching solids) and is left
    out. Returns (oriented faces kept, whether any patch bounds a volume).
    """
    parity = InsideTest(pt.vertices, pt.faces[pt.face_index(members)], orient=False,
                        signed=False)
    side = parity.winding(np.concatenate([pt.probe_out[members], pt.probe_in[members]])) % 2
    out_side, in_side = side[:len(members)], side[len(members):]
    kept = []
    for p, o, i in zip(members, out_side, in_side, strict=True):
        if o != i:
            f = pt.faces[pt.face_index(np.array([p]))]
            kept.append(f if o == 0 else f[:, ::-1])
    return kept, bool(np.any(out_side != in_side))


def _orient_groups(vertices: np.ndarray, faces: np.ndarray, labels: np.ndarray,
                   edge: np.ndarray, open_patches: np.ndarray) -> np.ndarray:
    """Faces of the open patches that, glued at their shared (non-manifold) edges, close.

    Patches of a solid are cut apart where its edges are shared with other solids (two
    buildings with a common wall or roof, a box nested against another's face). Open patches
    sharing edges are grouped, and patches holding an edge used once by the rest of their
    group (the rim of a ground sheet) peeled off until none is. The closed sets of patches
    (every edge used an even number of times: the null space mod 2 of the patch x edge
    incidence) are taken smallest first (fewest faces), skipping sets of coincident triangles,
    which bound nothing (found by hash), each one a shell oriented by ray parity
    (:func:`_parity_orient`).
    Where more than ``MAX_CYCLES`` independent closed sets make the search too large, the
    group is oriented as a whole by its signed volume (right unless it mixes inside-out and
    well-formed solids). Patches in no closed set are left out. Returns the faces to keep.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    pt = _Patches(vertices, faces, labels, edge)
    he, he_owner = pt.half_edges(open_patches)
    n_p = int(labels.max()) + 1
    n_e = int(edge.max()) + 1
    graph = coo_matrix((np.ones(len(he)), (he_owner, n_p + he)), shape=(n_p + n_e, n_p + n_e))
    _, group = connected_components(graph, directed=False)
    by_group = open_patches[np.argsort(group[open_patches], kind="stable")]
    bounds = np.flatnonzero(np.diff(group[by_group])) + 1
    keep: list[np.ndarray] = []
    for members in np.split(by_group, bounds):
        while len(members):  # peel patches with an edge used once by the rest
            e, owner = pt.half_edges(members)
            _, inverse, uses = np.unique(e, return_inverse=True, return_counts=True)
            rim = np.unique(owner[uses[inverse.ravel()] == 1])
            if len(rim) == 0:
                break
            members = np.setdiff1d(members, rim)
        if len(members) == 0:
            continue
        # closed sets of patches: the null space (mod 2) of the patch x edge incidence
        e, owner = pt.half_edges(members)
        _, e_index = np.unique(e, return_inverse=True)
        local_p = np.searchsorted(members, owner)
        incidence = np.zeros((len(members), int(e_index.max()) + 1), dtype=np.int64)
        np.add.at(incidence, (local_p, e_index.ravel()), 1)
        basis = _null_space_mod2(incidence)
        if len(basis) == 0:
            continue
        if len(basis) == 1:  # one closed set: the whole group
            keep += _parity_orient(pt, members[basis[0].astype(bool)])[0]
            continue
        if len(basis) > MAX_CYCLES:  # too many to search: one vote over the group
            f = faces[pt.face_index(members)]
            vol = _six_volume(vertices, f, np.zeros(len(f), dtype=np.int64), 1)[0]
            keep.append(f if vol >= 0 else f[:, ::-1])
            continue
        # every closed set (all 2^d - 1 sums of the basis), as patch bits, by doubling
        sets = np.zeros((1, len(members)), dtype=bool)
        for row in basis.astype(bool):
            sets = np.concatenate([sets, sets ^ row])
        sets = sets[1:]
        # skipped without a ray test: sets of walls only (nothing for a vertical ray to cross)
        # and sets made only of coincident triangles (same three vertices), which bound
        # nothing: found by a 64-bit hash of each triangle, XORed over the set (pairs cancel;
        # a set that does bound a volume is taken for one with probability 2**-64)
        f_index = pt.face_index(members)
        _, t_index = np.unique(pt.triple[f_index], return_inverse=True)
        salt = np.random.default_rng(0).integers(1, 2**63, size=int(t_index.max()) + 1,
                                                 dtype=np.int64)
        patch_hash = np.zeros(len(members), dtype=np.int64)
        np.bitwise_xor.at(patch_hash, np.repeat(np.arange(len(members)), pt.size[members]),
                          salt[t_index.ravel()])
        set_hash = np.zeros(len(sets), dtype=np.int64)
        n_faces = np.zeros(len(sets), dtype=np.int64)
        flat = np.zeros(len(sets), dtype=bool)
        for a in range(0, len(sets), 4096):  # bounded temporaries for large searches
            chunk = sets[a:a + 4096]
            n_faces[a:a + 4096] = chunk @ pt.size[members]
            flat[a:a + 4096] = chunk @ pt.flat[members] > 0
            set_hash[a:a + 4096] = np.bitwise_xor.reduce(
                np.where(chunk, patch_hash, 0), axis=1)
        candidate = flat & (set_hash != 0)
        taken = np.zeros(len(members), dtype=bool)
        todo = np.flatnonzero(candidate)[np.argsort(n_faces[candidate], kind="stable")]
        while len(todo):  # smallest first, each disjoint from the shells already taken
            chosen = sets[todo[0]]
            todo = todo[1:]
            kept, bounded = _parity_orient(pt, members[chosen])
            if bounded:
                keep += kept
                taken |= chosen
                todo = todo[~np.any(sets[todo] & taken, axis=1)]
    return np.concatenate(keep) if keep else np.zeros((0, 3), dtype=np.int64)


def outward_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The faces of the scene's closed shells, each oriented to a positive signed volume.

    A shell is a set of faces joined across edges that exactly two faces use, its orientation
    made consistent face to face and then chosen by its own signed volume, so one inside-out
    building does not turn another that touches it (at a vertex, an edge or a face) inside
    out. Shells cut apart at edges shared with other buildings are glued back by
    :func:`_orient_groups`. Open surfaces (a ground sheet, a facade without its building)
    bound no volume: they are left out of the inside test (they are still obstacles for the
    collision checks). Returns (k, 3) vertex indices, k <= len(faces).
    """
    faces = np.asarray(faces, dtype=np.int64)
    vertices = np.asarray(vertices, dtype=np.float64)
    if len(faces) == 0:
        return faces
    labels, faces, edge = _patches(faces)
    n_labels = int(labels.max()) + 1
    closed = _closed(labels, edge, n_labels)
    volume = _six_volume(vertices, faces, labels, n_labels)
    shell = closed[labels]
    out = faces[shell].copy()
    flip = volume[labels[shell]] < 0
    out[flip] = out[flip][:, ::-1]
    open_patches = np.flatnonzero(~closed)
    if len(open_patches):
        out = np.concatenate([out, _orient_groups(vertices, faces, labels, edge, open_patches)])
    return out


class InsideTest:
    """Batched exact inside test for a scene of closed solids (see the module docstring).

    Args:
        vertices: (n, 3) metres, z up.
        faces: (m, 3) vertex indices; closed shells are re-oriented outward and open
            surfaces left out (:func:`outward_faces`).
        cell: grid cell size in metres (default: chosen from the scene's size).
        orient: re-orient and select the faces as above; False takes them as given.
        signed: count crossings with the sign of the face's normal (the winding number);
            False counts every crossing as 1 (so ``winding() % 2`` is the ray parity).
    """

    def __init__(self, vertices: np.ndarray, faces: np.ndarray, cell: float | None = None,
                 orient: bool = True, signed: bool = True) -> None:
        v = np.asarray(vertices, dtype=np.float64)
        f = outward_faces(v, faces) if orient else np.asarray(faces, dtype=np.int64)
        self.n_faces = len(f)
        a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
        normal = np.cross(b - a, c - a)
        # twice the signed projected area; vertical triangles cannot be crossed by the ray
        keep = np.abs(normal[:, 2]) > 1e-12 * np.maximum(1.0, np.linalg.norm(normal, axis=1))
        a, b, c, normal = a[keep], b[keep], c[keep], normal[keep]
        self.n_triangles = len(a)
        self._a = a
        self._slope = -normal[:, :2] / normal[:, 2:3]  # z = a.z + slope . (p - a)
        self._sign = np.sign(normal[:, 2]) if signed else np.ones(len(normal))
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
        top = np.max(np.stack([a[:, 2], b[:, 2], c[:, 2]], axis=1), axis=1)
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
