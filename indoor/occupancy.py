"""2-D occupancy grids in metric coordinates, and their inflation by a robot radius.

Frame: the map frame is x to the right, y up (ENU-like, metres). ``occupied[iy, ix]`` is the
cell whose lower-left corner is ``origin + (ix, iy) * resolution``; row 0 is the *bottom* row.
Image-like sources (MATLAB logical matrices, PNG/PGM, ROS map_server images) store their top row
first; the loaders in :mod:`indoor.map_io` flip them so that both conventions agree:

* MATLAB ``binaryOccupancyMap(M, res)``: element ``M(1, 1)`` (top-left) is the cell centred at
  ``(0.5 / res, (rows - 0.5) / res)`` with the map's lower-left corner at (0, 0).
* ROS map_server: ``origin`` is the pose of the lower-left pixel's corner; pixel (row 0, col 0)
  is centred at ``origin + (0.5, rows - 0.5) * resolution``.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from cargo_prm.errors import InputError
from cargo_prm.space import Space


@dataclass(frozen=True)
class OccupancyMap:
    """A binary occupancy grid.

    Attributes:
        occupied: bool (rows, cols); True = occupied; row 0 is the bottom row (lowest y).
        resolution: cell size in metres (MATLAB's ``Resolution`` is its inverse, cells/metre).
        origin: (2,) map-frame coordinates (metres) of the lower-left corner of cell (0, 0).
        source: where the map came from (a file path or a description).
    """

    occupied: np.ndarray
    resolution: float = 1.0
    origin: tuple[float, float] = (0.0, 0.0)
    source: str = ""

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied)
        if occ.ndim != 2 or occ.shape[0] < 1 or occ.shape[1] < 1:
            raise InputError(f"an occupancy map must be a non-empty 2-D grid, got {occ.shape}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise InputError(f"map resolution must be a positive number of metres per cell, "
                             f"got {self.resolution}")
        origin = tuple(float(v) for v in self.origin)
        if len(origin) != 2 or not all(math.isfinite(v) for v in origin):
            raise InputError(f"map origin must be two finite numbers, got {self.origin}")
        object.__setattr__(self, "occupied", np.ascontiguousarray(occ, dtype=bool))
        object.__setattr__(self, "origin", origin)

    @classmethod
    def from_top_down(
        cls,
        grid_top_first: np.ndarray,
        resolution: float = 1.0,
        origin: tuple[float, float] = (0.0, 0.0),
        source: str = "",
    ) -> OccupancyMap:
        """Build from an image-ordered grid (first row = top of the map)."""
        return cls(np.asarray(grid_top_first, dtype=bool)[::-1], resolution, origin, source)

    @property
    def rows(self) -> int:
        return int(self.occupied.shape[0])

    @property
    def cols(self) -> int:
        return int(self.occupied.shape[1])

    @property
    def width(self) -> float:
        """Extent along x, metres."""
        return self.cols * self.resolution

    @property
    def height(self) -> float:
        """Extent along y, metres."""
        return self.rows * self.resolution

    def space(self) -> Space:
        """The configuration space covered by the map (x, y in metres)."""
        ox, oy = self.origin
        return Space(np.array([ox, oy]), np.array([ox + self.width, oy + self.height]))

    def world_to_cell(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(n, 2) map-frame points (metres) -> integer column ``ix`` and row ``iy`` (may lie
        outside the grid)."""
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        ix = np.floor((pts[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        iy = np.floor((pts[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        return ix, iy

    def cell_center(self, ix: np.ndarray, iy: np.ndarray) -> np.ndarray:
        """Cell indices (column, row from the bottom) -> (n, 2) centres in metres."""
        ix = np.asarray(ix, dtype=float)
        iy = np.asarray(iy, dtype=float)
        return np.stack(
            [self.origin[0] + (ix + 0.5) * self.resolution,
             self.origin[1] + (iy + 0.5) * self.resolution],
            axis=-1,
        )

    def free_fraction(self) -> float:
        return float(1.0 - self.occupied.mean())

    def fingerprint(self) -> str:
        """SHA-256 (hex, 32 chars) of the grid, its resolution and origin."""
        h = hashlib.sha256()
        h.update(np.packbits(self.occupied).tobytes())
        h.update(repr((self.occupied.shape, self.resolution, self.origin)).encode())
        return h.hexdigest()[:32]


def inflation_cells(radius: float, resolution: float) -> int:
    """Robot radius (metres) rounded up to whole cells, as MATLAB's ``inflate`` does."""
    if not (math.isfinite(radius) and radius >= 0):
        raise InputError(f"robot radius must be a non-negative number of metres, got {radius}")
    return int(math.ceil(radius / resolution - 1e-9))


def inflate(grid: OccupancyMap, radius: float) -> OccupancyMap:
    """Every cell whose centre is within ``radius`` (metres, rounded up to whole cells) of an
    occupied cell's centre becomes occupied: a disc-shaped dilation, like MATLAB's ``inflate``.
    The map border is not an obstacle."""
    cells = inflation_cells(radius, grid.resolution)
    if cells == 0 or not grid.occupied.any():
        return grid
    distance = distance_transform_edt(~grid.occupied)
    inflated = distance <= cells + 1e-9
    return OccupancyMap(inflated, grid.resolution, grid.origin, grid.source)
