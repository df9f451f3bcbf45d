"""Compiled (numba) kernels of the diff-drive robot's sensing and contact tests on a grid.

Grids are stacked as ``occ (M, rows, cols)`` (row 0 = bottom, as :class:`OccupancyMap`), so
robots on different maps of one size share a batch; ``map_idx (B,)`` says which map each robot
is on. Coordinates passed in are in *cells* of the map: ``u = (x - origin_x) / resolution``,
``v = (y - origin_y) / resolution``. Everything outside the grid counts as occupied.

* :func:`lidar_cells`: exact grid ray traversal (Amanatides and Woo, 1987): a beam visits every
  cell its ray crosses in order; its range is the ray parameter where it enters the first
  occupied cell (or leaves the grid), capped at the maximum range. No sampling along the ray.
* :func:`capsules_hit_cells`: does the disc of radius ``r`` swept along the segment p0 -> p1
  (a capsule) overlap any occupied cell? Exact: the distance from the segment to each closed
  cell square of the capsule's bounding box is computed in closed form.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

BIG = 1e30


@njit(cache=True, nogil=True)
def _occupied(occ, m, ix, iy):
    rows, cols = occ.shape[1], occ.shape[2]
    if ix < 0 or iy < 0 or ix >= cols or iy >= rows:
        return True
    return occ[m, iy, ix]


@njit(cache=True, nogil=True)
def _ray(occ, m, u0, v0, dx, dy, max_range):
    """Cells travelled (same units as u, v) before the ray (u0, v0) + t (dx, dy) enters an
    occupied cell; ``max_range`` when none within it. (dx, dy) is a unit vector."""
    ix = int(math.floor(u0))
    iy = int(math.floor(v0))
    if _occupied(occ, m, ix, iy):
        return 0.0
    if dx > 0.0:
        step_x, t_max_x, t_dx = 1, (ix + 1.0 - u0) / dx, 1.0 / dx
    elif dx < 0.0:
        step_x, t_max_x, t_dx = -1, (ix - u0) / dx, -1.0 / dx
    else:
        step_x, t_max_x, t_dx = 0, BIG, BIG
    if dy > 0.0:
        step_y, t_max_y, t_dy = 1, (iy + 1.0 - v0) / dy, 1.0 / dy
    elif dy < 0.0:
        step_y, t_max_y, t_dy = -1, (iy - v0) / dy, -1.0 / dy
    else:
        step_y, t_max_y, t_dy = 0, BIG, BIG
    while True:
        if t_max_x < t_max_y:
            t = t_max_x
            ix += step_x
            t_max_x += t_dx
        else:
            t = t_max_y
            iy += step_y
            t_max_y += t_dy
        if t >= max_range:
            return max_range
        if _occupied(occ, m, ix, iy):
            return t


@njit(cache=True, nogil=True, parallel=False)
def lidar_cells(occ, map_idx, u, v, heading, angles, max_range, out):
    """Ranges (cells) of beams at ``heading + angles`` from (u, v) for B robots -> out (B, K)."""
    for b in prange(u.shape[0]):
        m = map_idx[b]
        for k in range(angles.shape[0]):
            a = heading[b] + angles[k]
            out[b, k] = _ray(occ, m, u[b], v[b], math.cos(a), math.sin(a), max_range)


@njit(cache=True, nogil=True)
def _point_box_d2(px, py, x0, y0, x1, y1):
    ddx = max(x0 - px, 0.0, px - x1)
    ddy = max(y0 - py, 0.0, py - y1)
    return ddx * ddx + ddy * ddy


@njit(cache=True, nogil=True)
def _point_segment_d2(px, py, ax, ay, bx, by):
    ex, ey = bx - ax, by - ay
    den = ex * ex + ey * ey
    t = 0.0 if den <= 0.0 else min(max(((px - ax) * ex + (py - ay) * ey) / den, 0.0), 1.0)
    qx, qy = ax + t * ex - px, ay + t * ey - py
    return qx * qx + qy * qy


@njit(cache=True, nogil=True)
def _segment_meets_box(ax, ay, bx, by, x0, y0, x1, y1):
    """Liang-Barsky clip: does the closed segment a-b meet the closed box?"""
    t0, t1 = 0.0, 1.0
    d = (bx - ax, by - ay)
    lo = (x0, y0)
    hi = (x1, y1)
    s = (ax, ay)
    for i in range(2):
        if abs(d[i]) < 1e-15:
            if s[i] < lo[i] or s[i] > hi[i]:
                return False
        else:
            ta = (lo[i] - s[i]) / d[i]
            tb = (hi[i] - s[i]) / d[i]
            if ta > tb:
                ta, tb = tb, ta
            t0 = max(t0, ta)
            t1 = min(t1, tb)
            if t0 > t1:
                return False
    return True


@njit(cache=True, nogil=True)
def _segment_box_d2(ax, ay, bx, by, x0, y0, x1, y1):
    """Squared distance between the closed segment a-b and the closed box (2-D, exact)."""
    if _segment_meets_box(ax, ay, bx, by, x0, y0, x1, y1):
        return 0.0
    d2 = min(_point_box_d2(ax, ay, x0, y0, x1, y1), _point_box_d2(bx, by, x0, y0, x1, y1))
    d2 = min(d2, _point_segment_d2(x0, y0, ax, ay, bx, by))
    d2 = min(d2, _point_segment_d2(x1, y0, ax, ay, bx, by))
    d2 = min(d2, _point_segment_d2(x0, y1, ax, ay, bx, by))
    return min(d2, _point_segment_d2(x1, y1, ax, ay, bx, by))


@njit(cache=True, nogil=True)
def capsules_hit_cells(occ, map_idx, u0, v0, u1, v1, radii, out):
    """``out[b]``: the disc of ``radii[b]`` (cells) swept from (u0, v0) to (u1, v1) overlaps an
    occupied cell (closed squares; touching counts) or leaves the grid."""
    for b in range(u0.shape[0]):
        m = map_idx[b]
        radius = radii[b]
        r2 = radius * radius
        ax, ay, bx, by = u0[b], v0[b], u1[b], v1[b]
        c_lo = int(math.floor(min(ax, bx) - radius))
        c_hi = int(math.floor(max(ax, bx) + radius))
        r_lo = int(math.floor(min(ay, by) - radius))
        r_hi = int(math.floor(max(ay, by) + radius))
        hit = False
        for iy in range(r_lo, r_hi + 1):
            for ix in range(c_lo, c_hi + 1):
                if _occupied(occ, m, ix, iy) and _segment_box_d2(
                        ax, ay, bx, by, ix, iy, ix + 1.0, iy + 1.0) <= r2:
                    hit = True
                    break
            if hit:
                break
        out[b] = hit


def lidar(occ: np.ndarray, map_idx: np.ndarray, uvh: np.ndarray, angles: np.ndarray,
          max_range_cells: float) -> np.ndarray:
    """(B, 3) poses (u, v cells; heading rad) -> (B, K) ranges in cells."""
    out = np.empty((len(uvh), len(angles)))
    lidar_cells(occ, map_idx, np.ascontiguousarray(uvh[:, 0]), np.ascontiguousarray(uvh[:, 1]),
                np.ascontiguousarray(uvh[:, 2]), np.ascontiguousarray(angles, dtype=float),
                float(max_range_cells), out)
    return out


def capsules_hit(occ: np.ndarray, map_idx: np.ndarray, p0: np.ndarray, p1: np.ndarray,
                 radius_cells) -> np.ndarray:
    """(B, 2) segment ends (cells), radius (cells; scalar or (B,)) -> bool (B,): the swept disc
    touches an occupied cell."""
    out = np.empty(len(p0), dtype=np.bool_)
    radii = np.ascontiguousarray(np.broadcast_to(np.asarray(radius_cells, dtype=float),
                                                 (len(p0),)))
    capsules_hit_cells(occ, map_idx, np.ascontiguousarray(p0[:, 0]),
                       np.ascontiguousarray(p0[:, 1]), np.ascontiguousarray(p1[:, 0]),
                       np.ascontiguousarray(p1[:, 1]), radii, out)
    return out
