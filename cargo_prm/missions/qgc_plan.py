"""QGroundControl ``.plan`` files (JSON), written as QGroundControl writes them.

Top level: ``fileType`` "Plan", ``version`` 1, ``groundStation``, ``mission``, ``geoFence`` and
``rallyPoints``. The mission holds ``plannedHomePosition`` [lat, lon, alt AMSL] and ``items`` of
type ``SimpleItem`` with ``command``, ``frame`` (3 = global, altitude relative to home),
``params`` (7 numbers, NaN written as null), ``Altitude``, ``AltitudeMode`` (1 = relative),
``AMSLAltAboveTerrain`` (null), ``autoContinue`` and ``doJumpId``.

``geoFence`` (version 2, as QGroundControl's GeoFenceController saves it): ``polygons`` of
``{"version": 1, "inclusion": true, "polygon": [[lat, lon], ...]}`` and ``circles``. A QGC plan
has no field for an altitude band (QGroundControl leaves it to vehicle parameters such as
ArduPilot's FENCE_ALT_MAX); the mission's band travels in an extra key,
``cargo_prm_altitude_band_m`` ``[min, max]`` above home, which QGroundControl ignores. The band
is the route's cruise band: the take-off climb from 0 m and the final descent lie below its
floor by design (an ArduPilot floor, FENCE_ALT_MIN, is meant to be disabled for landing:
FENCE_AUTOENABLE = 2, or MAV_CMD_DO_FENCE_ENABLE param1 = 2).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from cargo_prm.atomic import write_text_atomic
from cargo_prm.errors import InputError
from cargo_prm.missions.model import (
    MAV_FRAME_GLOBAL,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    Geofence,
    Home,
    ItemKind,
    Mission,
    MissionItem,
)

MAV_FRAME_MISSION = 2
MAV_TYPE_QUADROTOR = 2
MAV_AUTOPILOT_PX4 = 12
RELATIVE_FRAMES = {MAV_FRAME_GLOBAL_RELATIVE_ALT, 6}  # 6: the deprecated _INT twin
ABSOLUTE_FRAMES = {MAV_FRAME_GLOBAL, 5}


def _params(item: MissionItem) -> list:
    nan = math.nan
    if item.kind is ItemKind.TAKEOFF:
        head = [0.0, 0.0, 0.0, nan]
    elif item.kind is ItemKind.WAYPOINT:
        head = [item.hold_s, item.acceptance_radius, 0.0, nan]
    elif item.kind is ItemKind.HOLD:
        head = [item.hold_s, 0.0, 0.0, nan]
    else:  # land
        head = [0.0, 0.0, 0.0, nan]
    return head + [item.lat, item.lon, item.alt]


def _json_number(value: float):
    return None if isinstance(value, float) and math.isnan(value) else value


def to_plan_dict(mission: Mission) -> dict:
    items = []
    for jump_id, item in enumerate(mission.items, start=1):
        if item.kind is ItemKind.RTL:
            items.append({"autoContinue": True, "command": item.kind.command,
                          "doJumpId": jump_id, "frame": MAV_FRAME_MISSION,
                          "params": [0, 0, 0, 0, 0, 0, 0], "type": "SimpleItem"})
            continue
        items.append({
            "AMSLAltAboveTerrain": None,
            "Altitude": item.alt,
            "AltitudeMode": 1,
            "autoContinue": True,
            "command": item.kind.command,
            "doJumpId": jump_id,
            "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
            "params": [_json_number(v) for v in _params(item)],
            "type": "SimpleItem",
        })
    home = mission.home
    return {
        "fileType": "Plan",
        "geoFence": _fence_dict(mission.fence),
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": 15,
            "firmwareType": MAV_AUTOPILOT_PX4,
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": 5,
            "items": items,
            "plannedHomePosition": [home.lat, home.lon, home.alt_amsl],
            "vehicleType": MAV_TYPE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [], "version": 2},
        "version": 1,
    }


BAND_KEY = "cargo_prm_altitude_band_m"


def _fence_dict(fence: Geofence | None) -> dict:
    out: dict = {"circles": [], "polygons": [], "version": 2}
    if fence is None:
        return out
    out["polygons"] = [{"inclusion": True, "polygon": [[lat, lon] for lat, lon in poly],
                        "version": 1} for poly in fence.polygons]
    if fence.min_alt is not None:
        out[BAND_KEY] = [fence.min_alt, fence.max_alt]
    return out


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _read_fence(doc: dict) -> Geofence | None:
    """The plan's ``geoFence``, validated key by key (:class:`InputError` naming the key)."""
    fence = doc.get("geoFence")
    if fence is None:
        return None
    if not isinstance(fence, dict):
        raise InputError("geoFence must be an object with \"polygons\", \"circles\" and "
                         "\"version\" (as QGroundControl saves it)")
    if fence.get("version") != 2:
        return None  # QGroundControl ignores version 1 fences too
    raw_polygons = fence.get("polygons", [])
    if not isinstance(raw_polygons, list):
        raise InputError("geoFence.polygons must be a list of polygons")
    polygons = []
    for i, poly in enumerate(raw_polygons):
        key = f"geoFence.polygons[{i}]"
        if not isinstance(poly, dict):
            raise InputError(f"{key} must be an object with \"inclusion\" and \"polygon\"")
        if not poly.get("inclusion", False):
            raise InputError(f"{key}: exclusion geofence polygons are not supported (only "
                             "inclusion)")
        points = poly.get("polygon")
        if not isinstance(points, list) or not all(
                isinstance(p, list) and len(p) >= 2 and _is_number(p[0]) and _is_number(p[1])
                for p in points):
            raise InputError(f"{key}.polygon must be a list of [lat, lon] pairs in degrees")
        polygons.append(tuple((float(p[0]), float(p[1])) for p in points))
    circles = fence.get("circles", [])
    if not isinstance(circles, list):
        raise InputError("geoFence.circles must be a list")
    if circles:
        raise InputError("geoFence.circles: geofence circles are not supported (only inclusion "
                         "polygons)")
    if not polygons:
        return None
    band = fence.get(BAND_KEY)
    if band is not None and not (isinstance(band, list) and len(band) == 2
                                 and all(_is_number(v) for v in band)):
        raise InputError(f"geoFence.{BAND_KEY} must be [min, max] metres above home")
    lo, hi = (float(band[0]), float(band[1])) if band is not None else (None, None)
    try:
        return Geofence(tuple(polygons), lo, hi)
    except InputError as exc:
        raise InputError(f"geoFence: {exc}") from None


