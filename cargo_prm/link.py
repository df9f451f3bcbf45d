"""A MAVLink ground-station client (pymavlink): connect by URL, ask for telemetry, upload (and
verify by downloading back) and download missions, arm, take off, start the mission and follow
it to completion. The same code flies our simulated autopilot and ArduPilot (or PX4) SITL.

What a ground station must do with a real autopilot, and does here:

* Waits are measured on the **vehicle's clock** (``time_boot_ms`` of its telemetry), so they
  hold at any simulation speed-up; a vehicle that falls silent for ``silence_timeout`` wall
  seconds ends the wait with an error. A vehicle that reports no clock is timed by the wall.
* Telemetry is asked for (ArduPilot Copter's default stream rates are zero): one
  MAV_CMD_SET_MESSAGE_INTERVAL per message, REQUEST_DATA_STREAM where that is refused.
* A vehicle that is not yet ready for a mission (ArduPilot at boot answers MISSION_COUNT with
  MAV_MISSION_NO_SPACE, "Only 0 items are supported") or refuses it for now
  (MAV_MISSION_DENIED) is asked again with back-off, within ``ready_window`` vehicle seconds.
* Verification after upload follows the autopilot's storage (:func:`items_match`).
* Arming is retried with back-off (1, 2, 4 ... up to ``backoff_max`` vehicle seconds) within
  ``arm_window`` vehicle seconds, reporting the vehicle's last "PreArm:"/"Arm:" text; the
  take-off follows at once (ArduPilot disarms about 10 s after arming on the ground).
* Completion is the last item reached, the vehicle's MISSION_STATE_COMPLETE, or a landing
  after the last item has started (ArduPilot lands, disarms and resets its mission to item 1
  without a MISSION_ITEM_REACHED for a final LAND).

Mission-protocol time-outs and retries follow the MAVLink mission protocol guide: 1.5 s
default, plus 0.25 s per item for list operations, 5 retries. A link opened with a signing key
signs everything it sends (MAVLink 2 message signing) and accepts only signed messages.
"""

from __future__ import annotations

import collections
import os
import time
from dataclasses import dataclass, field

os.environ.setdefault("MAVLINK20", "1")

from cargo_prm.errors import InputError, LinkError  # noqa: E402
from cargo_prm.link_flight import COPTER_MODES, FlightControl  # noqa: E402
from cargo_prm.link_missions import MissionTransfer  # noqa: E402

__all__ = ["COPTER_MODES", "Link", "LinkConfig", "LinkError", "check_url", "parse_url",
           "read_signing_key"]

URL_PREFIXES = ("udp:", "udpin:", "udpout:", "udpbcast:", "tcp:", "tcpin:", "serial:", "/dev/",
                "COM")

# Telemetry the client needs, in Hz of the vehicle's clock (message id: rate).
STREAMS = {
    33: 5.0,    # GLOBAL_POSITION_INT: track, progress, vehicle clock
    42: 2.0,    # MISSION_CURRENT: item in progress
    245: 2.0,   # EXTENDED_SYS_STATE: landed state
    1: 1.0,     # SYS_STATUS: pre-arm check bit
    2: 1.0,     # SYSTEM_TIME: vehicle clock when it does not move
}
OPTIONAL_STREAMS = {251: 5.0}  # NAMED_VALUE_FLOAT (our SITL's load swing); others lack it
PREARM_BIT = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK


@dataclass
class LinkConfig:
    """Time-outs and windows. Wall-clock seconds unless named "vehicle seconds"."""

    timeout: float = 1.5  # one protocol answer
    per_item: float = 0.25  # added per item for list operations
    retries: int = 5
    heartbeat_timeout: float = 10.0  # first heartbeat (and TCP connection attempts)
    silence_timeout: float = 10.0  # no message at all from the vehicle: the link is lost
    ready_window: float = 120.0  # vehicle seconds for the mission store / pre-arm to get ready
    arm_window: float = 120.0  # vehicle seconds of arming attempts
    takeoff_window: float = 8.0  # vehicle seconds to leave the ground after arming (< 10 s)
    backoff_min: float = 1.0  # vehicle seconds
    backoff_max: float = 8.0  # vehicle seconds
    streams: dict = field(default_factory=lambda: dict(STREAMS))


