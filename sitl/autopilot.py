"""The MAVLink side of the simulated autopilot: telemetry, commands, modes, missions and the
GCS failsafe, speaking MAVLink 2 like ArduPilot Copter SITL.

Conventions followed (ArduPilot Copter 4.7, as measured on its SITL): HEARTBEAT autopilot
MAV_AUTOPILOT_ARDUPILOTMEGA, type MAV_TYPE_QUADROTOR, base_mode with
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode = Copter mode number.

* Boot: heartbeats at once; the mission store answers MISSION_COUNT with MAV_MISSION_NO_SPACE
  ("Only 0 items are supported") for the first ``mission_ready_s`` simulated seconds; the
  position estimate and home are ready after ``ekf_settle_s`` (before that positions report
  latitude and longitude 0 and item 0 reads back as zeros).
* Missions: item 0 is never stored as uploaded: reading it returns the vehicle's own home.
  Altitudes are stored as whole centimetres (truncated), a waypoint's hold and a loiter's time
  as whole seconds; a Copter waypoint's params 2-4 read back as 0.
* Telemetry: only HEARTBEAT by default (``default_streams`` keeps the old default rates);
  SET_MESSAGE_INTERVAL per message or REQUEST_DATA_STREAM per stream group turn others on.
* Arming (COMPONENT_ARM_DISARM) in STABILIZE, GUIDED or LOITER, mission or not; refused with
  MAV_RESULT_FAILED and a "PreArm:" or "Arm:" STATUSTEXT. Armed on the ground without taking
  off, the vehicle disarms itself after ``disarm_delay_s``. A take-off is commanded in GUIDED
  (MAV_CMD_NAV_TAKEOFF) before switching to AUTO, or MAV_CMD_MISSION_START starts the mission.
* After landing on a mission's LAND item the vehicle disarms and resets its mission to item 1
  (no MISSION_ITEM_REACHED for the LAND; MISSION_CURRENT back at 1).
* SYS_STATUS reports the sensors this vehicle has (no fence, no optical flow ...), their health
  and the pre-arm check bit; PARAM_REQUEST_LIST gets a small real parameter set
  (:mod:`sitl.params`); MAVFTP is refused at once (FTP NAK), so ground stations fall back.
* With a signing key (:mod:`sitl.signing`) it ignores unsigned, wrongly signed and replayed
  messages and counts them; SETUP_SIGNING sets the key.

MAV_CMD_DO_SET_MODE with base_mode CUSTOM_MODE_ENABLED selects Copter modes by number.
Telemetry rates and the delays above are in simulated time; the GCS failsafe measures the
ground station's silence in wall-clock time (the link is real even when the simulation runs
faster).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from pymavlink import mavutil  # noqa: E402  (MAVLINK20 is set by the sitl package)
from pymavlink.dialects.v20 import ardupilotmega as mav  # noqa: E402

from sitl import mission_store
from sitl.params import ParamServer, vehicle_params
from sitl.signing import SigningGuard
from sitl.touchdown import landing_floor
from sitl.vehicle import MODE_NAMES, MODES, Vehicle

ARMABLE_MODES = (MODES["STABILIZE"], MODES["GUIDED"], MODES["LOITER"])
POSITION_MODES = (MODES["AUTO"], MODES["GUIDED"], MODES["LOITER"], MODES["RTL"])
# SYS_STATUS sensor bits of this vehicle: 3-D gyro, accel, mag, baro, GPS, motor outputs,
# RC receiver, AHRS, battery, pre-arm check (the last healthy only when arming would pass)
SENSORS = 0x1 | 0x2 | 0x4 | 0x8 | 0x20 | 0x8000 | 0x10000 | 0x200000 | 0x2000000
PREARM_CHECK = 0x10000000
ESTIMATE_SENSORS = 0x20 | 0x200000  # GPS and AHRS: healthy once the estimate has settled
# REQUEST_DATA_STREAM groups (ArduPilot's assignment of our messages)
STREAM_GROUPS = {
    mav.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYS_STATUS", "MISSION_CURRENT", "SYSTEM_TIME"),
    mav.MAV_DATA_STREAM_POSITION: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),
    mav.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE",),
    mav.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    mav.MAV_DATA_STREAM_EXTRA3: ("EXTENDED_SYS_STATE", "NAMED_VALUE_FLOAT", "HOME_POSITION"),
}
FTP_NAK, FTP_UNKNOWN_COMMAND = 129, 9

DEFAULT_RATES = {"HEARTBEAT": 1.0, "SYS_STATUS": 1.0, "GLOBAL_POSITION_INT": 10.0,
                 "LOCAL_POSITION_NED": 10.0, "ATTITUDE": 10.0, "VFR_HUD": 4.0,
                 "HOME_POSITION": 0.5, "EXTENDED_SYS_STATE": 1.0, "MISSION_CURRENT": 1.0,
                 "NAMED_VALUE_FLOAT": 5.0, "SYSTEM_TIME": 1.0}
MSG_IDS = {"HEARTBEAT": 0, "SYS_STATUS": 1, "SYSTEM_TIME": 2, "GLOBAL_POSITION_INT": 33,
           "LOCAL_POSITION_NED": 32,
           "ATTITUDE": 30, "VFR_HUD": 74, "HOME_POSITION": 242, "EXTENDED_SYS_STATE": 245,
           "MISSION_CURRENT": 42, "NAMED_VALUE_FLOAT": 251}
MSG_NAMES = {i: name for name, i in MSG_IDS.items()}


@dataclass
class SitlConfig:
    home: tuple[float, float, float] = (47.3769, 8.5417, 408.0)  # lat, lon deg; alt m AMSL
    speedup: float = 1.0  # simulated seconds per wall-clock second
    ins_ready_s: float = 10.0  # simulated s until the sensors are ready (STABILIZE armable)
    ekf_settle_s: float = 15.0  # simulated s until the position estimate and home are ready
    mission_ready_s: float = 3.0  # simulated s until the mission store takes uploads
    disarm_delay_s: float = 10.0  # simulated s armed on the ground before disarming itself
    gcs_timeout_s: float = 5.0  # wall s of ground-station silence before the failsafe
    failsafe: str = "rtl"  # or "hold"
    rtl_alt: float = 15.0  # m above home
    acceptance_radius: float = 1.0  # m
    default_streams: bool = False  # True: stream DEFAULT_RATES without being asked
    echo: bool = False  # print the vehicle's events (STATUSTEXT) on stdout
    signing_key: bytes | None = None  # MAVLink 2 signing: ignore unsigned messages
    message_interval: bool = True  # False: refuse SET_MESSAGE_INTERVAL (UNSUPPORTED), as a
    # vehicle that offers only REQUEST_DATA_STREAM (the client's fallback) does


class Autopilot:
    """One simulated vehicle on one MAVLink link (``url`` as pymavlink understands it)."""

    def __init__(self, url: str, config: SitlConfig | None = None, vehicle: Vehicle | None = None,
                 checker=None) -> None:
        self.config = config or SitlConfig()
        self.vehicle = vehicle or Vehicle()
        self.checker = checker  # optional scene collision checker (scene ENU frame)
        self.scene_offset = np.zeros(3)  # home's position in the scene frame
        if checker is not None:  # through the scene's frame: a tangent plane or a projected CRS
            self.scene_offset = checker.scene.geo_frame().from_geodetic(*self.config.home)[0]
        self.conn = mavutil.mavlink_connection(url, source_system=1, source_component=1,
                                               autoreconnect=True)
        self.store = mission_store.MissionStore(self._send, home_item=self._home_item)
        self.rates = dict(DEFAULT_RATES) if self.config.default_streams else \
            {name: (1.0 if name == "HEARTBEAT" else 0.0) for name in DEFAULT_RATES}
        self.params = ParamServer(vehicle_params(self), self._send)
        self.signing = SigningGuard(self.conn, self.config.signing_key) \
            if self.config.signing_key is not None else None
        self.ground_since: float | None = None  # sim time armed on the ground since
        self._next = {name: 0.0 for name in self.rates}
        self.current = 1
        self.mission_state = mav.MISSION_STATE_NO_MISSION
        self.item_started: float | None = None
        self.arrived_at: float | None = None  # sim time an at-rest arrival was made (rl)
        self.last_gcs = 0.0
        self.failsafe_active = False
        self.events: list[str] = []
        self._last_check = 0.0

    # ----------------------------------------------------------------- wire helpers
    def _send(self, msg) -> None:
        try:
            self.conn.mav.send(msg)
        except OSError:
            pass  # nobody listening yet (udpout before the GCS is up)

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        self.events.append(text)
        if self.config.echo:
            print(f"sitl {self.now:9.1f} s  {text}", flush=True)
        self._send(mav.MAVLink_statustext_message(severity, text[:50].encode()))

    @property
    def now(self) -> float:
        return self.vehicle.time

    @property
    def estimate_ready(self) -> bool:
        """Position estimate settled and home set (``ekf_settle_s`` after boot)."""
        return self.now >= self.config.ekf_settle_s

    def _home_item(self):
        """Mission item 0 as the vehicle reports it: its home, zeros before home is set."""
        h = self.config.home if self.estimate_ready else (0.0, 0.0, 0.0)
        return mission_store.Item(0, 0, mav.MAV_CMD_NAV_WAYPOINT, 0, 1, (0.0, 0.0, 0.0, 0.0),
                                  int(round(h[0] * 1e7)), int(round(h[1] * 1e7)),
                                  math.trunc(h[2] * 100) / 100)

    def signing_counts(self) -> dict:
        """Messages ignored for want of a valid signature, by kind (zeros without a key)."""
        if self.signing is None:
            return {"unsigned": 0, "bad_signature": 0, "replayed": 0}
        return self.signing.refresh()

    def geodetic(self, enu: np.ndarray) -> tuple[float, float, float]:
        import pymap3d

        lat, lon, alt = pymap3d.enu2geodetic(enu[0], enu[1], enu[2], *self.config.home)
        return float(lat), float(lon), float(alt)

    def enu(self, lat: float, lon: float, alt_rel: float) -> np.ndarray:
        import pymap3d

        e, n, u = pymap3d.geodetic2enu(lat, lon, self.config.home[2] + alt_rel,
                                       *self.config.home)
        return np.array([float(e), float(n), float(u)])

    # ----------------------------------------------------------------- main loop
    def run(self, duration: float | None = None, tick: float = 0.002, stop=None) -> None:
        """Serve until ``duration`` seconds of wall time have passed (forever if None) or the
        ``stop`` event (a ``threading.Event``) is set."""
        start = last = time.monotonic()
        while ((duration is None or time.monotonic() - start < duration)
               and not (stop is not None and stop.is_set())):
            now = time.monotonic()
            self.advance((now - last) * self.config.speedup)
            last = now
            time.sleep(tick)

    def advance(self, sim_dt: float, max_step: float = 0.25) -> None:
        """Fly ``sim_dt`` seconds (at most ``max_step`` per call, so that the link stays
        responsive when the CPU cannot keep up with the speed-up), handling messages and
        sending telemetry every 20 ms of simulated time."""
        chunk = 0.02
        remaining = min(sim_dt, max_step)
        while True:
            self.handle_incoming()
            self.store.poll(time.monotonic())
            if remaining <= 1e-9:
                break
            dt = min(chunk, remaining)
            self.vehicle.floor = landing_floor(self)  # touchdown on a roof too
            for event in self.vehicle.step(dt):
                self._on_vehicle_event(event)
            self._guidance()
            self._check_collision()
            self._failsafe()
            self._auto_disarm()
            self.telemetry()
            remaining -= dt
        self.telemetry()

    def handle_incoming(self) -> None:
        while True:
            try:
                msg = self.conn.recv_match(blocking=False)
            except (OSError, ValueError, mav.MAVError):
                return  # garbage on the port: pymavlink drops it, we carry on
            if msg is None:
                return
            try:
                self.handle(msg)
            except (AttributeError, ValueError):
                continue  # malformed content of a known message: ignore it

    # ----------------------------------------------------------------- messages
    def handle(self, msg) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        if kind == "HEARTBEAT" and msg.type == mav.MAV_TYPE_GCS:
            self.last_gcs = time.monotonic()
            if self.failsafe_active:
                self.failsafe_active = False
                self.statustext("GCS link regained")
            return
        handler = {
            "MISSION_COUNT": self._mission_count,
            "MISSION_ITEM_INT": lambda m: self.store.on_item(m, time.monotonic()),
            "MISSION_ITEM": lambda m: self.store.on_item(m, time.monotonic()),
            "MISSION_REQUEST_LIST": self.store.on_request_list,
            "MISSION_REQUEST_INT": self.store.on_request,
            "MISSION_REQUEST": self.store.on_request,
            "MISSION_CLEAR_ALL": self.store.on_clear,
            "MISSION_ACK": self.store.on_ack,
            "MISSION_SET_CURRENT": lambda m: self._set_current(int(m.seq)),
            "COMMAND_LONG": self._command,
            "COMMAND_INT": self._command,
            "SET_MODE": lambda m: self._mode_allowed(int(m.custom_mode))
            and self._set_mode(int(m.custom_mode)),
            "SET_POSITION_TARGET_GLOBAL_INT": self._guided_target,
            "REQUEST_DATA_STREAM": self._request_data_stream,
            "PARAM_REQUEST_LIST": self.params.on_request_list,
            "PARAM_REQUEST_READ": self.params.on_request_read,
            "PARAM_SET": self.params.on_set,
            "FILE_TRANSFER_PROTOCOL": self._ftp,
            "SETUP_SIGNING": self._setup_signing,
        }.get(kind)
        if handler is not None:
            handler(msg)
        if self.store.changed:
            self.store.changed = False
            self.current = 1
            total = len(self.store.lists[0])
            self.mission_state = (mav.MISSION_STATE_NOT_STARTED if total > 1
                                  else mav.MISSION_STATE_NO_MISSION)

    def _mission_count(self, msg) -> None:
        if self.now < self.config.mission_ready_s and getattr(msg, "mission_type", 0) == 0:
            self._send(mav.MAVLink_mission_ack_message(msg.get_srcSystem(),
                                                       msg.get_srcComponent(),
                                                       mav.MAV_MISSION_NO_SPACE, 0))
            self.statustext("Only 0 items are supported", mav.MAV_SEVERITY_WARNING)
            return
        self.store.on_count(msg, time.monotonic())

    def _request_data_stream(self, msg) -> None:
        groups = STREAM_GROUPS.values() if msg.req_stream_id == mav.MAV_DATA_STREAM_ALL else \
            [STREAM_GROUPS.get(msg.req_stream_id, ())]
        rate = float(msg.req_message_rate) if msg.start_stop else 0.0
        for names in groups:
            for name in names:
                self.rates[name] = rate

    def _ftp(self, msg) -> None:
        """MAVFTP is not offered: NAK every request at once (UnknownCommand)."""
        payload = bytes(msg.payload)
        reply = bytearray(251)
        reply[0:2] = payload[0:2]  # seq_number, echoed
        reply[2] = payload[2]  # session
        reply[3] = FTP_NAK
        reply[4] = 1  # size: one error byte
        reply[5] = payload[3]  # req_opcode
        reply[12] = FTP_UNKNOWN_COMMAND
        self._send(mav.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(),
                                                              msg.get_srcComponent(),
                                                              list(reply)))

    def _setup_signing(self, msg) -> None:
        """SETUP_SIGNING: sign with this key from now on (an all-zero key turns signing off)."""
        key = bytes(msg.secret_key)
        if not any(key):
            if self.signing is not None:
                self.conn.mav.signing.secret_key = None
                self.conn.mav.signing.sign_outgoing = False
                self.signing = None
            self.statustext("Signing disabled")
            return
        self.signing = SigningGuard(self.conn, key)
        self.conn.mav.signing.timestamp = max(self.conn.mav.signing.timestamp,
                                              int(msg.initial_timestamp))
        self.statustext("Signing enabled")

    def _ack(self, msg, command: int, result: int) -> None:
        self._send(mav.MAVLink_command_ack_message(command, result, 0, 0, msg.get_srcSystem(),
                                                   msg.get_srcComponent()))

    def _command(self, msg) -> None:
        c = msg.command
        p = [msg.param1, msg.param2, msg.param3, msg.param4]
        ok, denied = mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED
        v = self.vehicle
        if c == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            if p[0] >= 0.5:
                if v.armed:
                    self._ack(msg, c, ok)
                    return
                reason = self._prearm_failure()
                if reason:
                    self.statustext(reason, mav.MAV_SEVERITY_CRITICAL)
                    self._ack(msg, c, mav.MAV_RESULT_FAILED)
                    return
                v.armed = True
                self.ground_since = self.now if v.landed else None
                self.statustext("Arming motors")
            else:
                if not v.landed and p[1] != 21196:
                    self._ack(msg, c, denied)
                    return
                v.armed = False
                self.statustext("Disarming motors")
            self._ack(msg, c, ok)
        elif c == mav.MAV_CMD_NAV_TAKEOFF:
            if not v.armed or v.mode != MODES["GUIDED"]:
                self._ack(msg, c, denied)
                return
            alt = float(msg.z if msg.get_type() == "COMMAND_INT" else msg.param7)
            v.target = np.array([v.position[0], v.position[1], max(alt, 1.0)])
            self._ack(msg, c, ok)
        elif c == mav.MAV_CMD_NAV_LAND:
            self._set_mode(MODES["LAND"])
            self._ack(msg, c, ok)
        elif c == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._set_mode(MODES["RTL"])
            self._ack(msg, c, ok)
        elif c == mav.MAV_CMD_MISSION_START:
            if len(self.store.lists[0]) < 2 or not v.armed:
                self._ack(msg, c, denied)
                return
            self._set_current(int(p[0]) if p[0] >= 1 else 1)
            self._set_mode(MODES["AUTO"])
            self._ack(msg, c, ok)
        elif c == mav.MAV_CMD_DO_SET_MODE:
            mode = int(p[1])
            if mode not in MODE_NAMES:
                self._ack(msg, c, mav.MAV_RESULT_UNSUPPORTED)
                return
            if mode == MODES["AUTO"] and len(self.store.lists[0]) < 2:
                self._ack(msg, c, denied)
                return
            if not self._mode_allowed(mode):
                self._ack(msg, c, mav.MAV_RESULT_FAILED)
                return
            self._set_mode(mode)
            self._ack(msg, c, ok)
        elif c == mav.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = int(p[0])
            if not 0 <= seq < max(len(self.store.lists[0]), 1):
                self._ack(msg, c, denied)
                return
            self._set_current(seq)
            self._ack(msg, c, ok)
        elif c == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            name = MSG_NAMES.get(int(p[0]))
            if name is None or not self.config.message_interval:
                self._ack(msg, c, mav.MAV_RESULT_UNSUPPORTED)
                return
            interval = p[1]
            self.rates[name] = 0.0 if interval < 0 else (DEFAULT_RATES[name] if interval == 0
                                                          else 1e6 / interval)
            self._ack(msg, c, ok)
        elif c == mav.MAV_CMD_REQUEST_MESSAGE:
            name = MSG_NAMES.get(int(p[0]))
            if name is None:
                self._ack(msg, c, mav.MAV_RESULT_UNSUPPORTED)
                return
            if name == "HOME_POSITION" and not self.estimate_ready:
                self._ack(msg, c, mav.MAV_RESULT_FAILED)  # no home yet
                return
            self._ack(msg, c, ok)
            self._emit(name)
        else:
            self._ack(msg, c, mav.MAV_RESULT_UNSUPPORTED)

    def _prearm_failure(self) -> str | None:
        """Why arming would fail now, as ArduPilot words it, or None. As on ArduCopter, a
        manual mode (STABILIZE) arms once the sensors are ready, before the position
        estimate that GUIDED and LOITER need."""
        if self.now < self.config.ins_ready_s:
            return "PreArm: Gyros inconsistent"
        if self.vehicle.crashed:
            return "PreArm: vehicle crashed"
        if self.vehicle.mode not in ARMABLE_MODES:
            return "Arm: Mode not armable"
        if self.vehicle.mode in POSITION_MODES and not self.estimate_ready:
            return "PreArm: Need Position Estimate"
        return None

    def _auto_disarm(self) -> None:
        """Armed on the ground without taking off for ``disarm_delay_s``: disarm."""
        v = self.vehicle
        if not v.armed or not v.landed:
            self.ground_since = None
            return
        if self.ground_since is None:
            self.ground_since = self.now
        elif self.now - self.ground_since >= self.config.disarm_delay_s:
            v.armed = False
            v.target = None
            self.ground_since = None
            self.statustext("Disarming motors")

    def _mode_allowed(self, mode: int) -> bool:
        """Modes that fly to positions need the position estimate (ArduCopter's words)."""
        if mode in POSITION_MODES and not self.estimate_ready:
            self.statustext(f"Mode change to {MODE_NAMES[mode]} failed: requires position",
                            mav.MAV_SEVERITY_WARNING)
            return False
        return mode in MODE_NAMES

    def _set_mode(self, mode: int) -> None:
        v = self.vehicle
        v.mode = mode
        self.item_started = None
        if mode == MODES["AUTO"]:
            self.mission_state = mav.MISSION_STATE_ACTIVE
            if v.rl is not None:
                v.rl.reset()  # a new flight of the agent
            self._start_item()
        elif mode == MODES["LAND"]:
            p = v.position
            v.target = np.array([p[0], p[1], -1.0])
        elif mode == MODES["RTL"]:
            p = v.position
            v.target = np.array([p[0], p[1], max(p[2], self.config.rtl_alt)])
            self._rtl_phase = "climb"
        elif mode in (MODES["LOITER"], MODES["GUIDED"]) and not v.landed:
            v.target = v.position
        self.statustext(f"Mode {MODE_NAMES[mode]}")

    def _set_current(self, seq: int) -> None:
        self.current = max(1, seq)
        if self.vehicle.mode == MODES["AUTO"]:
            self._start_item()
        self._emit("MISSION_CURRENT")

    def _guided_target(self, msg) -> None:
        if self.vehicle.mode != MODES["GUIDED"]:
            return
        alt = msg.alt if msg.coordinate_frame in (3, 6) else msg.alt - self.config.home[2]
        self.vehicle.target = self.enu(msg.lat_int / 1e7, msg.lon_int / 1e7, alt)

    # ----------------------------------------------------------------- mission execution
    def _item_target(self, item) -> np.ndarray:
        alt = item.z if item.frame in (3, 10) else item.z - self.config.home[2]
        if item.x == 0 and item.y == 0:
            p = self.vehicle.position
            return np.array([p[0], p[1], alt])
        return self.enu(item.x / 1e7, item.y / 1e7, alt)

    def _start_item(self) -> None:
        items = self.store.lists[0]
        v = self.vehicle
        if self.current >= len(items):
            self.mission_state = mav.MISSION_STATE_COMPLETE
            v.target = v.position if not v.landed else None
            return
        item = items[self.current]
        self.item_started = None
        if item.command == mav.MAV_CMD_NAV_TAKEOFF:
            p = v.position
            v.target = np.array([p[0], p[1], max(item.z, 1.0)])
        elif item.command == mav.MAV_CMD_NAV_LAND:
            t = self._item_target(item) if (item.x or item.y) else v.position
            v.target = np.array([t[0], t[1], -1.0])
        elif item.command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._set_mode(MODES["RTL"])
        elif item.command in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME):
            self.arrived_at = None
            v.fly_leg(self._item_target(item), at_rest=self._ends_at_rest(self.current))
        else:  # DO_ commands and the like: nothing to fly
            self._item_done(item)

    def _acceptance_radius(self, item) -> float:
        """A waypoint's acceptance radius (m): its param 2 where given, else the default."""
        if item.command == mav.MAV_CMD_NAV_WAYPOINT and item.params[1] > 0:
            return float(item.params[1])
        return self.config.acceptance_radius

    def _ends_at_rest(self, seq: int) -> bool:
        """Is mission item ``seq`` an at-rest arrival for the ``rl`` guidance (a hold, the last
        waypoint before a landing or the end: :func:`sitl.rl_guidance.ends_at_rest`)? Always
        False without it (the PD guidance flies every leg alike)."""
        if self.vehicle.rl is None:
            return False
        from sitl.rl_guidance import ends_at_rest

        items = self.store.lists[0]
        holds = [float(it.params[0]) if it.command in (16, 19) else 0.0 for it in items]

        def same(i: int, j: int) -> bool:
            gap = self._item_target(items[j]) - self._item_target(items[i])
            return bool(np.linalg.norm(gap) < self._acceptance_radius(items[i]))

        return ends_at_rest([int(it.command) for it in items], holds, seq, same)

    def _item_done(self, item) -> None:
        self._send(mav.MAVLink_mission_item_reached_message(item.seq))
        self.current += 1
        self._emit("MISSION_CURRENT")
        self._start_item()

    def _guidance(self) -> None:
        v = self.vehicle
        if v.mode == MODES["RTL"] and v.target is not None and not v.landed:
            phase = getattr(self, "_rtl_phase", "climb")
            err = np.linalg.norm(v.target - v.position)
            if phase == "climb" and err < 1.0:
                self._rtl_phase = "home"
                v.target = np.array([0.0, 0.0, v.target[2]])
            elif phase == "home" and err < 1.0:
                self._rtl_phase = "land"
                v.target = np.array([0.0, 0.0, -1.0])
        if v.mode != MODES["AUTO"] or self.mission_state != mav.MISSION_STATE_ACTIVE:
            return
        items = self.store.lists[0]
        if self.current >= len(items) or v.target is None:
            return
        item = items[self.current]
        pos, speed = v.position, np.linalg.norm(v.velocity)
        if item.command == mav.MAV_CMD_NAV_TAKEOFF:
            if pos[2] >= v.target[2] - 0.5:
                self._item_done(item)
        elif item.command in (mav.MAV_CMD_NAV_WAYPOINT, mav.MAV_CMD_NAV_LOITER_TIME):
            radius = self._acceptance_radius(item)
            hold = item.params[0] if item.params[0] == item.params[0] else 0.0
            if v.rl is not None:
                self._rl_leg(item, radius, max(hold, 0.0))
            elif np.linalg.norm(v.target - pos) < radius and (hold <= 0 or speed < 1.0):
                if self.item_started is None:
                    self.item_started = self.now
                if self.now - self.item_started >= hold:
                    self._item_done(item)

    def _rl_leg(self, item, radius: float, hold: float) -> None:
        """Item completion under the ``rl`` guidance: a pass-through waypoint is switched
        inside its acceptance ``radius`` whatever the state (as ArduPilot's WPNAV); an at-rest
        one once the vehicle has been inside the at-rest box (:mod:`sitl.rl_guidance`) for its
        dwell, and then ``hold`` seconds more."""
        v = self.vehicle
        offset = v.target - v.position
        if not v.leg_at_rest:
            if np.linalg.norm(offset) < radius:
                self._item_done(item)
            return
        rule = v.rl.config
        if self.arrived_at is None:
            if rule.at_rest(offset, float(np.linalg.norm(v.velocity)), v.swing):
                if self.item_started is None:
                    self.item_started = self.now
                if self.now - self.item_started >= rule.dwell - 1e-9:
                    self.arrived_at = self.now
            else:
                self.item_started = None
        if self.arrived_at is not None and self.now - self.arrived_at >= hold - 1e-9:
            self._item_done(item)

    def _on_vehicle_event(self, event: str) -> None:
        v = self.vehicle
        if event == "crash":
            self.statustext("Crash: vehicle hit the ground", mav.MAV_SEVERITY_EMERGENCY)
            v.armed = False
            self._echo_swing()
        elif event == "landed":
            if v.armed and (v.mode in (MODES["LAND"], MODES["RTL"]) or self._landing_item()):
                v.armed = False
                v.target = None
                self.statustext("Landed, disarming")
                self._echo_swing()
                if v.mode == MODES["AUTO"]:  # as ArduPilot: the mission starts over
                    self.current = 1
                    self._emit("MISSION_CURRENT")
        elif event == "swing":
            self.statustext(f"Load swing {math.degrees(v.swing):.1f} deg over bound",
                            mav.MAV_SEVERITY_WARNING)
        elif event == "slack":
            self.statustext("Cable slack", mav.MAV_SEVERITY_WARNING)

    def _echo_swing(self) -> None:
        """With ``echo``: the largest swing since boot, from the physics (every 2.5 ms, not
        the 5 Hz telemetry), and the count of bound violations, on stdout only (not sent)."""
        if self.config.echo:
            v = self.vehicle
            print(f"sitl {self.now:9.1f} s  largest load swing {math.degrees(v.max_swing):.2f} "
                  f"deg, {v.swing_violations} over the {math.degrees(v.swing_bound):g} deg "
                  "bound", flush=True)

    def _landing_item(self) -> bool:
        items = self.store.lists[0]
        return (self.vehicle.mode == MODES["AUTO"] and self.current < len(items)
                and items[self.current].command == mav.MAV_CMD_NAV_LAND)

    def _scene_point(self, enu: np.ndarray) -> np.ndarray:
        """The vehicle's position (ENU metres at home) in the scene's frame; for a scene in a
        projected CRS through WGS84, since grid north is not true north."""
        if not self.checker.scene.crs:
            return enu + self.scene_offset
        import pymap3d

        lat, lon, alt = pymap3d.enu2geodetic(*enu, *self.config.home)
        return self.checker.scene.geo_frame().from_geodetic(lat, lon, alt)[0]

    def _check_collision(self) -> None:
        v = self.vehicle
        if self.checker is None or v.landed or self.now - self._last_check < 0.05:
            return
        self._last_check = self.now
        if self.checker.hits_scene(self._scene_point(v.position)[None])[0]:
            v.crashed = True
            v.armed = False
            v.landed = True
            self.statustext("Crash: collision with the scene", mav.MAV_SEVERITY_EMERGENCY)
            self._echo_swing()

    def _gcs_silent(self) -> bool:
        if time.monotonic() - self.last_gcs < self.config.gcs_timeout_s:
            return False
        # Judge by what has arrived, not by what this loop has read: a slow simulation step
        # must not look like a lost ground station while its heartbeats wait in the socket.
        self.handle_incoming()
        return time.monotonic() - self.last_gcs >= self.config.gcs_timeout_s

    def _failsafe(self) -> None:
        v = self.vehicle
        if (not v.armed or v.landed or self.failsafe_active or self.last_gcs == 0.0
                or not self._gcs_silent()):
            return
        self.failsafe_active = True
        action = "RTL" if self.config.failsafe == "rtl" else "LOITER"
        self.statustext(f"Failsafe: GCS lost, {action}", mav.MAV_SEVERITY_CRITICAL)
        self._set_mode(MODES[action])

    # ----------------------------------------------------------------- telemetry
    def telemetry(self) -> None:
        for name, rate in self.rates.items():
            if rate > 0 and self.now >= self._next[name]:
                self._next[name] = self.now + 1.0 / rate
                self._emit(name)

    def _emit(self, name: str) -> None:
        v = self.vehicle
        t_ms = int(self.now * 1000) & 0xFFFFFFFF
        pos, vel = v.position, v.velocity
        lat, lon, alt = self.geodetic(pos)
        if name == "HEARTBEAT":
            base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (
                mav.MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)
            status = (mav.MAV_STATE_EMERGENCY if v.crashed else
                      mav.MAV_STATE_CRITICAL if self.failsafe_active else
                      mav.MAV_STATE_ACTIVE if v.armed else mav.MAV_STATE_STANDBY)
            self._send(mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR,
                                                     mav.MAV_AUTOPILOT_ARDUPILOTMEGA, base,
                                                     v.mode, status, 3))
        elif name == "SYS_STATUS":
            present = SENSORS | PREARM_CHECK
            health = SENSORS if self.estimate_ready else SENSORS & ~ESTIMATE_SENSORS
            if self._prearm_failure() is None or v.armed:
                health |= PREARM_CHECK
            self._send(mav.MAVLink_sys_status_message(present, SENSORS, health, 200, 12600,
                                                      -1, 90, 0, 0, 0, 0, 0, 0))  # 12.6 V
        elif name == "SYSTEM_TIME":
            self._send(mav.MAVLink_system_time_message(int(time.time() * 1e6), t_ms))
        elif name == "GLOBAL_POSITION_INT":
            hdg = int((math.degrees(math.atan2(vel[0], vel[1])) % 360) * 100)
            if not self.estimate_ready:  # no fix yet: ArduPilot reports 0, 0
                lat = lon = 0.0
            self._send(mav.MAVLink_global_position_int_message(
                t_ms, int(lat * 1e7), int(lon * 1e7), int(alt * 1000), int(pos[2] * 1000),
                int(vel[1] * 100), int(vel[0] * 100), int(-vel[2] * 100), hdg))
        elif name == "LOCAL_POSITION_NED":
            self._send(mav.MAVLink_local_position_ned_message(
                t_ms, pos[1], pos[0], -pos[2], vel[1], vel[0], -vel[2]))
        elif name == "ATTITUDE":
            a = v.state[0, 12:15]
            thrust = a + np.array([0.0, 0.0, v.params.g])
            roll = math.atan2(-thrust[1], thrust[2])  # ENU -> NED body convention, small angles
            pitch = math.atan2(thrust[0], thrust[2])
            self._send(mav.MAVLink_attitude_message(t_ms, roll, pitch, 0.0, 0.0, 0.0, 0.0))
        elif name == "VFR_HUD":
            speed = float(np.linalg.norm(vel[:2]))
            hdg = int(math.degrees(math.atan2(vel[0], vel[1])) % 360)
            self._send(mav.MAVLink_vfr_hud_message(speed, speed, hdg, 50 if v.armed else 0,
                                                   float(alt), float(vel[2])))
        elif name == "HOME_POSITION":
            if not self.estimate_ready:
                return
            h = self.config.home
            self._send(mav.MAVLink_home_position_message(
                int(h[0] * 1e7), int(h[1] * 1e7), int(h[2] * 1000), 0, 0, 0, [1, 0, 0, 0],
                0, 0, 0))
        elif name == "EXTENDED_SYS_STATE":
            landed = (mav.MAV_LANDED_STATE_ON_GROUND if v.landed else
                      mav.MAV_LANDED_STATE_LANDING if v.mode == MODES["LAND"] else
                      mav.MAV_LANDED_STATE_IN_AIR)
            self._send(mav.MAVLink_extended_sys_state_message(0, landed))
        elif name == "MISSION_CURRENT":
            total = max(len(self.store.lists[0]) - 1, 0)
            self._send(mav.MAVLink_mission_current_message(self.current, total,
                                                           self.mission_state, 0))
        elif name == "NAMED_VALUE_FLOAT":
            self._send(mav.MAVLink_named_value_float_message(t_ms, b"SWING",
                                                             math.degrees(v.swing)))
