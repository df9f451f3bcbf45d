"""The conformance scenarios: each runs the same way against our SITL and ArduCopter SITL and
asserts what a ground station sees on the wire. Waits are on the vehicle's clock (the link's
``vehicle_time``), so they hold at any speed-up. Each returns a few measured facts."""

from __future__ import annotations

import asyncio
import math
import queue
import re
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from tests.conformance.vehicles import Vehicle

MODES = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9}


def mission_for(home, finish: str = "land"):
    """Take-off to 10 m, two waypoints at 12.3456 m (a centimetre-storage check), a 2.5 s hold
    (whole seconds on ArduPilot), land 50 m east of home: along the street of downtown's
    default start, free of buildings."""
    from cargo_prm.missions import mission_from_enu_path

    path = np.array([[0.0, 0.0, 10.0], [30.0, 0.0, 12.3456], [50.0, 0.0, 12.3456]])
    return mission_from_enu_path(path, home, hold_s=2.5, finish=finish)


def connect(v: Vehicle, url: str | None = None, **kw):
    from cargo_prm.link import Link

    link = Link(url or v.url, **kw)
    link.wait_heartbeat()
    return link


def wait_for(link, predicate, vehicle_s: float, what: str):
    """Read the link until ``predicate()`` holds, at most ``vehicle_s`` on the vehicle's clock."""
    end = link.vehicle_time() + vehicle_s
    while link.vehicle_time() < end:
        if predicate():
            return
        link.recv((), 0.05)
    raise AssertionError(f"{what} not within {vehicle_s:g} s of the vehicle's clock "
                         f"(last text: {link.last_text()!r})")


def horizontal_from_home(link, home) -> float:
    import pymap3d

    p = link.last_position
    e, n, _ = pymap3d.geodetic2enu(p["lat"], p["lon"], home[2], *home)
    return float(math.hypot(e, n))


# ----------------------------------------------------------------------------- scenarios
def upload_verify_download(v: Vehicle, workdir: Path) -> dict:
    """No telemetry until asked; upload (through the boot-time NO_SPACE), verify, download:
    item 0 is the vehicle's home, altitudes in whole centimetres, holds in whole seconds."""
    from cargo_prm.missions.mavlink import mission_to_items

    link = connect(v)
    try:
        assert link.recv("GLOBAL_POSITION_INT", 1.5) is None, "streams before being asked"
        assert link.request_streams() == "interval"
        assert link.recv("GLOBAL_POSITION_INT", 3.0) is not None, "no position when asked"
        status = link.recv("SYS_STATUS", 3.0)
        assert status is not None, "no SYS_STATUS when asked"
        geofence = link.mavutil.mavlink.MAV_SYS_STATUS_GEOFENCE
        assert not status.onboard_control_sensors_enabled & geofence, "a fence claimed enabled"
        assert status.onboard_control_sensors_present & 0x20, "no GPS among the sensors"
        items = mission_to_items(mission_for(v.home))
        t0 = time.monotonic()
        link.upload_mission(items)  # verify=True: downloads and compares as a GCS must
        upload_s = time.monotonic() - t0
        link.wait_ready()
        back = link.download_mission()
        assert len(back) == len(items)
        assert abs(back[0]["x"] / 1e7 - v.home[0]) < 1e-5 and \
            abs(back[0]["y"] / 1e7 - v.home[1]) < 1e-5, f"item 0 is not home: {back[0]}"
        for sent, got in zip(items[1:], back[1:], strict=True):
            assert got["command"] == sent["command"] and got["x"] == sent["x"]
            assert abs(got["z"] - math.trunc(sent["z"] * 100) / 100) < 1e-4, (sent, got)
        hold = next(b for b in back if b["command"] == 19)
        assert hold["params"][0] == 2.0, hold
        return {"upload_s": upload_s, "items": len(items)}
    finally:
        link.conn.close()


