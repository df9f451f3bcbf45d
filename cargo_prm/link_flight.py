"""Flying on the ground station's side (a mixin of :class:`cargo_prm.link.Link`): modes, arming
with back-off on the vehicle's clock, take-off within ArduPilot's auto-disarm time, the start
of the mission and following it to completion.
"""

from __future__ import annotations

import time

from cargo_prm.errors import LinkError

COPTER_MODES = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9}


class FlightControl:
    """Needs the link's ``mav``, ``mavutil``, ``config``, ``recv``, ``command``,
    ``vehicle_time``, ``wait_vehicle``, ``last_text``, ``armed``, ``last_position``,
    ``swing``/``swing_max``, ``texts``, ``uploaded_count`` and ``ardupilot``."""

    def set_mode(self, custom_mode: int, window: float = 0.0) -> None:
        """DO_SET_MODE (custom mode number); refusals retried with back-off for ``window``
        vehicle seconds (a mode may need the position estimate first)."""
        m = self.mavutil.mavlink
        end = self.vehicle_time() + window
        backoff = self.config.backoff_min
        while True:
            result = self.command(m.MAV_CMD_DO_SET_MODE, m.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                  custom_mode)
            if result == m.MAV_RESULT_ACCEPTED:
                return
            if self.vehicle_time() + backoff > end:
                said = self.last_text()
                raise LinkError(f"the vehicle refused mode {custom_mode} (MAV_RESULT {result}"
                                + (f", {said!r})" if said else ")"))
            self.wait_vehicle(backoff)
            backoff = min(2 * backoff, self.config.backoff_max)

    def arm(self, window: float | None = None) -> int:
        """Arm, retrying refusals (pre-arm checks) with back-off within ``window`` vehicle
        seconds (default ``arm_window``). Returns the number of refusals."""
        m = self.mavutil.mavlink
        window = self.config.arm_window if window is None else window
        end = self.vehicle_time() + window
        backoff, refusals = self.config.backoff_min, 0
        while True:
            result = self.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            if result == m.MAV_RESULT_ACCEPTED:
                self.armed = True
                return refusals
            refusals += 1
            if self.vehicle_time() + backoff > end:
                said = self.last_text(("PreArm", "Arm"))
                raise LinkError(f"the vehicle refused to arm {refusals} times in {window:g} s "
                                f"of its clock (MAV_RESULT {result}"
                                + (f", last: {said!r})" if said else ")"))
            self.wait_vehicle(backoff)
            backoff = min(2 * backoff, self.config.backoff_max)

    def takeoff(self, altitude: float) -> None:
        """MAV_CMD_NAV_TAKEOFF to ``altitude`` metres above home (GUIDED, armed)."""
        m = self.mavutil.mavlink
        result = self.command(m.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, float("nan"), 0, 0, altitude)
        if result != m.MAV_RESULT_ACCEPTED and not self._climbing_anyway():
            said = self.last_text()
            raise LinkError(f"the vehicle refused to take off (MAV_RESULT {result}"
                            + (f", {said!r})" if said else ")"))

    def _climbing_anyway(self, window: float = 3.0, climb: float = 0.3) -> bool:
        """After a refused take-off: does the vehicle take off all the same within ``window``
        vehicle seconds (landed state TAKEOFF or IN_AIR, or ``climb`` metres up)? On a lossy
        link the first MAV_CMD_NAV_TAKEOFF may be carried out with its ACK lost; ArduCopter
        then refuses the retry (it is no longer on the ground) with MAV_RESULT_FAILED."""
        m = self.mavutil.mavlink
        first = self.last_position
        base = first["alt_rel"] if first is not None else 0.0
        end = self.vehicle_time() + window
        while self.vehicle_time() < end and self.armed:
            if self.landed_state in (m.MAV_LANDED_STATE_TAKEOFF, m.MAV_LANDED_STATE_IN_AIR):
                return True
            pos = self.last_position
            if pos is not None and pos["alt_rel"] - base >= climb:
                return True
            self.recv(("GLOBAL_POSITION_INT", "HEARTBEAT", "EXTENDED_SYS_STATE"), 0.2)
        return False

    def wait_airborne(self, climb: float = 1.0, window: float | None = None) -> bool:
        """Until the vehicle is ``climb`` metres above home (True) or has disarmed / the
        ``window`` (vehicle seconds, default ``takeoff_window``) is over (False)."""
        end = self.vehicle_time() + (self.config.takeoff_window if window is None else window)
        while self.vehicle_time() < end:
            pos = self.last_position
            if pos is not None and pos["alt_rel"] >= climb:
                return True
            if not self.armed:
                return False
            self.recv(("GLOBAL_POSITION_INT", "HEARTBEAT"), 0.2)
        return False

    def arm_and_takeoff(self, altitude: float, attempts: int = 3) -> int:
        """GUIDED, arm (with back-off), take off at once and see the vehicle climb before its
        auto-disarm; a vehicle that disarmed on the ground is armed again (``attempts``).
        Returns the number of arming refusals."""
        refusals = 0
        for attempt in range(attempts):
            if self.ardupilot:
                self.set_mode(COPTER_MODES["GUIDED"], window=self.config.arm_window)
            refusals += self.arm()
            try:
                self.takeoff(altitude)
            except LinkError:
                self.recv("HEARTBEAT", 1.0)
                if self.armed or attempt == attempts - 1:
                    raise
                continue  # it disarmed itself before the take-off arrived: again
            if self.wait_airborne(min(1.0, altitude / 2)):
                return refusals
        raise LinkError(f"the vehicle did not leave the ground after {attempts} take-offs"
                        + (f" ({self.last_text()!r})" if self.last_text() else ""))

    def start_mission(self) -> None:
        """ArduPilot: mode AUTO. Others (PX4 and PX4-like): DO_SET_MODE with main mode AUTO (4),
        sub mode MISSION (4), falling back to MAV_CMD_MISSION_START."""
        m = self.mavutil.mavlink
        if self.ardupilot:
            self.set_mode(COPTER_MODES["AUTO"])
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

        Complete: MISSION_ITEM_REACHED for ``last_seq``, MISSION_CURRENT in
        MISSION_STATE_COMPLETE, or the vehicle on the ground (EXTENDED_SYS_STATE) or disarmed
        after the last item started. A vehicle that never sends EXTENDED_SYS_STATE is taken as
        done when complete (``landed`` is then None). ``timeout`` is in wall seconds. Returns a
        summary; ``on_update(state, row)`` is called for every position report. ``last_seq``
        defaults to the last item of the mission uploaded on this link."""
        m = self.mavutil.mavlink
        if last_seq is None and self.uploaded_count:
            last_seq = self.uploaded_count - 1
        deadline = time.monotonic() + timeout
        state = {"reached": [], "swing_max": 0.0, "landed": False, "complete": False,
                 "log": [], "texts": [], "completion": None}
        seen_texts = len(self.texts)
        while time.monotonic() < deadline:
            msg = self.recv(["GLOBAL_POSITION_INT", "MISSION_ITEM_REACHED", "MISSION_CURRENT",
                             "EXTENDED_SYS_STATE", "STATUSTEXT", "HEARTBEAT"], 1.0)
            state["swing"], state["swing_max"] = self.swing, self.swing_max
            if self._telemetry_wall:
                self.keep_streams()  # telemetry that stopped (a lossy link) is asked again
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "GLOBAL_POSITION_INT":
                row = dict(self.last_position)
                state["log"].append(row)
                if row["alt_rel"] > 1.0:
                    state["airborne"] = True
                if on_update:
                    on_update(state, row)
            elif kind == "MISSION_ITEM_REACHED":
                if msg.seq not in state["reached"]:
                    state["reached"].append(msg.seq)
                if last_seq is not None and msg.seq >= last_seq:
                    state["complete"], state["completion"] = True, "last item reached"
            elif kind == "MISSION_CURRENT":
                state["current"] = msg.seq
                if last_seq is not None and msg.seq >= last_seq:
                    state["last_started"] = True
                if getattr(msg, "mission_state", 0) == m.MISSION_STATE_COMPLETE:
                    state["complete"] = True
                    state["completion"] = state["completion"] or "the vehicle says complete"
            elif kind == "EXTENDED_SYS_STATE":
                state["landed"] = msg.landed_state == m.MAV_LANDED_STATE_ON_GROUND
                state["landed_known"] = True
                if not state["landed"]:
                    state["airborne"] = True
            elif kind == "STATUSTEXT":
                state["texts"] = list(self.texts)[seen_texts:]
                if "Failsafe" in msg.text:
                    state["failsafe"] = msg.text
                if "Crash" in msg.text:
                    raise LinkError(f"the vehicle reports: {msg.text}")
            down = state.get("airborne") and (state["landed"] or not self.armed)
            if down and state.get("failsafe") and not state["complete"]:
                raise LinkError(f"the vehicle abandoned the mission ({state['failsafe']}) and "
                                "has landed; check the link to the ground station")
            if down and state.get("last_started") and not state["complete"]:
                state["complete"] = True
                state["completion"] = ("landed after the last item started"
                                       if state["landed"] else
                                       "disarmed after the last item started")
            if state["complete"] and state.get("airborne") and not self.armed:
                state["landed"] = True  # a multicopter disarms only on the ground
            if state["complete"] and (state["landed"] or not state.get("landed_known")):
                if not state.get("landed_known"):
                    state["landed"] = None
                return state
        said = f" (last message from the vehicle: {self.texts[-1]})" if self.texts else ""
        raise LinkError(f"the mission did not finish within {timeout:g} s{said}")

