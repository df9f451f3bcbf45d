"""Compiled (numba) kernel of the exact segment traversal in :mod:`indoor.grid_checker`.

The same algorithm as the vectorised numpy path there, one segment at a time with an early exit
at the first occupied cell: split the segment into the closed grid columns it meets, and in each
column scan the closed rows its clipped piece spans. Coordinates are in cells.
"""

from __future__ import annotations

import math

import numpy as np

try:
    from numba import njit
except ImportError:  # pragma: no cover - numba is a declared dependency
    njit = None

EPS = 1e-9


def _segments_free_py(occ, clearance, p, q, out):  # pragma: no cover - compiled below
    rows, cols = occ.shape
    for s in range(p.shape[0]):
        u0, v0, u1, v1 = p[s, 0], p[s, 1], q[s, 0], q[s, 1]
        umin, umax = min(u0, u1), max(u0, u1)
        vmin, vmax = min(v0, v1), max(v0, v1)
        if not (umin >= -EPS and vmin >= -EPS and umax <= cols + EPS and vmax <= rows + EPS):
            out[s] = False  # outside the map (or NaN)
            continue
        ca = clearance[min(max(int(v0), 0), rows - 1), min(max(int(u0), 0), cols - 1)]
        cb = clearance[min(max(int(v1), 0), rows - 1), min(max(int(u1), 0), cols - 1)]
        du, dv = u1 - u0, v1 - v0
        if ca + cb > math.hypot(du, dv) + EPS:
            out[s] = True
            continue
        c_lo = max(int(math.ceil(umin - 1.0 - EPS)), 0)
        c_hi = min(int(math.floor(umax + EPS)), cols - 1)
        free = True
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
                    free = False
                    break
            if not free:
                break
        out[s] = free


segments_free_kernel = (
    njit(cache=True, nogil=True)(_segments_free_py) if njit is not None else None
)


def segments_free_cells(occ: np.ndarray, clearance: np.ndarray, p: np.ndarray,
                        q: np.ndarray) -> np.ndarray:
    """(m, 2) starts and ends in cell units -> bool (m,) (compiled kernel)."""
    out = np.empty(len(p), dtype=np.bool_)
    segments_free_kernel(occ, clearance, np.ascontiguousarray(p), np.ascontiguousarray(q), out)
    return out