def arming(v: Vehicle, workdir: Path) -> dict:
    """Refused before the estimate is ready and in LAND (FAILED, with a PreArm/Arm text);
    accepted in GUIDED and LOITER without a mission; disarms itself on the ground."""
    link = connect(v)
    m = link.mavutil.mavlink
    try:
        early = link.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # at once, still booting
        assert early == m.MAV_RESULT_FAILED, f"armed at boot (MAV_RESULT {early})"
        link.request_streams()
        wait_for(link, lambda: link.last_text(("PreArm", "Arm")) is not None, 5.0,
                 "a PreArm/Arm text")
        link.wait_ready()
        link.set_mode(MODES["LAND"], window=30.0)
        in_land = link.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert in_land == m.MAV_RESULT_FAILED, f"armed in LAND (MAV_RESULT {in_land})"
        link.set_mode(MODES["GUIDED"], window=30.0)
        link.arm(window=60.0)
        armed_at = link.vehicle_time()
        wait_for(link, lambda: link.recv("HEARTBEAT", 0.2) is not None and not link.armed, 30.0,
                 "the auto-disarm on the ground")
        disarm_after = link.vehicle_time() - armed_at
        assert 5.0 <= disarm_after <= 20.0, disarm_after
        link.set_mode(MODES["LOITER"], window=30.0)
        link.arm(window=30.0)
        assert link.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 0) == m.MAV_RESULT_ACCEPTED
        return {"auto_disarm_s": disarm_after}
    finally:
        link.conn.close()


def guided_takeoff(v: Vehicle, workdir: Path) -> dict:
    """GUIDED take-off to 10 m (it climbs; no crash at the default home), then LAND."""
    link = connect(v)
    try:
        link.request_streams()
        link.wait_ready()
        refusals = link.arm_and_takeoff(10.0)
        wait_for(link, lambda: link.last_position["alt_rel"] >= 9.0, 40.0, "a climb to 9 m")
        link.set_mode(MODES["LAND"])
        wait_for(link, lambda: not link.armed, 90.0, "landing and disarming")
        assert link.last_position["alt_rel"] < 1.0
        return {"arm_refusals": refusals}
    finally:
        link.conn.close()


def _fly(v: Vehicle, workdir: Path, url: str | None = None, finish: str = "land") -> dict:
    from cargo_prm.flight import fly_mission

    mission = mission_for(v.home, finish)
    log, plot = workdir / "telemetry.csv", workdir / "flight.png"
    summary = fly_mission(url or v.url, mission, log, plot, timeout=240.0, progress=False)
    assert summary["completion"] in ("last item reached", "the vehicle says complete",
                                     "landed after the last item started",
                                     "disarmed after the last item started"), summary
    rows = log.read_text().splitlines()
    assert rows[0] == "time_boot_ms,lat,lon,alt_rel,swing_deg" and len(rows) > 20
    last = [float(x) if x else float("nan") for x in rows[-1].split(",")]
    goal = mission.items[-1] if finish == "land" else mission.home
    import pymap3d

    e, n, _ = pymap3d.geodetic2enu(last[1], last[2], v.home[2], goal.lat, goal.lon, v.home[2])
    assert math.hypot(e, n) < 3.0 and last[3] < 1.0, (e, n, last)
    assert plot.read_bytes()[:4] == b"\x89PNG"
    return {k: summary[k] for k in ("upload_s", "flight_wall_s", "flight_vehicle_s",
                                    "completion", "reached")}


def auto_to_completion(v: Vehicle, workdir: Path) -> dict:
    """The client's whole flow (``fly_mission``): AUTO to the end, landed at the goal."""
    return _fly(v, workdir)


def auto_ending_in_rtl(v: Vehicle, workdir: Path) -> dict:
    """A mission whose last item is RETURN_TO_LAUNCH: complete once landed back home."""
    return _fly(v, workdir, finish="rtl")


def rtl(v: Vehicle, workdir: Path) -> dict:
    """In AUTO past the first waypoint, RTL: back home, landed and disarmed."""
    from cargo_prm.missions.mavlink import mission_to_items

    link = connect(v)
    try:
        link.request_streams()
        link.upload_mission(mission_to_items(mission_for(v.home)))
        link.wait_ready()
        link.arm_and_takeoff(10.0)
        link.start_mission()
        wait_for(link, lambda: horizontal_from_home(link, v.home) > 15.0, 60.0,
                 "15 m out on the mission")
        link.set_mode(MODES["RTL"])
        wait_for(link, lambda: not link.armed, 180.0, "return, landing and disarm")
        away = horizontal_from_home(link, v.home)
        assert away < 3.0 and link.last_position["alt_rel"] < 1.0, away
        return {"landed_from_home_m": away}
    finally:
        link.conn.close()