def write_plan(path: str | Path, mission: Mission) -> None:
    write_text_atomic(path, json.dumps(to_plan_dict(mission), indent=4) + "\n")


def read_plan(path: str | Path) -> Mission:
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path} is not a readable QGroundControl plan "
                         f"({exc.__class__.__name__}); re-export it from QGroundControl") from None
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise InputError(f"{path} is not a QGroundControl plan (fileType must be \"Plan\")")
    try:
        mission = doc["mission"]
        hlat, hlon, halt = (float(v) for v in mission["plannedHomePosition"][:3])
        home = Home(hlat, hlon, halt)
        raw_items = mission["items"]
        items = [_read_item(raw, home) for raw in raw_items]
        fence = _read_fence(doc)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise InputError(f"{path} is a malformed plan ({exc.__class__.__name__}: {exc})") from None
    return Mission(home, tuple(items), path.stem, fence)


def _read_item(raw: dict, home: Home) -> MissionItem:
    if raw.get("type") != "SimpleItem":
        raise InputError(f"item type {raw.get('type')!r} is not supported (only SimpleItem)")
    kind = ItemKind.from_command(int(raw["command"]))
    if kind is ItemKind.RTL:
        return MissionItem(kind, home.lat, home.lon, 0.0)
    params = [math.nan if v is None else float(v) for v in raw["params"]]
    if len(params) != 7:
        raise InputError("an item needs 7 params")
    frame = int(raw["frame"])
    lat, lon, alt = params[4], params[5], params[6]
    if frame in ABSOLUTE_FRAMES:
        alt -= home.alt_amsl
    elif frame not in RELATIVE_FRAMES:
        raise InputError(f"item frame {frame} is not supported (0, 3, 5, 6)")
    hold = params[0] if kind in (ItemKind.WAYPOINT, ItemKind.HOLD) else 0.0
    accept = params[1] if kind is ItemKind.WAYPOINT else 0.0
    return MissionItem(kind, lat, lon, alt, hold_s=hold, acceptance_radius=accept)
