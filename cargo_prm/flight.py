"""Fly a mission over a MAVLink link: ask for telemetry, upload and verify, wait for the vehicle
to be ready, arm, take off, start, follow it to completion; stream the telemetry log as it flies
and draw the flown path against the planned one.

The telemetry CSV is written row by row as the reports arrive (each row flushed), so an
interrupted or failed flight keeps what was flown; it is the one output not written atomically.
"""

from __future__ import annotations

import csv
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cargo_prm.errors import CargoPrmError, InputError
from cargo_prm.missions import ItemKind, Mission
from cargo_prm.missions.mavlink import MAX_ITEMS, mission_to_items
from cargo_prm.outputs import check_writable
from cargo_prm.progress import Progress

LOG_FIELDS = ["time_boot_ms", "lat", "lon", "alt_rel", "swing_deg"]
ON_INTERRUPT = ("leave", "rtl", "land")


class Interrupted(CargoPrmError):
    """Ctrl-C during a flight: the message says what the vehicle is doing now."""

    exit_code = 130


@dataclass
class FlightOptions:
    """How to fly. ``timeout``: wall seconds for the flight after the start; ``on_interrupt``:
    what to command on Ctrl-C ("leave": nothing, "rtl": return to launch, "land": land here)."""

    timeout: float = 600.0
    progress: bool | Progress = True  # a Progress (e.g. from --quiet), or on/off on stderr
    on_interrupt: str = "leave"
    signing_key: bytes | None = None
    setup_signing: bool = False  # send the key to the vehicle first (SETUP_SIGNING)
    connect_timeout: float = 10.0  # wall s for the connection and the first heartbeat


def check_mission(mission: Mission, home_item: bool = True) -> list[dict]:
    """The mission's MAVLink items; refuses one that MAVLink cannot carry."""
    count = len(mission.items) + (1 if home_item else 0)
    if count > MAX_ITEMS:
        raise InputError(f"the mission has {len(mission.items)} items; a MAVLink mission holds "
                         f"at most {MAX_ITEMS} (MISSION_COUNT is 16-bit); split it or thin its "
                         "waypoints")
    return mission_to_items(mission, home_item=home_item)


class TelemetryLog:
    """The CSV log, one flushed row per position report."""

    def __init__(self, path: Path | None) -> None:
        self.rows: list[dict] = []
        self._file = None
        if path is not None:
            self._file = open(path, "w", newline="", encoding="utf-8")  # noqa: SIM115
            self._writer = csv.DictWriter(self._file, fieldnames=LOG_FIELDS)
            self._writer.writeheader()
            self._file.flush()

    def add(self, row: dict) -> None:
        if row["lat"] == 0.0 and row["lon"] == 0.0:
            return  # no position fix yet
        self.rows.append(row)
        if self._file is not None:
            self._writer.writerow({k: ("" if row[k] != row[k] else row[k]) for k in LOG_FIELDS})
            self._file.flush()

    def close(self) -> None:
        if self._file is not None:
            self._file.close()