def lossy_link(v: Vehicle, workdir: Path) -> dict:
    """The whole flight through a UDP relay that drops 20% of the datagrams each way and
    duplicates 10%."""
    proxy = v.proxy
    deadline = time.monotonic() + 15
    while proxy.vehicle is None and time.monotonic() < deadline:
        time.sleep(0.05)  # until the vehicle has sent its first datagram to the relay
    assert proxy.vehicle is not None, "the vehicle sends nothing on UDP"
    result = _fly(v, workdir, url=f"udpout:127.0.0.1:{proxy.port}")
    result["dropped"] = proxy.counts["dropped"]
    assert proxy.counts["dropped"] > 0.1 * (proxy.counts["dropped"] + proxy.counts["passed"])
    return result


def mavsdk_ground_station(v: Vehicle, workdir: Path) -> dict:
    """MAVSDK (C++, written by others) as the ground station: MissionRaw upload (waiting through
    the boot-time NO_SPACE) and download, Action arm (through pre-arm refusals), take-off to
    10 m, land."""
    from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
    from mavsdk.asyncio.plugins.action.action import ActionAsync
    from mavsdk.asyncio.plugins.mission_raw.mission_raw import MissionRawAsync
    from mavsdk.asyncio.plugins.telemetry.telemetry import TelemetryAsync
    from mavsdk.plugins.mission_raw import MissionItem, MissionRawError

    from cargo_prm.missions.mavlink import mission_to_items

    raw = mission_to_items(mission_for(v.home))
    port = v.url.rsplit(":", 1)[1]
    result: dict = {}

    async def fly():
        config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
        async with Mavsdk(config) as mavsdk:
            await mavsdk.add_any_connection(f"tcpout://127.0.0.1:{port}")
            system = await mavsdk.first_autopilot(timeout_s=20.0)
            assert system is not None, "MAVSDK found no autopilot"
            missions, action = MissionRawAsync(system), ActionAsync(system)
            telemetry = TelemetryAsync(system)
            await telemetry.set_rate_position(5.0)  # Copter streams nothing until asked
            items = [MissionItem(seq=i["seq"], frame=i["frame"], command=i["command"],
                                 current=int(i["seq"] == 1), autocontinue=1,
                                 param1=i["params"][0], param2=i["params"][1],
                                 param3=i["params"][2], param4=i["params"][3], x=i["x"],
                                 y=i["y"], z=i["z"], mission_type=0) for i in raw]
            end = time.monotonic() + 60 / v.speedup * 10
            while True:
                try:
                    await missions.upload_mission(items)
                    break
                except MissionRawError as exc:
                    if exc.result.name != "TOO_MANY_MISSION_ITEMS" or time.monotonic() > end:
                        raise
                    result["not_ready"] = result.get("not_ready", 0) + 1
                    await asyncio.sleep(0.2)
            result["downloaded"] = len(await missions.download_mission())
            await action.set_takeoff_altitude(10.0)
            refusals = 0
            while True:  # a Copter arms in STABILIZE before GUIDED has a position: retry both
                try:
                    await action.arm()
                    await action.takeoff()
                    break
                except Exception:  # ActionError: pre-arm checks or "requires position"
                    refusals += 1
                    if time.monotonic() > end:
                        raise
                    await asyncio.sleep(0.3)
            result["arm_takeoff_refusals"] = refusals
            climb_end = time.monotonic() + 60 / v.speedup
            while time.monotonic() < climb_end:
                pos = await telemetry.position()
                if pos.relative_altitude_m >= 8.0:
                    result["climbed_m"] = pos.relative_altitude_m
                    break
                await asyncio.sleep(0.1)
            await action.land()
            land_end = time.monotonic() + 120 / v.speedup
            while time.monotonic() < land_end:
                if not await telemetry.armed():
                    result["disarmed"] = True
                    break
                await asyncio.sleep(0.1)

    asyncio.run(fly())
    assert result.get("downloaded") == len(raw), result
    said = f", vehicle events {v.autopilot.events[-6:]}" if v.autopilot is not None else ""
    assert result.get("climbed_m", 0.0) >= 8.0, f"MAVSDK's take-off did not climb: {result}{said}"
    assert result.get("disarmed"), f"MAVSDK's land did not end disarmed: {result}"
    return result