NET_PREFIXES = ("udp:", "udpin:", "udpout:", "udpbcast:", "tcp:", "tcpin:")
URL_FORMS = ("udp:HOST:PORT, udpin:HOST:PORT, udpout:HOST:PORT, udpbcast:HOST:PORT, "
             "tcp:HOST:PORT, tcpin:HOST:PORT (PORT 1-65535), or a serial device: /dev/ttyUSB0, "
             "serial:/dev/ttyUSB0[:BAUD], COM3")


def _bad_url(url, why: str) -> InputError:
    return InputError(f"link URL {url!r} {why}; use {URL_FORMS}")


def parse_url(url: str) -> tuple[str, int]:
    """Check a link URL before anything is opened and return pymavlink's device string and the
    serial baud rate (bits/s; 115200 unless ``serial:DEV:BAUD`` gives one). Network forms need a
    non-empty host that resolves and an integer port 1-65535; serial devices must exist.
    Raises :class:`InputError` (a bad URL) otherwise."""
    import socket

    if not isinstance(url, str) or not url.startswith(URL_PREFIXES):
        raise _bad_url(url, "is not one pymavlink understands")
    if url.startswith(NET_PREFIXES):
        rest = url.split(":", 1)[1]
        host, sep, port_text = rest.rpartition(":")
        if not sep:
            raise _bad_url(url, "lacks HOST:PORT" if not rest else "lacks its :PORT")
        if not host:
            raise _bad_url(url, "lacks its HOST")
        if ":" in host:
            raise _bad_url(url, f"has host {host!r}; give a host name or IPv4 address")
        if not port_text.isdigit() or not 1 <= int(port_text) <= 65535:
            raise _bad_url(url, f"has port {port_text!r}, not an integer 1-65535")
        try:
            socket.getaddrinfo(host, int(port_text), socket.AF_INET)
        except (OSError, UnicodeError):
            raise _bad_url(url, f"names host {host!r}, which does not resolve") from None
        return url, 115200
    if url.startswith("COM"):
        return url, 115200
    device, baud = url.removeprefix("serial:"), 115200
    head, sep, tail = device.rpartition(":")
    if sep:
        if not tail.isdigit() or int(tail) <= 0:
            raise _bad_url(url, f"has baud rate {tail!r}, not a positive integer")
        device, baud = head, int(tail)
    if not device.startswith("/dev/") or not os.path.exists(device):
        raise _bad_url(url, f"names serial device {device!r}, which does not exist")
    return device, baud


def check_url(url: str) -> str:
    """``url`` if :func:`parse_url` accepts it (else :class:`InputError`)."""
    parse_url(url)
    return url


def read_signing_key(path) -> bytes:
    """A MAVLink 2 signing key from a file, decided by content: a text file of hex digits
    (whitespace ignored) must hold exactly 64 of them (32 bytes); otherwise the file must be
    exactly 32 raw bytes. Anything else is an :class:`InputError`."""
    from pathlib import Path

    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read signing key {path}: {exc.strerror or exc}") from None
    digits = bytes(b for b in data if b not in b" \t\r\n\v\f")
    fix = "make one with: python -c \"import secrets; print(secrets.token_hex(32))\""
    if digits and all(b in b"0123456789abcdefABCDEF" for b in digits):  # a text file of hex
        if len(digits) != 64:
            raise InputError(f"signing key {path} holds {len(digits)} hex digits, not 64 "
                             f"(32 bytes); {fix}")
        return bytes.fromhex(digits.decode("ascii"))
    if len(data) == 32:  # raw bytes (not hex text)
        return data
    raise InputError(f"signing key {path} must hold 64 hex digits (32 bytes) or 32 raw bytes, "
                     f"not {len(data)} bytes of other content; {fix}")