def fly_mission(url: str, mission: Mission, log_path: Path | None = None,
                plot_path: Path | None = None, timeout: float = 600.0,
                progress: bool | Progress = True, options: FlightOptions | None = None,
                buildings=None) -> dict:
    """Fly ``mission`` on the vehicle at ``url``; returns a summary (wall and vehicle times in
    seconds, distance in metres, swing in degrees). Output paths are checked before the link
    is opened. ``buildings``: drawn under the track in the picture (urban.plot.SceneBuildings).
    A mission with a geofence uploads it after the mission (where the vehicle offers fences)."""
    from cargo_prm.link import COPTER_MODES, Link, LinkConfig

    opts = options or FlightOptions(timeout=timeout, progress=progress)
    check_mission(mission)  # the larger form (with home item): refuse before connecting
    if log_path is not None:
        if Path(log_path).suffix.lower() != ".csv":
            raise InputError(f"telemetry log {log_path} must end in .csv")
        check_writable(log_path, "telemetry log")
    if plot_path is not None:
        from cargo_prm.plotting import check_png_target

        check_writable(check_png_target(plot_path), "plot")
    link = Link(url, LinkConfig(heartbeat_timeout=opts.connect_timeout),
                signing_key=opts.signing_key,
                send_key=opts.setup_signing and opts.signing_key is not None)
    log = TelemetryLog(None)
    summary: dict = {}
    try:
        link.wait_heartbeat()
        if opts.setup_signing and opts.signing_key is not None:
            link.send_signing_key()
        summary["streams"] = link.request_streams()
        ardupilot = link.ardupilot
        items = check_mission(mission, home_item=ardupilot)
        t0 = time.monotonic()
        link.upload_mission(items)
        upload_s = time.monotonic() - t0
        fence = link.upload_fence(mission.fence) if mission.fence is not None else None
        takeoff = next((it.alt for it in mission.items if it.kind is ItemKind.TAKEOFF), 10.0)
        link.wait_ready()
        log = TelemetryLog(log_path)  # from the arming on: what was flown
        link.position_sink = log.add
        t_arm = time.monotonic()
        refusals = link.arm_and_takeoff(takeoff)
        link.start_mission()
        arm_s = time.monotonic() - t_arm
        reporter = opts.progress if isinstance(opts.progress, Progress) else \
            Progress(quiet=not opts.progress)
        task, show = _flight_progress(reporter, mission, ardupilot, lambda: link.swing_reported)
        t1 = time.monotonic()
        v1 = link.vehicle_time()
        try:
            with task:
                state = link.monitor(opts.timeout, on_update=show, last_seq=len(items) - 1)
        except KeyboardInterrupt:
            raise Interrupted(_interrupt(link, opts.on_interrupt, COPTER_MODES)) from None
        flight_s = time.monotonic() - t1
        flight_vehicle_s = link.vehicle_time() - v1
    finally:
        log.close()
        link.conn.close()
    flown = _enu_track(log.rows, mission.home)
    summary.update({
        "upload_s": upload_s,
        "arm_takeoff_s": arm_s,
        "arm_refusals": refusals,
        "fence_uploaded": fence,
        "flight_wall_s": flight_s,
        "flight_vehicle_s": flight_vehicle_s,
        "items": len(mission.items),
        "reached": len(state["reached"]),
        "completion": state["completion"],
        "distance_m": float(np.linalg.norm(np.diff(flown, axis=0), axis=1).sum())
        if len(flown) > 1 else 0.0,
        "max_swing_deg": float(state["swing_max"]) if link.swing_reported else None,
        "failsafe": state.get("failsafe"),
    })
    if plot_path is not None:
        from cargo_prm.flight_plot import plot_flight  # the picture has its own module

        plot_flight(plot_path, mission, flown, log.rows, buildings=buildings)
    return summary


SUMMARY_ROWS = [  # key, label, format
    ("items", "mission items", "{}"),
    ("reached", "items reached (reports)", "{}"),
    ("completion", "completion", "{}"),
    ("upload_s", "upload + verify", "{:.2f} s"),
    ("arm_takeoff_s", "ready, arm, take-off", "{:.1f} s"),
    ("arm_refusals", "arming refusals", "{}"),
    ("flight_wall_s", "flight (wall clock)", "{:.1f} s"),
    ("flight_vehicle_s", "flight (vehicle clock)", "{:.1f} s"),
    ("distance_m", "distance flown", "{:.1f} m"),
    ("max_swing_deg", "largest load swing", "{:.2f} deg"),  # None: not reported
    ("swing_violations", "swing bound violations", "{}"),
    ("failsafe", "failsafe", "{}"),
    ("streams", "telemetry requested by", "{}"),
]


def format_summary(summary: dict) -> str:
    """The flight summary as an aligned two-column table."""
    lines = []
    width = max(len(label) for _, label, _ in SUMMARY_ROWS)
    for key, label, fmt in SUMMARY_ROWS:
        if key not in summary:
            continue
        value = summary[key]
        if value is None:
            text = "not reported by the vehicle" if key == "max_swing_deg" else "none"
        else:
            text = fmt.format(value)
        lines.append(f"{label:<{width}}  {text}")
    return "\n".join(lines)


