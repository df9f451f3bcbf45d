"""Heights above mean sea level <-> heights above the WGS 84 ellipsoid (EGM96 geoid, PROJ).

Missions carry altitudes above mean sea level (home) and above home (items), as MAVLink's
relative frame and QGroundControl do. GeoJSON (RFC 7946, section 4) defines a position's third
value as the height above the WGS 84 ellipsoid; the two differ by the geoid undulation N
(h_ellipsoid = H_amsl + N; about +18 m in Helsinki, +47 m in Zurich). N comes from the EGM96
15-minute grid through PROJ's ``vgridshift``: ``us_nga_egm96_15.tif`` or ``egm96_15.gtx``, found
in pyproj's data folders, ``$PROJ_DATA``/``$PROJ_LIB`` or ``/usr/share/proj`` (Debian's
``proj-data`` package ships ``egm96_15.gtx``; ``make setup`` installs it as root). Without the
grid, :func:`default_geoid` returns None and callers say so instead of converting.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

GRID_NAMES = ("us_nga_egm96_15.tif", "egm96_15.gtx")


def _search_dirs() -> list[Path]:
    dirs = []
    try:
        import pyproj

        dirs += [Path(d) for d in pyproj.datadir.get_data_dir().split(os.pathsep) if d]
    except Exception:  # pyproj missing or without a data dir: search the rest
        pass
    for var in ("PROJ_DATA", "PROJ_LIB"):
        dirs += [Path(d) for d in os.environ.get(var, "").split(os.pathsep) if d]
    return dirs + [Path("/usr/share/proj"), Path("/usr/local/share/proj")]


def find_geoid_grid() -> Path | None:
    """The first EGM96 grid file found (see the module docstring), or None."""
    for folder in _search_dirs():
        for name in GRID_NAMES:
            if (folder / name).is_file():
                return folder / name
    return None


@dataclass(frozen=True)
class GeoidModel:
    """EGM96 undulations from a grid file (PROJ ``vgridshift``)."""

    grid: Path
    name: str = "EGM96"

    def undulation(self, lat, lon) -> np.ndarray:
        """Geoid height N above the WGS 84 ellipsoid at (lat, lon) degrees, metres."""
        from pyproj import Transformer

        shift = Transformer.from_pipeline(f"+proj=vgridshift +grids={self.grid} +multiplier=1")
        lat = np.atleast_1d(np.asarray(lat, dtype=float))
        lon = np.atleast_1d(np.asarray(lon, dtype=float))
        _, _, n = shift.transform(lon, lat, np.zeros_like(lat), errcheck=True)
        return np.asarray(n, dtype=float)

    def amsl_to_ellipsoidal(self, lat, lon, h_amsl) -> np.ndarray:
        return np.asarray(h_amsl, dtype=float) + self.undulation(lat, lon)

    def ellipsoidal_to_amsl(self, lat, lon, h_ellipsoid) -> np.ndarray:
        return np.asarray(h_ellipsoid, dtype=float) - self.undulation(lat, lon)

    def describe(self) -> str:
        return f"{self.name} geoid, grid {self.grid.name} through PROJ vgridshift"


@lru_cache(maxsize=1)
def default_geoid() -> GeoidModel | None:
    """The EGM96 model if a grid is installed, else None."""
    grid = find_geoid_grid()
    return GeoidModel(grid) if grid is not None else None