def mavproxy_ground_station(v: Vehicle, workdir: Path) -> dict:
    """MAVProxy as the ground station: its parameter fetch completes (MAVFTP or, refused,
    PARAM_REQUEST_LIST), it loads our exported .waypoints into the vehicle and lists it back;
    then our client reads the same mission from the vehicle."""
    import shutil

    from cargo_prm.missions import read_mission, write_mission
    from cargo_prm.missions.mavlink import mission_to_items

    exe = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")
    if not Path(exe).exists():
        raise AssertionError("mavproxy.py is not installed (pip install MAVProxy, dev extra)")
    mission = mission_for(v.home)
    wpl = workdir / "mission.waypoints"
    write_mission(wpl, mission)
    proc = subprocess.Popen([sys.executable, exe, "--master", v.url, "--nowait",
                             "--state-basedir", str(workdir)], cwd=workdir,
                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, bufsize=1)
    lines: queue.Queue[str] = queue.Queue()
    seen: list[str] = []
    threading.Thread(target=lambda: [lines.put(ln) for ln in proc.stdout], daemon=True).start()

    def expect(pattern: str, wall_s: float):
        end = time.monotonic() + wall_s
        while time.monotonic() < end:
            try:
                line = lines.get(timeout=0.2)
            except queue.Empty:
                continue
            seen.append(line.rstrip())
            found = re.search(pattern, line)
            if found:
                return found
        return None

    def send(command: str):
        proc.stdin.write(command + "\n")
        proc.stdin.flush()

    result: dict = {}
    try:
        t0 = time.monotonic()
        # A hang guard, not a speed claim: 90 s (3x the old 30 s bound) cannot flake on a
        # loaded machine; the fetch time is recorded in the result, not asserted.
        got = expect(r"Received (\d+) parameters", 90.0)
        assert got, f"MAVProxy fetched no parameters in 90 s: {seen[-8:]}"
        result["params"], result["param_fetch_s"] = int(got.group(1)), time.monotonic() - t0
        send("param show WPNAV_SPEED")
        speed = expect(r"WPNAV_SPEED\s+([-\d.]+)", 10.0)
        assert speed and float(speed.group(1)) > 0, seen[-8:]
        result["WPNAV_SPEED"] = float(speed.group(1))
        for _ in range(10):  # the vehicle may still be refusing missions (boot)
            send(f"wp load {wpl}")
            if expect(r"Sent all \d+ waypoints|Loaded \d+ waypoints", 5.0) and \
                    expect(r"Sent all \d+ waypoints", 5.0):
                break
        else:
            raise AssertionError(f"MAVProxy did not load the mission: {seen[-8:]}")
        send("wp list")
        listed = expect(r"Saved (\d+) waypoints", 20.0)
        assert listed and int(listed.group(1)) == len(mission.items) + 1, seen[-8:]
    finally:
        proc.terminate()  # MAVProxy's own "exit" can take long to unload its modules
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    link = connect(v)
    try:
        back = link.download_mission()
        sent = mission_to_items(read_mission(wpl))
        assert len(back) == len(sent), (len(back), len(sent))
        for a, b in zip(sent[1:], back[1:], strict=True):  # MAVProxy rounds degrees its way
            assert a["command"] == b["command"], (a, b)
            assert abs(a["x"] - b["x"]) <= 1 and abs(a["y"] - b["y"]) <= 1, (a, b)
            assert abs(a["z"] - b["z"]) < 0.011, (a, b)
    finally:
        link.conn.close()
    return result


