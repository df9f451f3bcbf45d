"""Fly a mission over a MAVLink link: upload, verify, arm, take off, start, monitor; write the
telemetry log and a picture of the flown path against the planned one."""

from __future__ import annotations

import csv
import io
import sys
import time
from pathlib import Path

import numpy as np

from cargo_prm.atomic import write_text_atomic
from cargo_prm.missions import ItemKind, Mission
from cargo_prm.missions.mavlink import mission_to_items


def fly_mission(url: str, mission: Mission, log_path: Path | None = None,
                plot_path: Path | None = None, timeout: float = 600.0,
                progress: bool = True, buildings=None) -> dict:
    from cargo_prm.link import Link

    link = Link(url)
    try:
        link.wait_heartbeat()
        ardupilot = link.autopilot == link.mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        items = mission_to_items(mission, home_item=ardupilot)
        t0 = time.monotonic()
        link.upload_mission(items)
        upload_s = time.monotonic() - t0
        fence = link.upload_fence(mission.fence) if mission.fence is not None else None
        takeoff = next((it.alt for it in mission.items if it.kind is ItemKind.TAKEOFF), 10.0)
        if ardupilot:
            link.set_mode(4)  # GUIDED: take off, then AUTO
        link.arm()
        if ardupilot:
            link.takeoff(takeoff)
        link.start_mission()
        enu_plan = mission.to_enu()
        home = mission.home

        shown = [0.0]

        def show(state, row):
            if not progress or time.monotonic() - shown[0] < 0.5:
                return
            shown[0] = time.monotonic()
            import pymap3d

            e, n, u = pymap3d.geodetic2enu(row["lat"], row["lon"], home.alt_amsl + row["alt_rel"],
                                           home.lat, home.lon, home.alt_amsl)
            cur = max(int(state.get("current", 1)) - (1 if ardupilot else 0), 0)
            nxt = enu_plan[min(cur, len(enu_plan) - 1)]
            dist = float(np.linalg.norm(nxt - np.array([e, n, u])))
            done = len(state["reached"])
            bar = "#" * int(20 * done / max(len(mission.items), 1))
            sys.stderr.write(f"\r[{bar:<20}] item {cur + 1}/{len(mission.items)}  next "
                             f"{dist:7.1f} m  swing {state.get('swing', 0.0):4.1f} deg  ")
            sys.stderr.flush()

        t1 = time.monotonic()
        state = link.monitor(timeout, on_update=show, last_seq=len(items) - 1)
        if progress:
            sys.stderr.write("\n")
        flight_s = time.monotonic() - t1
    finally:
        link.conn.close()
    log = state["log"]
    flown = _enu_track(log, home)
    summary = {
        "upload_s": upload_s,
        "fence_uploaded": fence,
        "flight_wall_s": flight_s,
        "items": len(mission.items),
        "reached": len(state["reached"]),
        "distance_m": float(np.linalg.norm(np.diff(flown, axis=0), axis=1).sum())
        if len(flown) > 1 else 0.0,
        "sim_time_s": (log[-1]["time_boot_ms"] - log[0]["time_boot_ms"]) / 1000 if log else 0.0,
        "max_swing_deg": float(state["swing_max"]),
        "failsafe": state.get("failsafe"),
    }
    if log_path is not None:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(log[0]) if log else ["time_boot_ms"])
        writer.writeheader()
        writer.writerows(log)
        write_text_atomic(log_path, buffer.getvalue())
    if plot_path is not None:
        from cargo_prm.flight_plot import plot_flight  # the picture has its own module

        plot_flight(plot_path, mission, flown, log, buildings=buildings)
    return summary


def _enu_track(log: list[dict], home) -> np.ndarray:
    if not log:
        return np.empty((0, 3))
    import pymap3d

    lat = np.array([r["lat"] for r in log])
    lon = np.array([r["lon"] for r in log])
    alt = np.array([r["alt_rel"] for r in log]) + home.alt_amsl
    e, n, u = pymap3d.geodetic2enu(lat, lon, alt, home.lat, home.lon, home.alt_amsl)
    return np.column_stack([e, n, u])
