"""Compiled (numba) kernels of the exact segment traversal in :mod:`indoor.grid_checker`.

The same algorithm as the vectorised numpy path there, one segment at a time with an early exit
at the first occupied cell: split the segment into the closed grid columns it meets, and in each
column scan the closed rows its clipped piece spans. Coordinates are in cells. Two loops share
the per-segment test: over (start, end) arrays, and over index pairs into a node array in metres
(what a roadmap build validates: no gathered copies of the end points).
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    njit = None

EPS = 1e-9


def _segment_free_py(occ, clearance, u0, v0, u1, v1):  # pragma: no cover - compiled below
    rows, cols = occ.shape
    umin, umax = min(u0, u1), max(u0, u1)
    vmin, vmax = min(v0, v1), max(v0, v1)
    if not (umin >= -EPS and vmin >= -EPS and umax <= cols + EPS and vmax <= rows + EPS):
        return False  # outside the map (or NaN)
    ca = clearance[min(max(int(v0), 0), rows - 1), min(max(int(u0), 0), cols - 1)]
    cb = clearance[min(max(int(v1), 0), rows - 1), min(max(int(u1), 0), cols - 1)]
    du, dv = u1 - u0, v1 - v0
    if ca + cb > math.hypot(du, dv) + EPS:
        return True
    c_lo = max(int(math.ceil(umin - 1.0 - EPS)), 0)
    c_hi = min(int(math.floor(umax + EPS)), cols - 1)
    for c in range(c_lo, c_hi + 1):
        if abs(du) < 1e-9:
            va, vb = vmin, vmax
        else:
            ua = max(c - EPS, umin)
            ub = min(c + 1.0 + EPS, umax)
            ta = min(max((ua - u0) / du, 0.0), 1.0)
            tb = min(max((ub - u0) / du, 0.0), 1.0)
            va, vb = v0 + ta * dv, v0 + tb * dv
        r_lo = max(int(math.ceil(min(va, vb) - EPS - 1.0)), 0)
        r_hi = min(int(math.floor(max(va, vb) + EPS)), rows - 1)
        for r in range(r_lo, r_hi + 1):
            if occ[r, c]:
                return False
    return True


def _segments_free_py(occ, clearance, p, q, out):  # pragma: no cover - compiled below
    for s in range(p.shape[0]):
        out[s] = _segment_free(occ, clearance, p[s, 0], p[s, 1], q[s, 0], q[s, 1])


def _pairs_free_py(occ, clearance, nodes, pairs, ox, oy, res, ok, length):  # pragma: no cover
    for s in range(pairs.shape[0]):
        i, j = pairs[s, 0], pairs[s, 1]
        x0, y0, x1, y1 = nodes[i, 0], nodes[i, 1], nodes[j, 0], nodes[j, 1]
        length[s] = math.hypot(x1 - x0, y1 - y0)
        ok[s] = _segment_free(occ, clearance, (x0 - ox) / res, (y0 - oy) / res,
                              (x1 - ox) / res, (y1 - oy) / res)  # as _to_cells divides


if njit is not None:
    _segment_free = njit(cache=True, nogil=True, inline="always")(_segment_free_py)
    segments_free_kernel = njit(cache=True, nogil=True)(_segments_free_py)
    pairs_free_kernel = njit(cache=True, nogil=True)(_pairs_free_py)
else:  # pragma: no cover
    _segment_free = _segment_free_py
    segments_free_kernel = pairs_free_kernel = None


def segments_free_cells(occ: np.ndarray, clearance: np.ndarray, p: np.ndarray,
                        q: np.ndarray) -> np.ndarray:
    """(m, 2) starts and ends in cell units -> bool (m,) (compiled kernel)."""
    out = np.empty(len(p), dtype=np.bool_)
    segments_free_kernel(occ, clearance, np.ascontiguousarray(p), np.ascontiguousarray(q), out)
    return out


def pairs_free_metres(occ: np.ndarray, clearance: np.ndarray, nodes: np.ndarray,
                      pairs: np.ndarray, origin: tuple[float, float], resolution: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Segments ``nodes[pairs[s, 0]] -> nodes[pairs[s, 1]]`` ((n, >=2) metres, (m, 2) indices)
    -> (free bool (m,), Euclidean length in metres (m,)) (compiled kernel)."""
    ok = np.empty(len(pairs), dtype=np.bool_)
    length = np.empty(len(pairs))
    pairs_free_kernel(occ, clearance, np.ascontiguousarray(nodes, dtype=np.float64),
                      np.ascontiguousarray(pairs, dtype=np.int64), float(origin[0]),
                      float(origin[1]), float(resolution), ok, length)
    return ok, length