class Link(MissionTransfer, FlightControl):
    """A connection to one vehicle (system id learnt from its first heartbeat)."""

    def __init__(self, url: str, config: LinkConfig | None = None,
                 signing_key: bytes | None = None, send_key: bool = False) -> None:
        """``signing_key``: sign everything sent and accept only signed messages (RADIO_STATUS
        excepted). ``send_key``: the vehicle does not have the key yet; accept its unsigned
        messages until :meth:`send_signing_key` has given it the key and it signs."""
        from pymavlink import mavutil

        self.config = config or LinkConfig()
        self.mavutil = mavutil
        self.url = check_url(url)
        self.conn = self._open(url)
        self.mav = self.conn.mav
        self.signing_key = signing_key
        self._accept_unsigned = send_key
        if signing_key is not None:
            self.conn.setup_signing(signing_key, sign_outgoing=True,
                                    initial_timestamp=_signing_now(),
                                    allow_unsigned_callback=self._unsigned_ok)
        self.target_system = 1
        self.target_component = 1
        self.autopilot = None
        self._last_hb = 0.0
        self.texts: collections.deque[str] = collections.deque(maxlen=50)
        self.vehicle_ms: int | None = None  # the vehicle's clock, last report (ms since boot)
        self._last_ms: int | None = None
        self._clock_wall = 0.0  # wall time of that report
        self._clock_stale = True
        self._vclock, self._vclock_wall = 0.0, time.monotonic()
        self._heard = time.monotonic()
        self.armed = False
        self.mode: int | None = None
        self.swing = 0.0  # degrees, the load's swing where the vehicle reports it (our SITL)
        self.swing_max = 0.0
        self.swing_reported = False
        self.landed_state: int | None = None
        self.sensors: tuple[int, int] | None = None  # SYS_STATUS (present, health)
        self.position_sink = None  # called with a row dict for each GLOBAL_POSITION_INT
        self.uploaded_count: int | None = None  # items of the last mission uploaded
        self._rtt: float | None = None  # smoothed command round trip, wall seconds
        self._streams_asked: float | None = None  # wall time of the last stream request
        self._telemetry_wall = 0.0  # wall time of the last SYS_STATUS / GLOBAL_POSITION_INT
        self.last_position: dict | None = None

    def _unsigned_ok(self, mav, msg_id: int) -> bool:
        return self._accept_unsigned or msg_id == 109  # RADIO_STATUS: radios cannot sign

    def send_signing_key(self, vehicle_s: float = 10.0) -> None:
        """Give the vehicle our key (SETUP_SIGNING, which has no acknowledgement: sent until the
        vehicle's messages arrive signed, at most ``vehicle_s`` of its clock); from then on
        unsigned messages are refused."""
        if self.signing_key is None:
            raise InputError("no signing key to send; give --signing-key FILE")
        end = self.vehicle_time() + vehicle_s
        while self.vehicle_time() < end:
            self.mav.setup_signing_send(self.target_system, self.target_component,
                                        self.signing_key, _signing_now())
            stop = time.monotonic() + 0.5
            while time.monotonic() < stop:
                msg = self.recv("HEARTBEAT", stop - time.monotonic())
                if msg is not None and getattr(msg, "_signed", False):
                    self._accept_unsigned = False
                    return
        raise LinkError("the vehicle does not sign its messages after SETUP_SIGNING; does it "
                        "accept a key over this link?")

    def _open(self, url: str):
        """Open the link; TCP is retried quietly until ``heartbeat_timeout`` (pymavlink's own
        retries print "Connection refused sleeping" lines)."""
        device, baud = parse_url(url)
        deadline = time.monotonic() + self.config.heartbeat_timeout
        while True:
            try:
                return self.mavutil.mavlink_connection(device, baud=baud, source_system=255,
                                                       source_component=190, retries=0)
            except (ValueError, OverflowError) as exc:  # pymavlink's own parsing, as a backstop
                raise _bad_url(url, f"is refused by pymavlink ({exc})") from None
            except OSError as exc:
                refused = isinstance(exc, ConnectionRefusedError)
                if not refused or time.monotonic() > deadline:
                    why = "connection refused" if refused else (exc.strerror or str(exc))
                    raise LinkError(f"cannot open link {url}: {why} (tried for "
                                    f"{self.config.heartbeat_timeout:g} s); is the vehicle "
                                    "running and the URL right?") from None
                time.sleep(0.5)

    # ----------------------------------------------------------------- basics
    def wait_heartbeat(self) -> None:
        deadline = time.monotonic() + self.config.heartbeat_timeout
        while time.monotonic() < deadline:
            self.heartbeat()
            msg = self._read(0.2)
            if msg is not None and msg.get_type() == "HEARTBEAT" and \
                    msg.type != self.mavutil.mavlink.MAV_TYPE_GCS:
                self.target_system = msg.get_srcSystem()
                self.target_component = msg.get_srcComponent()
                self.autopilot = msg.autopilot
                self._observe(msg)
                return
        raise LinkError(f"no heartbeat from the vehicle on {self.url} within "
                        f"{self.config.heartbeat_timeout:g} s; is it running and the URL right?")

    @property
    def ardupilot(self) -> bool:
        return self.autopilot == self.mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA

    def heartbeat(self) -> None:
        """Send our GCS heartbeat (at most once a second)."""
        now = time.monotonic()
        if now - self._last_hb >= 1.0:
            self._last_hb = now
            m = self.mavutil.mavlink
            try:
                self.mav.heartbeat_send(m.MAV_TYPE_GCS, m.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            except OSError as exc:
                raise LinkError(f"the link {self.url} dropped: {exc.strerror or exc}") from None

    def _read(self, timeout: float):
        try:
            return self.conn.recv_match(blocking=True, timeout=max(timeout, 0.001))
        except (ConnectionError, OSError) as exc:
            raise LinkError(f"the link {self.url} dropped: {exc.strerror or exc}") from None

    def recv(self, types, timeout: float):
        """Next message of the given type(s) from the vehicle within ``timeout`` wall seconds,
        else None. Every message read on the way updates the vehicle's state."""
        types = {types} if isinstance(types, str) else set(types)
        deadline = time.monotonic() + timeout
        while True:
            now = time.monotonic()
            if now >= deadline:
                return None
            self.heartbeat()
            if now - self._heard > self.config.silence_timeout:
                raise LinkError(f"the vehicle on {self.url} has been silent for "
                                f"{self.config.silence_timeout:g} s; the link is lost")
            msg = self._read(min(0.1, deadline - now))
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            if self.autopilot is not None and msg.get_srcSystem() != self.target_system:
                continue  # another ground station or component on the same link
            self._observe(msg)
            if msg.get_type() in types:
                return msg

    def _observe(self, msg) -> None:
        m = self.mavutil.mavlink
        self._heard = time.monotonic()
        kind = msg.get_type()
        t = getattr(msg, "time_boot_ms", None)
        if t is not None:
            self._tick(int(t))
        if kind == "HEARTBEAT" and msg.type != m.MAV_TYPE_GCS:
            self.armed = bool(msg.base_mode & m.MAV_MODE_FLAG_SAFETY_ARMED)
            self.mode = msg.custom_mode
        elif kind == "STATUSTEXT":
            self.texts.append(msg.text)
        if kind in ("SYS_STATUS", "GLOBAL_POSITION_INT"):
            self._telemetry_wall = time.monotonic()
        if kind == "SYS_STATUS":
            self.sensors = (msg.onboard_control_sensors_present,
                            msg.onboard_control_sensors_health)
        elif kind == "EXTENDED_SYS_STATE":
            self.landed_state = msg.landed_state
        elif kind == "NAMED_VALUE_FLOAT" and msg.name.rstrip("\x00") == "SWING":
            self.swing_reported = True
            self.swing = float(msg.value)
            self.swing_max = max(self.swing_max, self.swing)
        elif kind == "GLOBAL_POSITION_INT":
            row = {"time_boot_ms": msg.time_boot_ms, "lat": msg.lat / 1e7, "lon": msg.lon / 1e7,
                   "alt_rel": msg.relative_alt / 1000.0,
                   "swing_deg": self.swing if self.swing_reported else float("nan")}
            self.last_position = row
            if self.position_sink is not None:
                self.position_sink(row)

    def _tick(self, ms: int) -> None:
        """A report of the vehicle's clock (milliseconds since its boot)."""
        now = time.monotonic()
        if self._last_ms is not None and not self._clock_stale and ms >= self._last_ms:
            self.vehicle_time()
            self._vclock += (ms - self._last_ms) / 1000.0
        elif self._clock_stale:
            self.vehicle_time()  # the wall clock has been standing in until now
        self._last_ms, self._clock_wall, self._clock_stale = ms, now, False
        self.vehicle_ms = ms

    def last_text(self, prefixes: tuple[str, ...] = ()) -> str | None:
        for text in reversed(self.texts):
            if not prefixes or text.startswith(prefixes):
                return text
        return None

    # ----------------------------------------------------------------- the vehicle's clock
    def vehicle_time(self) -> float:
        """Seconds on the vehicle's clock since the link opened: advanced by the vehicle's
        ``time_boot_ms`` reports, and by the wall clock while it reports none (for 3 s)."""
        now = time.monotonic()
        if self._last_ms is None or now - self._clock_wall > 3.0:
            self._clock_stale = True
            self._vclock += now - self._vclock_wall
        self._vclock_wall = now
        return self._vclock

    def wait_vehicle(self, seconds: float) -> None:
        """Let ``seconds`` pass on the vehicle's clock, reading its messages meanwhile."""
        end = self.vehicle_time() + seconds
        while self.vehicle_time() < end:
            self.recv((), 0.05)

    @property
    def answer_timeout(self) -> float:
        """Wall seconds to wait for an answer: ``timeout`` until the link's round trip is
        known, then five times its smoothed round trip (at least 0.2 s, at most ``timeout``),
        so that a lost answer on a fast link costs little vehicle time (ArduPilot disarms
        10 s after arming on the ground, 1 s of wall time at speed-up 10)."""
        if self._rtt is None:
            return self.config.timeout
        return min(self.config.timeout, max(0.2, 5.0 * self._rtt))

    def command(self, command: int, *params: float, retries: int | None = None) -> int:
        """COMMAND_LONG with retries until a COMMAND_ACK; returns the MAV_RESULT."""
        p = list(params) + [0.0] * (7 - len(params))
        for attempt in range((retries if retries is not None else self.config.retries) + 1):
            self.mav.command_long_send(self.target_system, self.target_component, command,
                                       attempt, *p)
            sent = time.monotonic()
            deadline = sent + self.answer_timeout
            while time.monotonic() < deadline:
                ack = self.recv("COMMAND_ACK", deadline - time.monotonic())
                if ack is not None and ack.command == command:
                    if attempt == 0:  # a clean round-trip sample
                        sample = time.monotonic() - sent
                        self._rtt = sample if self._rtt is None else \
                            0.8 * self._rtt + 0.2 * sample
                    if ack.result == self.mavutil.mavlink.MAV_RESULT_IN_PROGRESS:
                        deadline = time.monotonic() + self.config.timeout
                        continue
                    return ack.result
        raise LinkError(f"command {command} got no acknowledgement from the vehicle on "
                        f"{self.url}")

    def read_param(self, name: str, timeout: float | None = None) -> float | None:
        """The vehicle's parameter ``name`` (PARAM_REQUEST_READ), or None if it does not answer
        within ``timeout`` wall seconds (default: two answer time-outs)."""
        wait = 2 * self.answer_timeout if timeout is None else timeout
        for _ in range(2):
            self.mav.param_request_read_send(self.target_system, self.target_component,
                                             name.encode(), -1)
            deadline = time.monotonic() + wait / 2
            while time.monotonic() < deadline:
                msg = self.recv("PARAM_VALUE", deadline - time.monotonic())
                if msg is not None and msg.param_id.rstrip("\x00") == name:
                    return float(msg.param_value)
        return None

    # ----------------------------------------------------------------- telemetry
    def request_streams(self, streams: dict | None = None) -> str:
        self._streams_asked = time.monotonic()
        return self._request_streams(streams)

    def _request_streams(self, streams: dict | None = None) -> str:
        """Ask for each message at its rate with SET_MESSAGE_INTERVAL; where the vehicle refuses
        or ignores that, fall back to REQUEST_DATA_STREAM (all streams). Returns the method
        that worked ("interval" or "data_stream")."""
        m = self.mavutil.mavlink
        refused, answered = [], False
        for msg_id, rate in (streams or self.config.streams).items():
            try:
                result = self.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / rate,
                                      retries=2 if not answered else 1)
                answered = True
            except LinkError:
                result = None
                if not answered:  # the vehicle ignores the command: do not ask again
                    refused = list(streams or self.config.streams)
                    break
            if result != m.MAV_RESULT_ACCEPTED:
                refused.append(msg_id)
        if answered:
            for msg_id, rate in OPTIONAL_STREAMS.items():
                try:
                    self.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, 1e6 / rate, retries=0)
                except LinkError:
                    pass
        if not refused:
            return "interval"
        rate = int(max((streams or self.config.streams).values()))
        for _ in range(3):  # no acknowledgement exists for this one: send it a few times
            self.mav.request_data_stream_send(self.target_system, self.target_component,
                                              m.MAV_DATA_STREAM_ALL, rate, 1)
        return "data_stream"

    def wait_ready(self) -> None:
        """Until the vehicle says its pre-arm checks pass (SYS_STATUS MAV_SYS_STATUS_PREARM_CHECK,
        where it reports that bit), within ``ready_window`` vehicle seconds. A vehicle that
        sends no SYS_STATUS at all (asked again meanwhile) is waited for ``silence_timeout``
        wall seconds; then arming's own back-off decides."""
        end = self.vehicle_time() + self.config.ready_window
        started = time.monotonic()
        while self.vehicle_time() < end:
            if self.sensors is not None:
                present, health = self.sensors
                if not present & PREARM_BIT or health & PREARM_BIT:
                    return
            elif time.monotonic() - started > self.config.silence_timeout:
                return  # a vehicle that sends no SYS_STATUS: arming's back-off will tell
            self.recv("SYS_STATUS", 0.5)
            self.keep_streams()
        said = self.last_text(("PreArm", "Arm"))
        if self.sensors is None:
            said = "no SYS_STATUS came: the vehicle streams no status"
        raise LinkError(f"the vehicle was not ready to arm within {self.config.ready_window:g} s "
                        f"of its clock" + (f" ({said})" if said else ""))

    def keep_streams(self, silence: float = 3.0) -> None:
        """Ask for the streams again when no telemetry has come for ``silence`` wall seconds
        (the requests or the vehicle's first answers lost on a lossy link)."""
        now = time.monotonic()
        if self._streams_asked is None or now - max(self._telemetry_wall,
                                                   self._streams_asked) < silence:
            return
        self.request_streams()


def _signing_now() -> int:
    """MAVLink 2 signing timestamp: 10 microsecond units since 2015-01-01 00:00:00 UTC."""
    return int((time.time() - 1420070400) * 100_000)
