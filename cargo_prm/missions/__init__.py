"""Waypoint missions: a model, ENU <-> WGS84 conversion, and file formats.

Formats: QGroundControl ``.plan`` (JSON), ``QGC WPL 110`` text (``.waypoints``/``.txt``, as
Mission Planner and MAVProxy use it), KML (``.kml``) and GeoJSON (``.geojson``). Every writer
is atomic; every reader turns a corrupt or truncated file into a one-line
:class:`~cargo_prm.errors.InputError`.
"""

from cargo_prm.missions.io import read_mission, write_mission
from cargo_prm.missions.model import (
    Geofence,
    Home,
    ItemKind,
    Mission,
    MissionItem,
    mission_from_enu_path,
)

__all__ = [
    "Geofence",
    "Home",
    "ItemKind",
    "Mission",
    "MissionItem",
    "mission_from_enu_path",
    "read_mission",
    "write_mission",
]
