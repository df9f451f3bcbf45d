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


MAX_ITEMS = 65_535  # MISSION_COUNT.count is a uint16
ALT_STEP = 0.01  # m: ArduPilot stores altitudes as whole centimetres (truncated)
HOLD_STEP = 1.0  # s: ArduPilot stores a waypoint's hold / a loiter's time as whole seconds
HOLD_COMMANDS = {16, 19}  # NAV_WAYPOINT, NAV_LOITER_TIME: param1 is a time
EQUIVALENT_FRAMES = {5: 0, 6: 3, 11: 10}  # the deprecated _INT frames mean the same
# Commands without a position: frame and coordinates unused (ArduPilot reads an RTL back in
# frame 0): NAV_RETURN_TO_LAUNCH, NAV_DELAY, CONDITION_DELAY/CHANGE_ALT/DISTANCE/YAW, DO_JUMP,
# DO_CHANGE_SPEED, DO_SET_RELAY, DO_REPEAT_RELAY, DO_SET_SERVO, DO_REPEAT_SERVO
POSITIONLESS = {20, 93, 112, 113, 114, 115, 177, 178, 181, 182, 183, 184}


def items_match(sent: list[dict], back: list[dict], home_item: bool = False) -> str | None:
    """Compare a mission read back from a vehicle with the upload, as a ground station must.

    Item 0 is skipped where it is the home position (``home_item``: ArduPilot never stores an
    uploaded item 0; it reports its own home there, which moves when it arms). Per item: the
    command and frame exactly (_INT frame twins equal), latitude and longitude exactly (both
    are integers of 1e-7 degrees on the wire), the altitude to the vehicle's storage precision
    (whole centimetres, truncated: within ``ALT_STEP``), a waypoint's hold or a loiter's time
    to whole seconds (``HOLD_STEP``); frame and position not for commands that have none
    (``POSITIONLESS``, e.g. RETURN_TO_LAUNCH). Other params are not compared: autopilots
    normalise the ones they do not use (ArduPilot reads a LAND's param4 back as 1, drops a
    Copter waypoint's acceptance radius). Returns None when they match, else what differs."""
    if len(back) != len(sent):
        return f"{len(back)} items read back, {len(sent)} sent"
    for a, b in list(zip(sent, back, strict=True))[1 if home_item else 0:]:
        seq = a.get("seq", sent.index(a))
        if a["command"] != b["command"]:
            return f"item {seq}: command {b['command']}, sent {a['command']}"
        if a["command"] in POSITIONLESS:
            continue
        if EQUIVALENT_FRAMES.get(a["frame"], a["frame"]) != \
                EQUIVALENT_FRAMES.get(b["frame"], b["frame"]):
            return f"item {seq}: frame {b['frame']}, sent {a['frame']}"
        if a["x"] != b["x"] or a["y"] != b["y"]:
            return f"item {seq}: position {b['x']},{b['y']}, sent {a['x']},{a['y']}"
        if abs(a["z"] - b["z"]) >= ALT_STEP + 1e-4:
            return f"item {seq}: altitude {b['z']:.3f} m, sent {a['z']:.3f} m"
        if a["command"] in HOLD_COMMANDS:
            pa, pb = a["params"][0], b["params"][0]
            if not (pa != pa and pb != pb) and abs(pa - pb) >= HOLD_STEP:
                return f"item {seq}: hold {pb:g} s, sent {pa:g} s"
    return None
