"""Scene frames and WGS84, vectorised over arrays.

Two ways a scene's metres are tied to the Earth:

* :class:`LocalTangentFrame`: the scene is a local east-north-up (ENU) tangent plane at an
  origin (x east, y north, z up, metres; pymap3d).
* :class:`ProjectedFrame`: the scene's x and y are a projected coordinate reference system's
  easting and northing (UTM, a national grid; metres) less those of the origin, and z is height
  above the origin's altitude (pyproj). Grid north is not true north away from the central
  meridian (grid convergence), so treating such a scene as ENU misplaces points by metres per
  kilometre; this frame places them exactly as PROJ does.

Both take and give altitudes in the datum of the origin's altitude (metres above mean sea level
in cargo_prm's missions): ``to_geodetic`` adds the scene z to the origin's altitude.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from cargo_prm.errors import InputError


def enu_to_geodetic(e, n, u, lat0: float, lon0: float, alt0: float):
    """ENU metres at origin (lat0, lon0 degrees, alt0 metres above the WGS84 ellipsoid/MSL as
    given) -> latitude, longitude (degrees), altitude (same datum as ``alt0``)."""
    import pymap3d

    return pymap3d.enu2geodetic(np.asarray(e, float), np.asarray(n, float), np.asarray(u, float),
                                lat0, lon0, alt0)


def geodetic_to_enu(lat, lon, alt, lat0: float, lon0: float, alt0: float) -> np.ndarray:
    """Latitude, longitude (degrees), altitude -> (n, 3) ENU metres at the origin."""
    import pymap3d

    e, n, u = pymap3d.geodetic2enu(np.asarray(lat, float), np.asarray(lon, float),
                                   np.asarray(alt, float), lat0, lon0, alt0)
    return np.stack([np.atleast_1d(e), np.atleast_1d(n), np.atleast_1d(u)], axis=1)


@dataclass(frozen=True)
class LocalTangentFrame:
    """A local ENU tangent plane at ``origin`` (lat, lon degrees WGS84, alt metres)."""

    origin: tuple[float, float, float]

    def to_geodetic(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, 3) scene metres -> latitude, longitude (degrees), altitude (metres), each (n,)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        lat, lon, alt = enu_to_geodetic(p[:, 0], p[:, 1], p[:, 2], *self.origin)
        return np.atleast_1d(lat), np.atleast_1d(lon), np.atleast_1d(alt)

    def from_geodetic(self, lat, lon, alt) -> np.ndarray:
        """Latitude, longitude (degrees), altitude (metres) -> (n, 3) scene metres."""
        return geodetic_to_enu(lat, lon, alt, *self.origin)

    def describe(self) -> str:
        return "local ENU tangent plane at the origin"


def parse_crs(crs: str | int):
    """A projected CRS in metres from an EPSG code (``32635``, ``"EPSG:32635"``) or a PROJ
    string; :class:`InputError` naming what is wrong otherwise."""
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        parsed = CRS.from_user_input(crs)
    except CRSError as exc:
        first = str(exc).splitlines()[0] if str(exc) else "unknown CRS"
        raise InputError(f"crs {crs!r} is not a coordinate reference system pyproj knows "
                         f"({first}); give an EPSG code such as \"EPSG:32632\" or a PROJ "
                         "string") from None
    if not parsed.is_projected:
        raise InputError(f"crs {crs!r} is not a projected CRS; a scene in latitude/longitude "
                         "degrees cannot be a mesh: give the projected CRS its metres are in")
    units = {axis.unit_name for axis in parsed.axis_info[:2]}
    if not units <= {"metre", "meter"}:
        raise InputError(f"crs {crs!r} has axes in {', '.join(sorted(units))}; only metre "
                         "grids are supported (convert the mesh, or use a metre CRS)")
    return parsed


MAX_SCALE_ERROR = 0.005  # a CRS whose metres differ from ground metres by more is refused


def check_crs_area(crs: str | int, lat, lon, what: str = "the scene") -> None:
    """Refuse a projected CRS whose metres are not ground metres over ``what``.

    ``lat``, ``lon`` (degrees WGS84; the first point is the origin) must lie inside the CRS's
    area of use (where it has one: a PROJ string has none), and the point scale factor
    (pyproj's meridional and parallel scale) at every point must be within
    ``MAX_SCALE_ERROR`` of 1: the planner takes mesh coordinates for metres, so a web
    Mercator scene (EPSG:3857, scale 2.0 at 60 degrees north) would double every clearance
    in the mesh's favour. :class:`InputError` naming the scale or the area otherwise.
    """
    from pyproj import Proj

    parsed = parse_crs(crs)
    lat = np.atleast_1d(np.asarray(lat, dtype=float))
    lon = np.atleast_1d(np.asarray(lon, dtype=float))
    area = parsed.area_of_use
    if area is not None:
        west, south, east, north = area.bounds
        in_lon = (west <= lon[0] <= east) if west <= east else (lon[0] >= west or lon[0] <= east)
        if not (south <= lat[0] <= north and in_lon):
            name = area.name.split(",")[0].split(" - ")[0].rstrip(".")
            raise InputError(f"crs {crs!r} is made for {name} (lat {south}..{north}, lon "
                             f"{west}..{east}), not for {what} at ({lat[0]:.5f}, {lon[0]:.5f}); "
                             "give the projected CRS the mesh is in")
    factors = Proj(parsed).get_factors(lon, lat, errcheck=False)
    scale = np.concatenate([np.atleast_1d(factors.meridional_scale),
                            np.atleast_1d(factors.parallel_scale)])
    worst = float(scale[np.argmax(np.abs(np.nan_to_num(scale, nan=np.inf) - 1.0))])
    if not np.isfinite(worst) or abs(worst - 1.0) > MAX_SCALE_ERROR:
        raise InputError(f"crs {crs!r} has a scale factor of {worst:.4f} over {what} (more than "
                         f"{MAX_SCALE_ERROR:.1%} from 1): its metres are not metres on the ground;"
                         " use a conformal grid made for the area (its UTM zone or national "
                         "grid) and export the mesh in it")


@dataclass(frozen=True)
class ProjectedFrame:
    """Scene metres in a projected CRS, relative to the origin's grid position.

    Attributes:
        crs: EPSG code or PROJ string (as the sidecar gave it).
        origin: (lat, lon degrees WGS84, alt metres) of scene (0, 0, 0).
    """

    crs: str
    origin: tuple[float, float, float]

    @cached_property
    def _transformers(self):
        from pyproj import Transformer

        crs = parse_crs(self.crs)
        forward = Transformer.from_crs("EPSG:4326", crs, always_xy=True)
        inverse = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
        return forward, inverse

    @cached_property
    def grid_origin(self) -> tuple[float, float]:
        """(easting, northing) of the origin in the CRS, metres."""
        forward, _ = self._transformers
        e, n = forward.transform(self.origin[1], self.origin[0], errcheck=True)
        return float(e), float(n)

    def to_geodetic(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(n, 3) scene metres -> latitude, longitude (degrees), altitude (metres), each (n,)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        _, inverse = self._transformers
        e0, n0 = self.grid_origin
        lon, lat = inverse.transform(p[:, 0] + e0, p[:, 1] + n0)
        return np.atleast_1d(lat), np.atleast_1d(lon), self.origin[2] + p[:, 2]

    def from_geodetic(self, lat, lon, alt) -> np.ndarray:
        """Latitude, longitude (degrees), altitude (metres) -> (n, 3) scene metres."""
        forward, _ = self._transformers
        e0, n0 = self.grid_origin
        e, n = forward.transform(np.atleast_1d(np.asarray(lon, float)),
                                 np.atleast_1d(np.asarray(lat, float)))
        u = np.atleast_1d(np.asarray(alt, float)) - self.origin[2]
        return np.stack([np.asarray(e) - e0, np.asarray(n) - n0, u], axis=1)

    def describe(self) -> str:
        return f"projected CRS {self.crs}, relative to the origin's grid position"
