"""The MAVLink wire form of a mission: Mission model <-> mission items (MISSION_ITEM_INT field
dicts: lat/lon in degrees * 1e7, altitude in metres), used by the ground-station client
(:mod:`cargo_prm.link`, :mod:`cargo_prm.flight`) and by the simulated autopilot alike."""

from __future__ import annotations

from cargo_prm.missions.model import Home, ItemKind, Mission, MissionItem

FRAME_GLOBAL, FRAME_RELATIVE = 0, 3


def mission_to_items(mission: Mission, home_item: bool = True) -> list[dict]:
    """Items in upload order; with ``home_item`` (ArduPilot) seq 0 is the home position."""
    items = []
    if home_item:
        h = mission.home
        items.append({"frame": FRAME_GLOBAL, "command": 16, "params": (0.0, 0.0, 0.0, 0.0),
                      "x": int(round(h.lat * 1e7)), "y": int(round(h.lon * 1e7)),
                      "z": float(h.alt_amsl)})
    for it in mission.items:
        if it.kind is ItemKind.RTL:
            params, x, y, z = (0.0, 0.0, 0.0, 0.0), 0, 0, 0.0
        else:
            if it.kind is ItemKind.WAYPOINT:
                params = (it.hold_s, it.acceptance_radius, 0.0, 0.0)
            elif it.kind is ItemKind.HOLD:
                params = (it.hold_s, 0.0, 0.0, 0.0)
            else:
                params = (0.0, 0.0, 0.0, 0.0)
            x, y, z = int(round(it.lat * 1e7)), int(round(it.lon * 1e7)), float(it.alt)
        items.append({"frame": FRAME_RELATIVE, "command": it.kind.command, "params": params,
                      "x": x, "y": y, "z": z})
    for seq, item in enumerate(items):
        item["seq"] = seq
    return items


def items_to_mission(items: list[dict], home: Home, home_item: bool = True) -> Mission:
    body = items[1:] if home_item else items
    out = []
    for it in body:
        kind = ItemKind.from_command(it["command"])
        lat, lon = it["x"] / 1e7, it["y"] / 1e7
        alt = it["z"] - home.alt_amsl if it["frame"] in (0, 5) else it["z"]
        if kind is ItemKind.RTL:
            lat, lon, alt = home.lat, home.lon, 0.0
        p = it["params"]
        out.append(MissionItem(kind, lat, lon, alt,
                               hold_s=p[0] if kind in (ItemKind.WAYPOINT, ItemKind.HOLD) else 0.0,
                               acceptance_radius=p[1] if kind is ItemKind.WAYPOINT else 0.0))
    return Mission(home, tuple(out))
