"""The MAVLink wire form of a geofence (MAV_MISSION_TYPE_FENCE items) and its upload.

A :class:`~cargo_prm.missions.Geofence` polygon becomes one MISSION_ITEM_INT per vertex with
command MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION (5001), param1 the polygon's vertex count,
x/y the vertex in degrees * 1e7, frame MAV_FRAME_GLOBAL (0), as ArduPilot and PX4 read fence
lists. The mission protocol has no altitude-band item: the band is vehicle configuration
(ArduPilot FENCE_ALT_MIN/FENCE_ALT_MAX, PX4 GF_MAX_VER_DIST) and is not uploaded here.
"""

from __future__ import annotations

from cargo_prm.missions.model import Geofence

MAV_MISSION_TYPE_FENCE = 1
MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION = 5001
MAV_PROTOCOL_CAPABILITY_MISSION_FENCE = 16384  # bit 14 of AUTOPILOT_VERSION.capabilities
MAV_MISSION_UNSUPPORTED = 3
AUTOPILOT_VERSION_ID = 148
FRAME_GLOBAL = 0


def fence_to_items(fence: Geofence) -> list[dict]:
    """MISSION_ITEM_INT field dicts (seq in order) of the fence's inclusion polygons."""
    items = []
    for poly in fence.polygons:
        for lat, lon in poly:
            items.append({"frame": FRAME_GLOBAL,
                          "command": MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                          "params": (float(len(poly)), 0.0, 0.0, 0.0),
                          "x": int(round(lat * 1e7)), "y": int(round(lon * 1e7)), "z": 0.0})
    for seq, item in enumerate(items):
        item["seq"] = seq
    return items


def items_to_fence(items: list[dict]) -> Geofence:
    """Inclusion polygons back from fence items (other fence commands are refused)."""
    from cargo_prm.errors import InputError

    polygons, i = [], 0
    while i < len(items):
        it = items[i]
        if it["command"] != MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION:
            raise InputError(f"fence item {i}: command {it['command']} is not an inclusion "
                             "polygon vertex (5001)")
        count = int(it["params"][0])
        if count < 3 or i + count > len(items):
            raise InputError(f"fence item {i}: a polygon of {count} vertices does not fit")
        polygons.append(tuple((v["x"] / 1e7, v["y"] / 1e7) for v in items[i:i + count]))
        i += count
    return Geofence(tuple(polygons))


def fence_supported(link, timeout: float = 1.0) -> bool | None:
    """Whether the vehicle declares fence lists (AUTOPILOT_VERSION's
    MAV_PROTOCOL_CAPABILITY_MISSION_FENCE), or None when it does not say."""
    m = link.mavutil.mavlink
    try:
        result = link.command(m.MAV_CMD_REQUEST_MESSAGE, AUTOPILOT_VERSION_ID, retries=1)
    except Exception:  # no acknowledgement: the vehicle does not say
        return None
    if result != m.MAV_RESULT_ACCEPTED:
        return None
    msg = link.recv("AUTOPILOT_VERSION", timeout)
    if msg is None:
        return None
    return bool(msg.capabilities & MAV_PROTOCOL_CAPABILITY_MISSION_FENCE)


def upload_fence(link, fence: Geofence, verify: bool = True) -> bool:
    """Upload ``fence`` as the vehicle's fence list (MAV_MISSION_TYPE_FENCE), verified by
    download. Returns False, uploading nothing, when the vehicle declares no fence support or
    answers MAV_MISSION_UNSUPPORTED; other refusals raise the link's error."""
    from cargo_prm.errors import CargoPrmError  # the link's errors derive from it

    if fence_supported(link) is False:
        return False
    try:
        link.upload_mission(fence_to_items(fence), mission_type=MAV_MISSION_TYPE_FENCE,
                            verify=verify)
    except CargoPrmError as exc:
        if f"MAV_MISSION_RESULT {MAV_MISSION_UNSUPPORTED})" in str(exc):
            return False
        raise
    return True
