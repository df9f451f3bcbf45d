"""Seeded training maps for the diff-drive agent, and start-goal tasks on any map.

Training maps are NOT the evaluation maps (the shipped env1-3 and office): they come from their
own generator, with their own seeds, at another size and resolution (32 m x 32 m at 0.2 m per
cell). Three kinds, drawn per map:

* ``rooms``: the square split recursively into rooms (walls 0.2 m thick) with 0.9-1.6 m doors,
  plus a little furniture;
* ``corridors``: long parallel walls 1.2-3 m apart with openings, and cross walls;
* ``clutter``: an open hall scattered with boxes 0.3-2 m wide and a few wall stubs.

:class:`TaskSampler` draws start-goal pairs up to ``max_distance`` apart in free space, both in
the same connected free region (after inflation by the robot radius plus a margin), with the
start's disc clear of obstacles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt, label

from cargo_prm.errors import InputError
from indoor.occupancy import OccupancyMap

TRAIN_SIZE, TRAIN_RES = 32.0, 0.2
WALL = 0.2
KINDS = ("rooms", "corridors", "clutter")


def _box(g: np.ndarray, res: float, x0: float, y0: float, x1: float, y1: float,
         value: bool = True) -> None:
    rows, cols = g.shape
    c0, c1 = max(int(np.floor(x0 / res)), 0), min(int(np.ceil(x1 / res)), cols)
    r0, r1 = max(int(np.floor(y0 / res)), 0), min(int(np.ceil(y1 / res)), rows)
    if c0 < c1 and r0 < r1:
        g[r0:r1, c0:c1] = value


def _wall_with_doors(g, res, rng, vertical: bool, at: float, lo: float, hi: float,
                     doors: int) -> None:
    half = WALL / 2
    if vertical:
        _box(g, res, at - half, lo, at + half, hi)
    else:
        _box(g, res, lo, at - half, hi, at + half)
    for _ in range(doors):
        width = float(rng.uniform(0.9, 1.6))
        if hi - lo < width + 0.6:
            continue
        d0 = float(rng.uniform(lo + 0.3, hi - 0.3 - width))
        if vertical:
            _box(g, res, at - half - res, d0, at + half + res, d0 + width, False)
        else:
            _box(g, res, d0, at - half - res, d0 + width, at + half + res, False)


def _rooms(g, res, rng, x0, y0, x1, y1, depth=0) -> None:
    w, h = x1 - x0, y1 - y0
    if max(w, h) < 6.0 or depth > 5 or (depth > 1 and rng.random() < 0.15):
        for _ in range(int(rng.integers(0, 3))):  # furniture
            bw, bh = rng.uniform(0.4, 1.5, size=2)
            if w > bw + 2.0 and h > bh + 2.0:
                bx = rng.uniform(x0 + 0.8, x1 - 0.8 - bw)
                by = rng.uniform(y0 + 0.8, y1 - 0.8 - bh)
                _box(g, res, bx, by, bx + bw, by + bh)
        return
    vertical = w > h if abs(w - h) > 1.0 else bool(rng.random() < 0.5)
    if vertical:
        at = float(rng.uniform(x0 + 0.35 * w, x1 - 0.35 * w))
        _wall_with_doors(g, res, rng, True, at, y0, y1, int(rng.integers(1, 3)))
        _rooms(g, res, rng, x0, y0, at, y1, depth + 1)
        _rooms(g, res, rng, at, y0, x1, y1, depth + 1)
    else:
        at = float(rng.uniform(y0 + 0.35 * h, y1 - 0.35 * h))
        _wall_with_doors(g, res, rng, False, at, x0, x1, int(rng.integers(1, 3)))
        _rooms(g, res, rng, x0, y0, x1, at, depth + 1)
        _rooms(g, res, rng, x0, at, x1, y1, depth + 1)


def _corridors(g, res, rng, size) -> None:
    vertical = bool(rng.random() < 0.5)
    at = float(rng.uniform(1.5, 3.0))
    while at < size - 1.5:
        lo, hi = (0.0, size) if rng.random() < 0.5 else sorted(rng.uniform(0, size, 2))
        _wall_with_doors(g, res, rng, vertical, at, lo, hi, int(rng.integers(1, 4)))
        at += float(rng.uniform(1.2, 3.0))
    for _ in range(int(rng.integers(2, 6))):  # cross walls
        at = float(rng.uniform(2.0, size - 2.0))
        lo = float(rng.uniform(0, size - 4.0))
        _wall_with_doors(g, res, rng, not vertical, at, lo, lo + float(rng.uniform(3.0, 10.0)),
                         int(rng.integers(0, 2)))


def _clutter(g, res, rng, size) -> None:
    for _ in range(int(rng.integers(15, 40))):
        bw, bh = rng.uniform(0.3, 2.0, size=2)
        bx, by = rng.uniform(0.5, size - 0.5 - bw), rng.uniform(0.5, size - 0.5 - bh)
        _box(g, res, bx, by, bx + bw, by + bh)
    for _ in range(int(rng.integers(2, 6))):
        vertical = bool(rng.random() < 0.5)
        at, lo = rng.uniform(2.0, size - 2.0), rng.uniform(0.0, size - 3.0)
        _wall_with_doors(g, res, rng, vertical, float(at), float(lo),
                         float(lo + rng.uniform(2.0, 8.0)), 0)


def training_map(seed: int, size: float = TRAIN_SIZE, res: float = TRAIN_RES) -> OccupancyMap:
    """One seeded training map (row 0 = bottom, walled border), kind chosen by the seed."""
    rng = np.random.default_rng([7919, int(seed)])  # a stream apart from the shipped maps' seeds
    n = int(round(size / res))
    g = np.zeros((n, n), dtype=bool)
    kind = KINDS[int(rng.integers(len(KINDS)))]
    if kind == "rooms":
        _rooms(g, res, rng, 0.0, 0.0, size, size)
    elif kind == "corridors":
        _corridors(g, res, rng, size)
    else:
        _clutter(g, res, rng, size)
    g[0, :] = g[-1, :] = g[:, 0] = g[:, -1] = True
    return OccupancyMap(g, res, (0.0, 0.0), f"training map {kind} seed {seed}")


@dataclass
class TaskSampler:
    """Draws start-goal tasks on maps of one shape.

    Args:
        maps: raw occupancy maps.
        clearance: start and goal keep at least this far from obstacles, m (robot radius +
            margin).
        min_distance, max_distance: start-goal distance range, m.
    """

    maps: list[OccupancyMap]
    clearance: float = 0.35
    min_distance: float = 1.0
    max_distance: float = 10.0

    def __post_init__(self) -> None:
        self._labels, self._free_cells = [], []
        for m in self.maps:
            edt = distance_transform_edt(~m.occupied) * m.resolution  # centre to occupied centre
            free = edt >= self.clearance + 0.5 * m.resolution * np.sqrt(2.0)
            labels, _ = label(free)
            cells = np.argwhere(free)  # (n, 2) rows (iy), cols (ix)
            if len(cells) == 0:
                raise InputError(f"map {m.source} has no free cell with {self.clearance} m of "
                                 "clearance")
            self._labels.append(labels)
            self._free_cells.append(cells)

    def sample(self, n: int, rng: np.random.Generator, map_idx: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``starts (n, 2), goals (n, 2), map_idx (n,)``: cell-centre points (m) of the same
        free region, ``min_distance`` to ``max_distance`` apart."""
        if map_idx is None:
            map_idx = rng.integers(len(self.maps), size=n)
        starts, goals = np.zeros((n, 2)), np.zeros((n, 2))
        for m in np.unique(map_idx):
            sel = np.flatnonzero(map_idx == m)
            starts[sel], goals[sel] = self._sample_on(int(m), len(sel), rng)
        return starts, goals, np.asarray(map_idx, dtype=np.int64)

    def _sample_on(self, m: int, n: int, rng: np.random.Generator):
        grid, labels, cells = self.maps[m], self._labels[m], self._free_cells[m]
        res, (ox, oy) = grid.resolution, grid.origin
        out_s, out_g = np.zeros((n, 2)), np.zeros((n, 2))
        todo = np.arange(n)
        for _ in range(200):
            if todo.size == 0:
                break
            k = todo.size * 4
            s = cells[rng.integers(len(cells), size=k)]
            ang = rng.uniform(-np.pi, np.pi, size=k)
            dist = rng.uniform(self.min_distance, self.max_distance, size=k)
            gx = (s[:, 1] + 0.5) * res + ox + dist * np.cos(ang)
            gy = (s[:, 0] + 0.5) * res + oy + dist * np.sin(ang)
            gi = np.floor((gx - ox) / res).astype(np.int64)
            gj = np.floor((gy - oy) / res).astype(np.int64)
            inside = (gi >= 0) & (gj >= 0) & (gi < grid.cols) & (gj < grid.rows)
            ok = np.zeros(k, dtype=bool)
            li = labels[s[inside, 0], s[inside, 1]]
            lg = labels[gj[inside], gi[inside]]
            ok[inside] = (li > 0) & (li == lg)
            good = np.flatnonzero(ok)[:todo.size]
            take = todo[:good.size]
            out_s[take] = (s[good][:, ::-1] + 0.5) * res + np.array([ox, oy])
            out_g[take] = (np.column_stack([gj[good], gi[good]])[:, ::-1] + 0.5) * res \
                + np.array([ox, oy])
            todo = todo[good.size:]
        if todo.size:
            raise InputError(f"could not draw {n} start-goal pairs {self.min_distance:g}-"
                             f"{self.max_distance:g} m apart on {grid.source}")
        return out_s, out_g
