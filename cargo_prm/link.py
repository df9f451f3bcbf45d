"""A MAVLink ground-station client (pymavlink): connect by URL, upload (and verify by
downloading back) and download missions, arm, take off, start the mission and monitor it.

Timeouts and retries follow the MAVLink mission protocol guide: 1.5 s default, plus 0.25 s per
item for list operations, 5 retries. Both autopilot flows are handled: ArduPilot requests items
with MISSION_REQUEST or MISSION_REQUEST_INT (both answered with MISSION_ITEM_INT), keeps home
as mission item 0, refuses to arm until its position estimate is ready (retried) and takes off
in GUIDED before AUTO; PX4 starts a mission with DO_SET_MODE (AUTO.MISSION) or MISSION_START.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

os.environ.setdefault("MAVLINK20", "1")

from cargo_prm.errors import CargoPrmError, InputError  # noqa: E402

URL_PREFIXES = ("udp:", "udpin:", "udpout:", "udpbcast:", "tcp:", "tcpin:", "serial:", "/dev/",
                "COM")


class LinkError(CargoPrmError):
    """The vehicle did not answer as the protocol requires (time-out, refusal)."""

    exit_code = 1


@dataclass
class LinkConfig:
    timeout: float = 1.5
    per_item: float = 0.25
    retries: int = 5
    heartbeat_timeout: float = 10.0


def check_url(url: str) -> str:
    if not isinstance(url, str) or not url.startswith(URL_PREFIXES):
        raise InputError(f"link URL {url!r} is not one pymavlink understands; use udp:HOST:PORT, "
                         "udpin:, udpout:, tcp:HOST:PORT or a serial device such as /dev/ttyUSB0")
    return url


class Link:
    """A connection to one vehicle."""

    def __init__(self, url: str, config: LinkConfig | None = None) -> None:
        from pymavlink import mavutil

        self.config = config or LinkConfig()
        self.mavutil = mavutil
        try:
            self.conn = mavutil.mavlink_connection(check_url(url), source_system=255,
                                                   source_component=190)
        except OSError as exc:
            raise LinkError(f"cannot open link {url}: {exc.strerror or exc}") from None
        self.mav = self.conn.mav
        self.target_system = 1
        self.target_component = 1
        self.autopilot = None
        self._last_hb = 0.0

    # ----------------------------------------------------------------- basics
    def wait_heartbeat(self) -> None:
        msg = self.conn.wait_heartbeat(timeout=self.config.heartbeat_timeout)
        if msg is None:
            raise LinkError(f"no heartbeat from the vehicle within "
                            f"{self.config.heartbeat_timeout:g} s; is it running and the URL "
                            "right?")
        self.target_system = msg.get_srcSystem()
        self.target_component = msg.get_srcComponent()
        self.autopilot = msg.autopilot

    def heartbeat(self) -> None:
        """Send our GCS heartbeat (at most once a second)."""
        now = time.monotonic()
        if now - self._last_hb >= 1.0:
            self._last_hb = now
            m = self.mavutil.mavlink
            self.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def recv(self, types, timeout: float):
        """Next message of the given type(s) within ``timeout`` seconds, else None."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            self.heartbeat()
            msg = self.conn.recv_match(type=types, blocking=True,
                                       timeout=min(0.1, max(deadline - time.monotonic(), 0.01)))
            if msg is not None and msg.get_srcSystem() == self.target_system:
                return msg
        return None

    def command(self, command: int, *params: float, retries: int | None = None) -> int:
        """COMMAND_LONG with retries until a COMMAND_ACK; returns the MAV_RESULT."""
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range((retries if retries is not None else self.config.retries) + 1):
            self.mav.command_long_send(self.target_system, self.target_component, command,
                                       attempt, *p)
            ack = self.recv("COMMAND_ACK", self.config.timeout)
            if ack is not None and ack.command == command:
                return ack.result
        raise LinkError(f"command {command} got no acknowledgement")

    # ----------------------------------------------------------------- missions
    def upload_mission(self, items: list[dict], mission_type: int = 0, verify: bool = True):
        """Upload MISSION_ITEM_INT field dicts (seq in order); then download and compare."""
        m = self.mavutil.mavlink
        count = len(items)
        timeout = self.config.timeout + self.config.per_item
        for _ in range(self.config.retries + 1):
            self.mav.mission_count_send(self.target_system, self.target_component, count,
                                        mission_type)
            result = self._serve_items(items, mission_type, timeout)
            if result == m.MAV_MISSION_ACCEPTED:
                break
            if result is not None and result != m.MAV_MISSION_OPERATION_CANCELLED:
                raise LinkError(f"the vehicle refused the mission (MAV_MISSION_RESULT {result})")
        else:
            raise LinkError("mission upload did not complete")
        if verify:
            back = self.download_mission(mission_type)
            if len(back) != count or any(_differs(a, b) for a, b in zip(items, back,
                                                                          strict=True)):
                raise LinkError("the mission read back from the vehicle differs from the upload")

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
            if msg.get_type() == "MISSION_ACK":
                if getattr(msg, "mission_type", 0) == mission_type:
                    return msg.type
                continue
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
            msg = self.recv("MISSION_COUNT", self.config.timeout)
            if msg is not None:
                count = msg.count
                break
        if count is None:
            raise LinkError("the vehicle did not answer MISSION_REQUEST_LIST")
        items: list[dict] = []
        timeout = self.config.timeout + self.config.per_item
        while len(items) < count:
            for _ in range(self.config.retries + 1):
                self.mav.mission_request_int_send(self.target_system, self.target_component,
                                                  len(items), mission_type)
                msg = self.recv("MISSION_ITEM_INT", timeout)
                if msg is not None and msg.seq == len(items):
                    items.append({"seq": msg.seq, "frame": msg.frame, "command": msg.command,
                                  "params": (msg.param1, msg.param2, msg.param3, msg.param4),
                                  "x": msg.x, "y": msg.y, "z": msg.z})
                    break
            else:
                raise LinkError(f"mission download stalled at item {len(items)} of {count}")
        self.mav.mission_ack_send(self.target_system, self.target_component,
                                  m.MAV_MISSION_ACCEPTED, mission_type)
        return items

    # ----------------------------------------------------------------- flight
    def set_mode(self, custom_mode: int) -> None:
        m = self.mavutil.mavlink
        result = self.command(m.MAV_CMD_DO_SET_MODE, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                              custom_mode)
        if result != m.MAV_RESULT_ACCEPTED:
            raise LinkError(f"the vehicle refused mode {custom_mode} (MAV_RESULT {result})")

    def arm(self, wait: float = 30.0) -> None:
        """Arm, retrying while the autopilot's pre-arm checks (position estimate) fail."""
        m = self.mavutil.mavlink
        deadline = time.monotonic() + wait
        while True:
            result = self.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if result == m.MAV_RESULT_ACCEPTED:
                return
            if time.monotonic() > deadline:
                raise LinkError(f"the vehicle refused to arm (MAV_RESULT {result})")
            self.recv("STATUSTEXT", 0.5)

    def takeoff(self, altitude: float) -> None:
        m = self.mavutil.mavlink
        result = self.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, altitude)
        if result != m.MAV_RESULT_ACCEPTED:
            raise LinkError(f"the vehicle refused to take off (MAV_RESULT {result})")

    def start_mission(self) -> None:
        """ArduPilot: mode AUTO. Others (PX4 and PX4-like): DO_SET_MODE with main mode AUTO (4),
        sub mode MISSION (4), falling back to MAV_CMD_MISSION_START."""
        m = self.mavutil.mavlink
        if self.autopilot == m.MAV_AUTOPILOT_ARDUPILOTMEGA:
            self.set_mode(3)  # Copter AUTO
            return
        try:
            result = self.command(m.MAV_CMD_DO_SET_MODE, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 4, 4,
                                  retries=2)
        except LinkError:
            result = None
        if result != m.MAV_RESULT_ACCEPTED:
            result = self.command(m.MAV_CMD_MISSION_START, 0, 0)
        if result != m.MAV_RESULT_ACCEPTED:
            raise LinkError(f"the vehicle refused to start the mission (MAV_RESULT {result})")

    def monitor(self, timeout: float, on_update=None, last_seq: int | None = None) -> dict:
        """Follow the flight until the mission is complete and the vehicle has landed.

        Complete: MISSION_CURRENT reports MISSION_STATE_COMPLETE, or MISSION_ITEM_REACHED has
        come for ``last_seq``. Landed: EXTENDED_SYS_STATE says on the ground; a vehicle that
        never sends EXTENDED_SYS_STATE is taken as done when complete (``landed`` is then None).
        Returns a summary; ``on_update(state, row)`` is called for every position report."""
        m = self.mavutil.mavlink
        deadline = time.monotonic() + timeout
        state = {"reached": [], "swing_max": 0.0, "landed": False, "complete": False,
                 "log": [], "texts": []}
        while time.monotonic() < deadline:
            msg = self.recv(["GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED", "MISSION_CURRENT",
                             "EXTENDED_SYS_STATE", "NAMED_VALUE_FLOAT", "STATUSTEXT"], 1.0)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "GLOBAL_POSITION_INT":
                row = {"time_boot_ms": msg.time_boot_ms, "lat": msg.lat / 1e7,
                       "lon": msg.lon / 1e7, "alt_rel": msg.relative_alt / 1000.0,
                       "swing_deg": state.get("swing", 0.0)}
                state["log"].append(row)
                if on_update:
                    on_update(state, row)
            elif kind == "MISSION_ITEM_REACHED":
                if msg.seq not in state["reached"]:
                    state["reached"].append(msg.seq)
                if last_seq is not None and msg.seq >= last_seq:
                    state["complete"] = True
            elif kind == "MISSION_CURRENT":
                state["current"] = msg.seq
                if getattr(msg, "mission_state", 0) == m.MISSION_STATE_COMPLETE:
                    state["complete"] = True
            elif kind == "EXTENDED_SYS_STATE":
                state["landed"] = msg.landed_state == m.MAV_LANDED_STATE_ON_GROUND
                state["landed_known"] = True
                if not state["landed"]:
                    state["airborne"] = True
                elif state.get("failsafe") and state.get("airborne"):
                    state["down_after_failsafe"] = True
            elif kind == "NAMED_VALUE_FLOAT" and msg.name.rstrip("\x00") == "SWING":
                state["swing"] = msg.value
                state["swing_max"] = max(state["swing_max"], msg.value)
            elif kind == "STATUSTEXT":
                state["texts"].append(msg.text)
                if "Failsafe" in msg.text:
                    state["failsafe"] = msg.text
                if "Crash" in msg.text:
                    raise LinkError(f"the vehicle reports: {msg.text}")
            if state["complete"] and (state["landed"] or not state.get("landed_known")):
                if not state.get("landed_known"):
                    state["landed"] = None
                return state
            if state.get("down_after_failsafe") and not state["complete"]:
                raise LinkError(f"the vehicle abandoned the mission ({state['failsafe']}) and "
                                "has landed; check the link to the ground station")
        said = f" (last message from the vehicle: {state['texts'][-1]})" if state["texts"] else ""
        raise LinkError(f"the mission did not finish within {timeout:g} s{said}")


def _differs(a: dict, b: dict) -> bool:
    return (a["command"] != b["command"] or a["x"] != b["x"] or a["y"] != b["y"]
            or abs(a["z"] - b["z"]) > 1e-3)