def _interrupt(link, action: str, modes: dict) -> str:
    """Do what ``--on-interrupt`` asks and say what the vehicle does now."""
    m = link.mavutil.mavlink
    try:
        if action in ("rtl", "land"):
            mode, command, does = {
                "rtl": ("RTL", m.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                        "returns to launch and lands there"),
                "land": ("LAND", m.MAV_CMD_NAV_LAND, "lands where it is"),
            }[action]
            if link.ardupilot:
                link.set_mode(modes[mode])
            else:
                link.command(command)
            return f"interrupted: sent {mode}; the vehicle {does}"
    except (CargoPrmError, OSError) as exc:
        return (f"interrupted, and the {action.upper()} command failed ({exc}); the vehicle is "
                "still flying in AUTO: take over with another ground station")
    return "interrupted: the vehicle is still flying in AUTO; " + _failsafe_says(link) + \
        "; use --on-interrupt rtl or land to bring it back"


GCS_FAILSAFE = {  # ArduCopter's FS_GCS_ENABLE values
    0: None, 1: "returns to launch", 2: "carries on with its mission",
    3: "returns to launch (SmartRTL)", 4: "returns to launch (SmartRTL) or lands",
    5: "lands where it is", 6: "lands by its mission's landing sequence or returns to launch",
    7: "brakes or lands",
}


def _failsafe_says(link) -> str:
    """What the vehicle will do without our heartbeats, from its FS_GCS_* parameters."""
    enable = link.read_param("FS_GCS_ENABLE")
    if enable is None:
        return ("it will finish the mission on its own unless its ground-station failsafe acts "
                "(its parameters did not answer)")
    what = GCS_FAILSAFE.get(int(enable), f"does failsafe action {int(enable)}")
    if what is None:
        return ("its ground-station failsafe is off (FS_GCS_ENABLE 0): it will finish the "
                "mission on its own")
    after = link.read_param("FS_GCS_TIMEOUT")
    when = f"{after:g} s" if after is not None else "a few seconds"
    return f"without our heartbeats, after {when} its ground-station failsafe {what}"


def _flight_progress(progress: Progress, mission: Mission, ardupilot: bool,
                     link_swing=lambda: True):
    """A progress stage over the mission's items and the ``on_update(state, row)`` callback
    that feeds it: on a terminal a bar, elsewhere a plain line every few seconds (never
    carriage returns), nothing when quiet. The note gives the distance to the next item and
    the altitude (metres, ENU from home) and the swing (degrees) where the vehicle reports it."""
    enu_plan = mission.to_enu()
    home = mission.home
    task = progress.task("flying", total=len(mission.items), unit="items")

    def show(state, row):
        import pymap3d

        e, n, u = pymap3d.geodetic2enu(row["lat"], row["lon"], home.alt_amsl + row["alt_rel"],
                                       home.lat, home.lon, home.alt_amsl)
        cur = max(int(state.get("current", 1)) - (1 if ardupilot else 0), 0)
        nxt = enu_plan[min(cur, len(enu_plan) - 1)]
        dist = float(np.linalg.norm(nxt - np.array([e, n, u])))
        done = min(cur, len(mission.items))
        note = f"next {dist:.1f} m, alt {row['alt_rel']:.1f} m" + (
            f", swing {state['swing']:.1f} deg" if link_swing() else "")
        task.update(max(done - task.done, 0), note=note)

    return task, show


def _enu_track(log: list[dict], home) -> np.ndarray:
    if not log:
        return np.empty((0, 3))
    import pymap3d

    lat = np.array([r["lat"] for r in log])
    lon = np.array([r["lon"] for r in log])
    alt = np.array([r["alt_rel"] for r in log]) + home.alt_amsl
    e, n, u = pymap3d.geodetic2enu(lat, lon, alt, home.lat, home.lon, home.alt_amsl)
    return np.column_stack([e, n, u])
