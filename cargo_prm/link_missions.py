"""The mission protocol on the ground station's side (a mixin of :class:`cargo_prm.link.Link`):
upload with the vehicle's item requests answered, verification by download, download.

A vehicle not ready for missions yet (ArduPilot at boot answers MISSION_COUNT with
MAV_MISSION_NO_SPACE, "Only 0 items are supported") or refusing one for now
(MAV_MISSION_DENIED) is asked again with back-off on its clock; MAV_MISSION_INVALID_SEQUENCE
acknowledgements (late or repeated items on a lossy link) do not end an upload; an upload the
vehicle gave up (MAV_MISSION_ERROR, OPERATION_CANCELLED, silence) is sent again. Verification
follows the autopilot's storage (:func:`cargo_prm.missions.mavlink.items_match`).
"""

from __future__ import annotations

import time

from cargo_prm.errors import InputError, LinkError
from cargo_prm.missions.mavlink import MAX_ITEMS, items_match


class MissionTransfer:
    """Needs the link's ``mav``, ``mavutil``, ``config``, ``recv``, ``vehicle_time``,
    ``wait_vehicle``, ``last_text``, ``answer_timeout``, ``ardupilot`` and target ids."""

    def upload_mission(self, items: list[dict], mission_type: int = 0, verify: bool = True):
        """Upload MISSION_ITEM_INT field dicts (seq in order); then download and compare.

        NO_SPACE and DENIED (a vehicle not ready for missions yet) are retried with back-off
        within ``ready_window`` vehicle seconds; other refusals are final."""
        m = self.mavutil.mavlink
        count = len(items)
        if count > MAX_ITEMS:
            raise InputError(f"the mission has {count} items; MAVLink missions hold at most "
                             f"{MAX_ITEMS}")
        timeout = self.config.timeout + self.config.per_item
        end = self.vehicle_time() + self.config.ready_window
        backoff, silent = self.config.backoff_min, 0
        while True:
            self.mav.mission_count_send(self.target_system, self.target_component, count,
                                        mission_type)
            result = self._serve_items(items, mission_type, timeout)
            if result == m.MAV_MISSION_ACCEPTED:
                break
            if result in (m.MAV_MISSION_NO_SPACE, m.MAV_MISSION_DENIED):
                if self.vehicle_time() + backoff > end:
                    said = self.last_text()
                    raise LinkError(f"the vehicle refused the mission of {count} items for "
                                    f"{self.config.ready_window:g} s of its clock "
                                    f"(MAV_MISSION_RESULT {result}"
                                    + (f", {said!r})" if said else ")"))
                self.wait_vehicle(backoff)
                backoff = min(2 * backoff, self.config.backoff_max)
                continue
            if result in (None, m.MAV_MISSION_OPERATION_CANCELLED, m.MAV_MISSION_ERROR):
                silent += 1  # a transfer lost on the way (the vehicle timed out): again
                if silent > self.config.retries:
                    raise LinkError("mission upload did not complete")
                continue
            raise LinkError(f"the vehicle refused the mission (MAV_MISSION_RESULT {result})")
        if mission_type == 0:
            self.uploaded_count = count
        if verify:
            back = self.download_mission(mission_type)
            home_item = self.ardupilot and mission_type == 0
            problem = items_match(items, back, home_item=home_item)
            if problem:
                raise LinkError(f"the mission read back from the vehicle differs from the "
                                f"upload: {problem}")

    def upload_fence(self, fence) -> bool:
        """Upload a Geofence as the fence list where the vehicle supports fences (False where
        it does not); see :mod:`cargo_prm.missions.fence_items`."""
        from cargo_prm.missions.fence_items import upload_fence

        return upload_fence(self, fence)

    def _serve_items(self, items, mission_type, timeout):
        """Answer item requests until the vehicle's MISSION_ACK. When the vehicle falls silent
        after the last item (its ACK lost), send that item again, up to ``retries`` times;
        returns None if it stays silent."""
        last_sent, silent = None, 0
        while True:
            msg = self.recv(["MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"], timeout)
            if msg is None:
                if last_sent != len(items) - 1 or silent >= self.config.retries:
                    return None
                silent += 1
                self._send_item(items, last_sent, mission_type)
                continue
            if getattr(msg, "mission_type", 0) != mission_type:
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == self.mavutil.mavlink.MAV_MISSION_INVALID_SEQUENCE:
                    continue  # a late or repeated item (lossy link); the transfer goes on
                return msg.type
            if not 0 <= msg.seq < len(items):
                continue
            self._send_item(items, msg.seq, mission_type)
            last_sent = msg.seq

    def _send_item(self, items, seq, mission_type) -> None:
        it = items[seq]
        self.mav.mission_item_int_send(
            self.target_system, self.target_component, seq, it["frame"], it["command"],
            it.get("current", 0), it.get("autocontinue", 1), *it["params"], it["x"], it["y"],
            it["z"], mission_type)

    def download_mission(self, mission_type: int = 0) -> list[dict]:
        m = self.mavutil.mavlink
        count = None
        for _ in range(self.config.retries + 1):
            self.mav.mission_request_list_send(self.target_system, self.target_component,
                                               mission_type)
            msg = self.recv("MISSION_COUNT", self.answer_timeout)
            if msg is not None:
                count = msg.count
                break
        if count is None:
            raise LinkError("the vehicle did not answer MISSION_REQUEST_LIST")
        items: list[dict] = []
        timeout = self.answer_timeout + self.config.per_item
        while len(items) < count:
            for _ in range(self.config.retries + 1):
                self.mav.mission_request_int_send(self.target_system, self.target_component,
                                                  len(items), mission_type)
                msg = self._item_answer(len(items), mission_type, timeout)
                if msg is not None:
                    items.append({"seq": msg.seq, "frame": msg.frame, "command": msg.command,
                                  "params": (msg.param1, msg.param2, msg.param3, msg.param4),
                                  "x": msg.x, "y": msg.y, "z": msg.z})
                    break
            else:
                raise LinkError(f"mission download stalled at item {len(items)} of {count}")
        self.mav.mission_ack_send(self.target_system, self.target_component,
                                  m.MAV_MISSION_ACCEPTED, mission_type)
        return items

    def _item_answer(self, seq: int, mission_type: int, timeout: float):
        """The MISSION_ITEM_INT for ``seq`` within ``timeout``; late duplicates of earlier
        items (a lossy link) are skipped without giving up the wait."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            msg = self.recv("MISSION_ITEM_INT", deadline - time.monotonic())
            if msg is not None and msg.seq == seq and \
                    getattr(msg, "mission_type", 0) == mission_type:
                return msg
        return None

