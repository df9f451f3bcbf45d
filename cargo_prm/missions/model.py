"""The mission model: a home position and a list of items, in WGS84 with altitudes relative to
home (metres), as MAVLink's ``MAV_FRAME_GLOBAL_RELATIVE_ALT`` has them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from cargo_prm.errors import InputError


class ItemKind(str, Enum):
    """Mission item kinds and their MAVLink commands (``MAV_CMD``)."""

    TAKEOFF = "takeoff"  # MAV_CMD_NAV_TAKEOFF (22)
    WAYPOINT = "waypoint"  # MAV_CMD_NAV_WAYPOINT (16)
    HOLD = "hold"  # MAV_CMD_NAV_LOITER_TIME (19): hover at the delivery point
    LAND = "land"  # MAV_CMD_NAV_LAND (21)
    RTL = "rtl"  # MAV_CMD_NAV_RETURN_TO_LAUNCH (20)

    @property
    def command(self) -> int:
        return MAV_CMD[self]

    @classmethod
    def from_command(cls, command: int) -> ItemKind:
        for kind, cmd in MAV_CMD.items():
            if cmd == command:
                return kind
        raise InputError(f"mission command {command} is not supported (takeoff 22, waypoint 16, "
                         "loiter-time 19, land 21, return-to-launch 20)")


MAV_CMD = {ItemKind.TAKEOFF: 22, ItemKind.WAYPOINT: 16, ItemKind.HOLD: 19, ItemKind.LAND: 21,
           ItemKind.RTL: 20}
MAV_FRAME_GLOBAL = 0  # altitude above mean sea level
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3


@dataclass(frozen=True)
class Home:
    """Home (launch) position: WGS84 degrees and altitude above mean sea level (metres)."""

    lat: float
    lon: float
    alt_amsl: float

    def __post_init__(self) -> None:
        _check_position(self.lat, self.lon, self.alt_amsl, "home")


@dataclass(frozen=True)
class MissionItem:
    """One mission item.

    Attributes:
        kind: what the vehicle does.
        lat, lon: WGS84 degrees (RTL items carry the home position).
        alt: metres above home.
        hold_s: seconds to hover (``HOLD`` items; also a waypoint's hold time).
        acceptance_radius: metres; 0 lets the autopilot choose.
    """

    kind: ItemKind
    lat: float
    lon: float
    alt: float
    hold_s: float = 0.0
    acceptance_radius: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", ItemKind(self.kind))
        _check_position(self.lat, self.lon, self.alt, f"{self.kind.value} item")
        if not (math.isfinite(self.hold_s) and self.hold_s >= 0):
            raise InputError(f"hold time must be a non-negative number of seconds, "
                             f"got {self.hold_s}")


@dataclass(frozen=True)
class Geofence:
    """Where the vehicle may fly: inclusion polygons and an altitude band.

    Attributes:
        polygons: inclusion polygons, each a tuple of (lat, lon) vertices in degrees (WGS84),
            not closed (the last vertex is not the first repeated).
        min_alt, max_alt: allowed altitude above home, metres (the cruise band of the route:
            take-off and landing legs lie below ``min_alt`` by design), or None when the fence
            carries no band.
    """

    polygons: tuple[tuple[tuple[float, float], ...], ...]
    min_alt: float | None = None
    max_alt: float | None = None

    def __post_init__(self) -> None:
        polygons = tuple(tuple((float(a), float(o)) for a, o in poly) for poly in self.polygons)
        object.__setattr__(self, "polygons", polygons)
        for poly in polygons:
            if len(poly) < 3:
                raise InputError("a geofence polygon needs at least three vertices")
            for lat, lon in poly:
                _check_position(lat, lon, 0.0, "geofence vertex")
        if (self.min_alt is None) != (self.max_alt is None):
            raise InputError("a geofence altitude band needs both MIN and MAX")
        if self.min_alt is not None and not (
                math.isfinite(self.min_alt) and math.isfinite(self.max_alt)
                and self.min_alt < self.max_alt):
            raise InputError(f"geofence altitude band must satisfy MIN < MAX, got "
                             f"{self.min_alt}, {self.max_alt}")


@dataclass(frozen=True)
class Mission:
    """Home plus items, in order, and an optional geofence."""

    home: Home
    items: tuple[MissionItem, ...] = field(default_factory=tuple)
    name: str = "cargo_prm mission"
    fence: Geofence | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "items", tuple(self.items))
        if not self.items:
            raise InputError("a mission needs at least one item")

    def positions(self) -> np.ndarray:
        """(n, 3) latitude, longitude, altitude above home of every item."""
        return np.array([[it.lat, it.lon, it.alt] for it in self.items])

    def to_enu(self, origin: tuple[float, float, float] | None = None) -> np.ndarray:
        """(n, 3) item positions in an ENU frame (metres) at ``origin`` (lat, lon, alt AMSL;
        default: home)."""
        from cargo_prm.missions.geo import geodetic_to_enu

        origin = origin or (self.home.lat, self.home.lon, self.home.alt_amsl)
        pos = self.positions()
        return geodetic_to_enu(pos[:, 0], pos[:, 1], pos[:, 2] + self.home.alt_amsl, *origin)

    def close_to(self, other: Mission, deg: float = 1e-7, metres: float = 0.01) -> bool:
        """Same kinds and parameters, positions within ``deg`` degrees and ``metres``."""
        if len(self.items) != len(other.items):
            return False
        home_ok = (abs(self.home.lat - other.home.lat) <= deg
                   and abs(self.home.lon - other.home.lon) <= deg
                   and abs(self.home.alt_amsl - other.home.alt_amsl) <= metres)
        return home_ok and all(
            a.kind == b.kind and abs(a.lat - b.lat) <= deg and abs(a.lon - b.lon) <= deg
            and abs(a.alt - b.alt) <= metres and abs(a.hold_s - b.hold_s) <= 1e-6
            and abs(a.acceptance_radius - b.acceptance_radius) <= 1e-6
            for a, b in zip(self.items, other.items, strict=True)
        )


def _check_position(lat: float, lon: float, alt: float, what: str) -> None:
    values = (lat, lon, alt)
    if not all(isinstance(v, (int, float, np.floating)) and math.isfinite(v) for v in values):
        raise InputError(f"{what} position must be finite numbers, got {values}")
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise InputError(f"{what} latitude/longitude ({lat}, {lon}) out of range")


def mission_from_enu_path(
    waypoints_enu: np.ndarray,
    origin: tuple[float, float, float],
    ground_z: float = 0.0,
    hold_s: float = 0.0,
    finish: str = "land",
    name: str = "cargo_prm mission",
    frame=None,
    land_z: float | None = None,
    fence: Geofence | None = None,
) -> Mission:
    """A delivery mission along a planned path.

    Args:
        waypoints_enu: (p, 3) path in the scene frame (metres, z up), start first.
        origin: WGS84 latitude, longitude (degrees) and altitude AMSL (metres) of the scene's
            (0, 0, 0).
        ground_z: scene z of the ground; home is on the ground below the start.
        hold_s: seconds to hover at the delivery point (0: no hold item).
        finish: ``"land"`` at the delivery point or ``"rtl"``.
        frame: the scene frame's tie to WGS84 (:mod:`cargo_prm.missions.geo`: a
            ``LocalTangentFrame`` or ``ProjectedFrame``); default: a local ENU plane at
            ``origin``.
        land_z: scene z of the surface the vehicle lands on at the goal (default: the ground);
            the land item's altitude is that surface's height above home.
        fence: a geofence to carry with the mission.

    Items: take-off to the start's height, a waypoint per path point after the start, an optional
    hold at the goal, then land or return to launch.
    """
    from cargo_prm.missions.geo import LocalTangentFrame

    wps = np.asarray(waypoints_enu, dtype=float)
    if wps.ndim != 2 or wps.shape[1] != 3 or len(wps) < 2:
        raise InputError("a mission path needs at least two 3-D waypoints")
    if finish not in ("land", "rtl"):
        raise InputError(f"finish must be 'land' or 'rtl', not {finish!r}")
    frame = frame if frame is not None else LocalTangentFrame(tuple(origin))
    home_enu = np.array([wps[0, 0], wps[0, 1], ground_z])
    lat, lon, alt = frame.to_geodetic(np.vstack([home_enu, wps]))
    home = Home(float(lat[0]), float(lon[0]), float(alt[0]))
    rel = alt[1:] - alt[0]
    items = [MissionItem(ItemKind.TAKEOFF, float(lat[1]), float(lon[1]), float(rel[0]))]
    items += [MissionItem(ItemKind.WAYPOINT, float(a), float(o), float(h))
              for a, o, h in zip(lat[2:], lon[2:], rel[1:], strict=True)]
    goal = items[-1]
    if hold_s > 0:
        items.append(MissionItem(ItemKind.HOLD, goal.lat, goal.lon, goal.alt, hold_s=hold_s))
    if finish == "land":
        land_alt = 0.0 if land_z is None else float(land_z - ground_z)
        items.append(MissionItem(ItemKind.LAND, goal.lat, goal.lon, land_alt))
    else:
        items.append(MissionItem(ItemKind.RTL, home.lat, home.lon, 0.0))
    return Mission(home, tuple(items), name, fence)
