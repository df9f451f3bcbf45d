"""The vehicle side of the MAVLink mission protocol, for mission, fence and rally lists.

Upload: MISSION_COUNT -> (MISSION_REQUEST_INT seq -> MISSION_ITEM_INT seq)* -> MISSION_ACK.
A request that gets no item within the time-out is repeated up to ``retries`` times, then
the upload is cancelled (MAV_MISSION_OPERATION_CANCELLED) and the previous list is kept. An
item that is malformed or out of range ends the upload with the matching MAV_MISSION_* error,
again keeping the previous list. A legacy MISSION_ITEM (float coordinates) is accepted in place
of MISSION_ITEM_INT. Download: MISSION_REQUEST_LIST -> MISSION_COUNT, then each
MISSION_REQUEST_INT / MISSION_REQUEST is answered with MISSION_ITEM_INT. MISSION_CLEAR_ALL
empties a list. Frames 0/3/10 and their deprecated _INT twins 5/6/11 are accepted with the same
meaning. As ArduPilot does, item 0 of the mission list is the home position: an uploaded item 0
is kept in its place but never read back (``home_item()`` answers for it), and mission items are
stored at ArduPilot's precision (:func:`ardupilot_storage`).

The time-out starts at ``item_timeout`` (1.5 s, the MAVLink guide's default for an unknown
link) and then adapts to the link: five times the smoothed round trip of the answered requests,
at least ``min_timeout``, so that a lossy but fast link (loopback) is not slowed to the
worst case. Times are wall-clock seconds: the link is real even when the simulation runs fast.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import ardupilotmega as mav

FRAMES = {0: 0, 3: 3, 10: 10, 5: 0, 6: 3, 11: 10, 2: 2}  # _INT twins map to their base frame
SUPPORTED_COMMANDS = {16, 17, 19, 20, 21, 22, 178, 5000, 5001, 5002, 5003, 5004, 5100, 5101}


@dataclass
class Item:
    """A stored mission item (MISSION_ITEM_INT fields; lat/lon in degrees * 1e7)."""

    seq: int
    frame: int
    command: int
    current: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float
    mission_type: int = 0


@dataclass
class Upload:
    count: int
    mission_type: int
    items: list = field(default_factory=list)
    next_seq: int = 0
    last_request: float = 0.0
    tries: int = 0
    sysid: int = 255
    compid: int = 190


class MissionStore:
    """Holds the lists and runs transfers; ``send(msg)`` puts a message on the wire."""

    def __init__(self, send, item_timeout: float = 1.5, retries: int = 10,
                 min_timeout: float = 0.02, home_item=None) -> None:
        self.send = send
        self.home_item = home_item  # () -> Item reported as mission item 0 (None: as stored)
        self.item_timeout, self.retries, self.min_timeout = item_timeout, retries, min_timeout
        self.rtt: float | None = None
        self.completed: tuple[int, int] | None = None  # (mission_type, count) of the last upload
        self.lists: dict[int, list[Item]] = {0: [], 1: [], 2: []}
        self.upload: Upload | None = None
        self.changed = False  # set when a mission list was replaced

    # ----------------------------------------------------------------- upload
    def on_count(self, msg, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in self.lists:
            self._ack(msg, mav.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if msg.count == 0:
            self.lists[mtype] = []
            self.changed = mtype == 0
            self._ack(msg, mav.MAV_MISSION_ACCEPTED, mtype)
            return
        if msg.count > 1000:
            self._ack(msg, mav.MAV_MISSION_NO_SPACE, mtype)
            return
        self.completed = None
        self.upload = Upload(msg.count, mtype, sysid=msg.get_srcSystem(),
                             compid=msg.get_srcComponent())
        self._request(now)

    @property
    def timeout(self) -> float:
        if self.rtt is None:
            return self.item_timeout
        return min(self.item_timeout, max(self.min_timeout, 5.0 * self.rtt))

    def _request(self, now: float) -> None:
        up = self.upload
        up.last_request = now
        self.send(mav.MAVLink_mission_request_int_message(up.sysid, up.compid, up.next_seq,
                                                          up.mission_type))

    def on_item(self, msg, now: float) -> None:
        up = self.upload
        if up is None:
            # the last item again: our ACK was lost, say it again
            if self.completed == (getattr(msg, "mission_type", 0), msg.seq + 1):
                self._ack(msg, mav.MAV_MISSION_ACCEPTED, self.completed[0])
            return
        mtype = getattr(msg, "mission_type", 0)
        if mtype != up.mission_type or msg.seq != up.next_seq:
            # as ArduPilot: say so (the transfer goes on), and ask again for what we need
            self._ack_to(up, mav.MAV_MISSION_INVALID_SEQUENCE)
            if msg.seq < up.next_seq:
                self._request(now)
            return
        if up.tries == 0:  # an answer to a first request: a clean round-trip sample
            sample = max(now - up.last_request, 0.0)
            self.rtt = sample if self.rtt is None else 0.8 * self.rtt + 0.2 * sample
        item, error = _to_item(msg, mtype)
        if error is not None:
            self.upload = None
            self._ack_to(up, error)
            return
        up.items.append(item)
        up.next_seq += 1
        up.tries = 0
        if up.next_seq < up.count:
            self._request(now)
            return
        self.lists[mtype] = up.items
        self.changed = mtype == 0
        self.upload = None
        self.completed = (mtype, up.count)
        self._ack_to(up, mav.MAV_MISSION_ACCEPTED)

    def poll(self, now: float) -> None:
        """Re-request on time-out; cancel after ``retries`` repeats (old list kept)."""
        up = self.upload
        if up is None or now - up.last_request < self.timeout:
            return
        if up.tries >= self.retries:
            self.upload = None
            self._ack_to(up, mav.MAV_MISSION_OPERATION_CANCELLED)
            return
        up.tries += 1
        self._request(now)

    def on_ack(self, msg) -> None:
        if self.upload is not None and msg.type != mav.MAV_MISSION_ACCEPTED:
            self.upload = None  # the ground station cancelled its upload

    # ----------------------------------------------------------------- download / clear
    def on_request_list(self, msg) -> None:
        mtype = getattr(msg, "mission_type", 0)
        items = self.lists.get(mtype)
        if items is None:
            self._ack(msg, mav.MAV_MISSION_UNSUPPORTED, mtype)
            return
        self.send(mav.MAVLink_mission_count_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                    len(items), mtype))

    def on_request(self, msg) -> None:
        mtype = getattr(msg, "mission_type", 0)
        items = self.lists.get(mtype, [])
        if not 0 <= msg.seq < len(items):
            self._ack(msg, mav.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        it = items[msg.seq]
        if mtype == 0 and msg.seq == 0 and self.home_item is not None:
            it = self.home_item()
        self.send(mav.MAVLink_mission_item_int_message(
            msg.get_srcSystem(), msg.get_srcComponent(), it.seq, it.frame, it.command,
            it.current, it.autocontinue, *it.params, it.x, it.y, it.z, mtype))

    def on_clear(self, msg) -> None:
        mtype = getattr(msg, "mission_type", 0)
        if mtype == mav.MAV_MISSION_TYPE_ALL:
            for key in self.lists:
                self.lists[key] = []
        elif mtype in self.lists:
            self.lists[mtype] = []
        self.changed = mtype in (0, mav.MAV_MISSION_TYPE_ALL)
        self._ack(msg, mav.MAV_MISSION_ACCEPTED, mtype)

    # ----------------------------------------------------------------- helpers
    def _ack(self, msg, result: int, mtype: int) -> None:
        self.send(mav.MAVLink_mission_ack_message(msg.get_srcSystem(), msg.get_srcComponent(),
                                                  result, mtype))

    def _ack_to(self, up: Upload, result: int) -> None:
        self.send(mav.MAVLink_mission_ack_message(up.sysid, up.compid, result, up.mission_type))


def _to_item(msg, mtype: int) -> tuple[Item | None, int | None]:
    """Validate a MISSION_ITEM(_INT); returns the item or a MAV_MISSION_* error."""
    if msg.frame not in FRAMES:
        return None, mav.MAV_MISSION_UNSUPPORTED_FRAME
    if mtype == 0 and msg.command not in SUPPORTED_COMMANDS:
        return None, mav.MAV_MISSION_UNSUPPORTED
    if msg.get_type() == "MISSION_ITEM":  # legacy: float degrees
        x, y = int(round(msg.x * 1e7)), int(round(msg.y * 1e7))
    else:
        x, y = int(msg.x), int(msg.y)
    params = (msg.param1, msg.param2, msg.param3, msg.param4)
    if any(p != p and i < 3 for i, p in enumerate(params)):  # NaN only allowed for yaw
        return None, mav.MAV_MISSION_INVALID_PARAM1 + [p != p for p in params].index(True)
    positional = FRAMES[msg.frame] != 2
    if positional and not -900_000_000 <= x <= 900_000_000:
        return None, mav.MAV_MISSION_INVALID_PARAM5_X
    if positional and not -1_800_000_000 <= y <= 1_800_000_000:
        return None, mav.MAV_MISSION_INVALID_PARAM6_Y
    if not (msg.z == msg.z) or abs(msg.z) > 10_000:
        return None, mav.MAV_MISSION_INVALID_PARAM7
    item = Item(msg.seq, FRAMES[msg.frame], msg.command, msg.current, msg.autocontinue, params,
                x, y, float(msg.z), mtype)
    return (ardupilot_storage(item) if mtype == 0 else item), None


def ardupilot_storage(item: Item) -> Item:
    """A mission item as ArduPilot Copter stores it: the altitude in whole centimetres
    (truncated), a waypoint's hold and a loiter's time in whole seconds, a waypoint's params
    2-4 dropped (Copter uses WPNAV_RADIUS, not a per-item acceptance radius), a
    RETURN_TO_LAUNCH in frame 0 without coordinates."""
    p = list(item.params)
    if item.command in (16, 19):
        p[0] = float(math.trunc(p[0])) if p[0] == p[0] else 0.0
    if item.command == 16:
        p[1:] = [0.0, 0.0, 0.0]
    if item.command == 20:  # RETURN_TO_LAUNCH has no position: read back in frame 0
        return replace(item, frame=0, x=0, y=0, z=0.0, params=(0.0, 0.0, 0.0, 0.0))
    return replace(item, z=math.trunc(item.z * 100) / 100, params=tuple(p))