def signed_flight(v: Vehicle, workdir: Path) -> dict:
    """MAVLink 2 signing: the client gives the vehicle a key (SETUP_SIGNING), flies the mission
    signed (refusing unsigned messages); afterwards a keyless ground station's command gets no
    answer."""
    import os

    from cargo_prm.flight import FlightOptions, fly_mission
    from cargo_prm.link import LinkError

    key = os.urandom(32)
    options = FlightOptions(timeout=240.0, progress=False, signing_key=key, setup_signing=True)
    summary = fly_mission(v.second_url, mission_for(v.home), workdir / "t.csv", None,
                          options=options)
    assert summary["completion"].startswith(("landed", "disarmed", "last")), summary
    keyless = connect(v, v.second_url)
    m = keyless.mavutil.mavlink
    try:
        try:
            result = keyless.command(m.MAV_CMD_COMPONENT_ARM_DISARM, 1, retries=2)
        except LinkError:
            result = None
        assert result is None, f"an unsigned command was answered (MAV_RESULT {result})"
    finally:
        keyless.conn.close()
    if v.autopilot is not None:
        assert v.autopilot.signing_counts()["unsigned"] >= 3
    return {"flight_wall_s": summary["flight_wall_s"]}


def cli_flies_demo_waypoints(v: Vehicle, workdir: Path) -> dict:
    """The demo's exported ``.waypoints`` (planned downtown as ``cargo-prm demo`` does), flown
    by the command line: ``cargo-prm fly --link URL --mission FILE``; completion, the telemetry
    CSV and the picture are checked."""
    from cargo_prm.missions import read_mission, write_mission
    from tests.conformance.vehicles import ROOT
    from urban.fly_cli import plan_mission

    mission = plan_mission(None, None, None, hold=5.0)  # what demo plans and exports
    wpl, log, plot = workdir / "mission.waypoints", workdir / "t.csv", workdir / "f.png"
    write_mission(wpl, mission)
    home = read_mission(wpl).home
    assert abs(home.lat - v.home[0]) < 1e-6 and abs(home.lon - v.home[1]) < 1e-6  # same home
    proc = subprocess.run([sys.executable, "-m", "cargo_prm.cli", "fly", "--link", v.url,
                           "--mission", str(wpl), "--log", str(log), "--plot", str(plot),
                           "--json", "--timeout", "400", "--connect-timeout", "30"],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, (proc.returncode, proc.stderr[-1500:])
    import json

    summary = json.loads(proc.stdout.split("\nwrote ")[0])
    assert summary["completion"] in ("last item reached", "the vehicle says complete",
                                     "landed after the last item started",
                                     "disarmed after the last item started"), summary
    assert summary["items"] == len(mission.items)
    assert proc.stdout.rstrip().endswith(f"wrote     {log}, {plot}")
    assert "\r" not in proc.stderr  # progress off a terminal: plain lines
    rows = log.read_text().splitlines()
    assert rows[0] == "time_boot_ms,lat,lon,alt_rel,swing_deg" and len(rows) > 50
    last = [float(x) if x else float("nan") for x in rows[-1].split(",")]
    peak = max(float(r.split(",")[3]) for r in rows[1:])
    goal = mission.items[-1]
    import pymap3d

    e, n, _ = pymap3d.geodetic2enu(last[1], last[2], v.home[2], goal.lat, goal.lon, v.home[2])
    assert math.hypot(e, n) < 5.0 and last[3] < 1.5 and peak > 10.0, (e, n, last, peak)
    assert plot.read_bytes()[:4] == b"\x89PNG" and plot.stat().st_size > 20_000
    return {k: summary[k] for k in ("items", "completion", "flight_wall_s", "flight_vehicle_s",
                                    "distance_m", "max_swing_deg")}


SCENARIOS = {f.__name__: f for f in (upload_verify_download, arming, guided_takeoff,
                                      auto_to_completion, auto_ending_in_rtl, rtl, lossy_link,
                                      mavsdk_ground_station, mavproxy_ground_station,
                                      signed_flight)}
SLOW_SCENARIOS = {f.__name__: f for f in (cli_flies_demo_waypoints,)}  # @pytest.mark.slow
NEEDS_UDP = {"lossy_link"}
NEEDS_SECOND_PORT = {"signed_flight"}
