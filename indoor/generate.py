"""Seeded generators of the shipped indoor maps (see ``tools/make_indoor_maps.py``).

* ``small_map(level, seed)``: 26 x 27-unit logical matrices (1 unit per cell) of rising
  complexity, in the spirit of the three MATLAB environments of the DDPG+PRM paper: a walled
  border and, per level, more and longer interior walls and blocks. Each map is accepted only if
  the paper's query cells (3, 3) -> (23, 23) and (23, 20) -> (6, 4) are joined in free space
  (4-connected) after a two-cell dilation: every passage is at least five cells wide, so three
  cells stay free after the one-cell inflation of a robot radius.
* ``office_map(seed)``: an office floor of 100 m x 60 m at 0.1 m per cell: two east-west
  corridors, two north-south connecting corridors, rows of rooms of random widths, each room with
  a 1 m door onto its corridor and some rooms with doors to their neighbours.

All randomness comes from one ``np.random.Generator`` seeded by ``seed``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

SMALL_ROWS, SMALL_COLS = 26, 27
SMALL_QUERIES = (((3, 3), (23, 23)), ((23, 20), (6, 4)))


@dataclass(frozen=True)
class SmallMapLevel:
    """Interior obstacles of a small map: wall count and length range (cells), block count."""

    walls: int
    wall_length: tuple[int, int]
    blocks: int


LEVELS = {
    1: SmallMapLevel(walls=2, wall_length=(6, 10), blocks=2),
    2: SmallMapLevel(walls=5, wall_length=(7, 13), blocks=3),
    3: SmallMapLevel(walls=9, wall_length=(7, 15), blocks=5),
}


def _connected(free: np.ndarray, a: tuple[int, int], b: tuple[int, int]) -> bool:
    """4-connected flood fill on ``free[iy, ix]`` (row 0 = bottom) between cells a and b (x, y)."""
    if not (free[a[1], a[0]] and free[b[1], b[0]]):
        return False
    seen = np.zeros_like(free)
    queue = deque([a])
    seen[a[1], a[0]] = True
    while queue:
        x, y = queue.popleft()
        if (x, y) == b:
            return True
        for nx, ny in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if 0 <= nx < free.shape[1] and 0 <= ny < free.shape[0] and free[ny, nx] \
                    and not seen[ny, nx]:
                seen[ny, nx] = True
                queue.append((nx, ny))
    return False


def _plus_dilate(occ: np.ndarray) -> np.ndarray:
    out = occ.copy()
    out[1:] |= occ[:-1]
    out[:-1] |= occ[1:]
    out[:, 1:] |= occ[:, :-1]
    out[:, :-1] |= occ[:, 1:]
    return out


def small_map(level: int, seed: int, max_tries: int = 1000) -> np.ndarray:
    """A 26 x 27 logical matrix (1 = occupied), first row = top, for complexity ``level``."""
    spec = LEVELS[level]
    rng = np.random.default_rng(seed)
    for _ in range(max_tries):
        occ = np.zeros((SMALL_ROWS, SMALL_COLS), dtype=bool)  # row 0 = bottom while drawing
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
        for _ in range(spec.walls):
            length = int(rng.integers(spec.wall_length[0], spec.wall_length[1] + 1))
            if rng.random() < 0.5:
                y = int(rng.integers(2, SMALL_ROWS - 2))
                x0 = int(rng.integers(0, SMALL_COLS - length))
                occ[y, x0:x0 + length] = True
            else:
                x = int(rng.integers(2, SMALL_COLS - 2))
                y0 = int(rng.integers(0, SMALL_ROWS - length))
                occ[y0:y0 + length, x] = True
        for _ in range(spec.blocks):
            w, h = (int(v) for v in rng.integers(2, 5, size=2))
            x0 = int(rng.integers(2, SMALL_COLS - 2 - w))
            y0 = int(rng.integers(2, SMALL_ROWS - 2 - h))
            occ[y0:y0 + h, x0:x0 + w] = True
        border = np.zeros_like(occ)
        border[0, :] = border[-1, :] = border[:, 0] = border[:, -1] = True
        interior = occ & ~border
        free = ~(_plus_dilate(_plus_dilate(interior)) | _plus_dilate(border))
        # keep the query cells and their neighbourhoods clear
        ok = all(
            not interior[max(p[1] - 2, 0):p[1] + 3, max(p[0] - 2, 0):p[0] + 3].any()
            for q in SMALL_QUERIES for p in q
        )
        if ok and all(_connected(free, s, g) for s, g in SMALL_QUERIES):
            return occ[::-1].astype(np.uint8)
    raise RuntimeError(f"no connected level-{level} map found for seed {seed}")


def _fill(grid: np.ndarray, res: float, x0: float, x1: float, y0: float, y1: float,
          value: bool) -> None:
    """Set every cell whose centre lies in [x0, x1] x [y0, y1] (metres; row 0 = bottom)."""
    rows, cols = grid.shape
    c0 = max(int(np.ceil(x0 / res - 0.5)), 0)
    c1 = min(int(np.floor(x1 / res - 0.5)), cols - 1)
    r0 = max(int(np.ceil(y0 / res - 0.5)), 0)
    r1 = min(int(np.floor(y1 / res - 0.5)), rows - 1)
    if c0 <= c1 and r0 <= r1:
        grid[r0:r1 + 1, c0:c1 + 1] = value


OFFICE_WIDTH, OFFICE_HEIGHT, OFFICE_RES = 100.0, 60.0, 0.1
WALL = 0.2
DOOR = 1.0
# (y_low, y_high, door side) of the four bands of rooms; corridors lie between them
ROOM_BANDS = ((0.0, 17.0, "top"), (20.0, 30.0, "bottom"), (30.0, 40.0, "top"),
              (43.0, 60.0, "bottom"))
CORRIDORS_EW = ((17.0, 20.0), (40.0, 43.0))
CORRIDORS_NS = ((30.0, 33.0), (66.0, 69.0))


def office_map(seed: int) -> np.ndarray:
    """A 600 x 1000 occupancy grid (first row = top) of a 100 m x 60 m office at 0.1 m/cell."""
    rng = np.random.default_rng(seed)
    res = OFFICE_RES
    rows, cols = int(round(OFFICE_HEIGHT / res)), int(round(OFFICE_WIDTH / res))
    g = np.zeros((rows, cols), dtype=bool)
    half = WALL / 2
    # outer walls
    _fill(g, res, 0, OFFICE_WIDTH, 0, WALL, True)
    _fill(g, res, 0, OFFICE_WIDTH, OFFICE_HEIGHT - WALL, OFFICE_HEIGHT, True)
    _fill(g, res, 0, WALL, 0, OFFICE_HEIGHT, True)
    _fill(g, res, OFFICE_WIDTH - WALL, OFFICE_WIDTH, 0, OFFICE_HEIGHT, True)
    # band boundaries (corridor walls and the wall between the two middle bands)
    for y in (17.0, 20.0, 30.0, 40.0, 43.0):
        _fill(g, res, 0, OFFICE_WIDTH, y - half, y + half, True)
    for band_lo, band_hi, door_side in ROOM_BANDS:
        spans = _band_spans(band_lo, band_hi)
        for span_lo, span_hi in spans:
            x = span_lo
            edges = [span_lo]
            while x < span_hi:
                x += float(rng.uniform(4.0, 8.0))
                edges.append(min(x, span_hi) if span_hi - x > 3.0 else span_hi)
                x = edges[-1]
            for wall_x in edges[1:-1]:
                _fill(g, res, wall_x - half, wall_x + half, band_lo, band_hi, True)
            for left, right in zip(edges[:-1], edges[1:], strict=True):
                door_x = float(rng.uniform(left + 0.6, right - 0.6 - DOOR))
                wall_y = band_hi if door_side == "top" else band_lo
                _fill(g, res, door_x, door_x + DOOR, wall_y - half - res, wall_y + half + res,
                      False)
                if right < span_hi and rng.random() < 0.35:  # door to the next room
                    door_y = float(rng.uniform(band_lo + 0.8, band_hi - 0.8 - DOOR))
                    _fill(g, res, right - half - res, right + half + res, door_y, door_y + DOOR,
                          False)
    # north-south corridors between the two east-west corridors
    for x_lo, x_hi in CORRIDORS_NS:
        _fill(g, res, x_lo + half, x_hi - half, 17.0 + half, 43.0 - half, False)
        _fill(g, res, x_lo - half, x_lo + half, 20.0 + half, 40.0 - half, True)
        _fill(g, res, x_hi - half, x_hi + half, 20.0 + half, 40.0 - half, True)
        for y_lo, y_hi in CORRIDORS_EW:  # keep east-west corridors open across
            _fill(g, res, x_lo - half, x_hi + half, y_lo + half + res, y_hi - half - res, False)
    return g[::-1]


def _band_spans(band_lo: float, band_hi: float) -> list[tuple[float, float]]:
    """x-ranges of a band of rooms, cut by the north-south corridors in the middle bands."""
    if band_lo >= 20.0 and band_hi <= 40.0:
        cuts = [0.0]
        for x_lo, x_hi in CORRIDORS_NS:
            cuts += [x_lo, x_hi]
        cuts.append(OFFICE_WIDTH)
        return [(cuts[i], cuts[i + 1]) for i in range(0, len(cuts), 2)]
    return [(0.0, OFFICE_WIDTH)]
