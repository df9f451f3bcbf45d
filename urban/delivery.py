"""A delivery mission as it is flown: take-off column, planned legs, descent, geofence.

Builds the :class:`~cargo_prm.missions.Mission` of a planned path in a scene: home on the ground
below the start, a take-off to the start, a waypoint per path point, an optional hold, then a
landing at the goal (on the ground, or on the roof below it) or a return to launch along the
planned path reversed (every leg of it a roadmap edge, and the final descent the take-off column
already checked). Positions go through the scene's geodetic frame (a local ENU plane or its
projected CRS). The geofence is an inclusion polygon around the planning extent with the route's
altitude band above home.
"""

from __future__ import annotations

import numpy as np

from cargo_prm.errors import InputError
from cargo_prm.missions import Geofence, Mission, mission_from_enu_path


def scene_geofence(world) -> Geofence:
    """Inclusion polygon around ``world``'s planning extent (WGS84) and its altitude band
    (metres above home, which is on the ground)."""
    (x0, y0), (x1, y1) = world.scene.planning_extent
    corners = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
    lat, lon, _ = world.scene.geo_frame().to_geodetic(corners)
    band = world.checker.band
    return Geofence((tuple(zip(lat.tolist(), lon.tolist(), strict=True)),),
                    float(band.min_height), float(band.max_height))


def delivery_mission(world, waypoints: np.ndarray, hold_s: float = 0.0, finish: str = "land",
                     land_z: float | None = None, name: str | None = None) -> Mission:
    """The mission of a planned path (scene metres, start first); see the module docstring.

    Raises:
        InputError: the scene has no origin (it cannot be geo-referenced).
    """
    scene = world.scene
    frame = scene.geo_frame()
    wps = np.asarray(waypoints, dtype=float)
    mission = mission_from_enu_path(wps, scene.origin, scene.ground_z, hold_s=hold_s,
                                    finish="land" if finish == "land" else "rtl",
                                    name=name or f"{scene.name} delivery", frame=frame,
                                    land_z=land_z, fence=scene_geofence(world))
    if finish != "rtl":
        return mission
    if len(wps) < 2:
        raise InputError("a mission path needs at least two 3-D waypoints")
    back = mission_from_enu_path(np.vstack([wps, wps[-2::-1]]), scene.origin, scene.ground_z,
                                 hold_s=0.0, finish="rtl", frame=frame)
    out = list(mission.items[:-1])  # everything up to the RTL item
    out += list(back.items[len(wps):])  # the way back, then RTL from above home
    return Mission(mission.home, tuple(out), mission.name, mission.fence)
