"""``cargo-prm sitl`` / ``fly`` / ``demo`` from the command line, a lossy link, and bad input."""

import json
import socket
import threading
import time

import numpy as np
import pytest

import sitl  # noqa: F401
from cargo_prm.link import Link
from cargo_prm.missions import mission_from_enu_path, write_mission
from cargo_prm.missions.mavlink import mission_to_items
from sitl.autopilot import Autopilot, SitlConfig
from tests.cli_helpers import run
from tests.lossy_link import LossyProxy
from tests.sitl_helpers import free_port, serve

HOME = (47.3769, 8.5417, 408.0)


def test_fly_a_mission_file_through_the_cli(tmp_path, capsys):
    port = free_port()
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", SitlConfig(home=HOME, speedup=20.0))
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()
    mission = mission_from_enu_path(np.array([[0, 0, 10.0], [20, 5, 10.0]]), HOME)
    write_mission(tmp_path / "m.kml", mission)
    try:
        code, out, err = run(capsys, "fly", "--link", f"tcp:127.0.0.1:{port}", "--mission",
                             str(tmp_path / "m.kml"), "--log", str(tmp_path / "t.csv"),
                             "--plot", str(tmp_path / "f.png"), "--timeout", "90", "--json")
    finally:
        stop.set()
        thread.join(timeout=5)
        ap.conn.close()
    assert code == 0, err
    summary = json.loads(out[:out.rindex("}") + 1])
    # take-off and waypoint reached; the final LAND ends with a landing and a mission reset
    assert summary["reached"] == 2 and summary["items"] == 3
    assert summary["completion"] in ("landed after the last item started",
                                     "disarmed after the last item started")
    assert (tmp_path / "t.csv").read_text().startswith("time_boot_ms,lat,lon,alt_rel,swing_deg")
    assert (tmp_path / "f.png").read_bytes()[:4] == b"\x89PNG"


def test_upload_and_flight_survive_20_percent_loss_and_duplicates():
    vport = free_port(socket.SOCK_DGRAM)
    ap = Autopilot(f"udpin:127.0.0.1:{vport}", SitlConfig(home=HOME, speedup=20.0,
                                                          gcs_timeout_s=10.0))
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()
    proxy = LossyProxy(vport)
    link = Link(f"udpout:127.0.0.1:{proxy.port}")
    try:
        link.heartbeat()
        link._last_hb = 0.0
        deadline = time.monotonic() + 10
        while ap.last_gcs == 0.0 and time.monotonic() < deadline:
            link._last_hb = 0.0
            link.heartbeat()
            time.sleep(0.2)
        link.wait_heartbeat()
        link.request_streams()
        path = np.array([[0, 0, 10.0], [15, 0, 10.0], [15, 10, 12.0], [0, 10, 12.0]])
        mission = mission_from_enu_path(path, HOME)
        items = mission_to_items(mission)
        link.upload_mission(items)  # verified by download through the same lossy relay
        assert len(ap.store.lists[0]) == len(items)
        link.set_mode(4, window=30.0)
        link.arm()
        link.takeoff(10.0)
        link.start_mission()
        state = link.monitor(120.0)
        assert state["complete"] and state["landed"], ap.events[-5:]
    finally:
        stop.set()
        thread.join(timeout=5)
        proxy.close()
        ap.conn.close()
        link.conn.close()


@pytest.mark.parametrize("argv,code,message", [
    (["fly", "--link", "http://example", "--mission", "m.plan"], 2, "not one pymavlink"),
    (["fly", "--link", "tcp:127.0.0.1:{closed}", "--mission", "{mission}",
      "--connect-timeout", "1.5"], 1, "cannot open link tcp:127.0.0.1:"),
    (["fly", "--link", "tcp:127.0.0.1:{closed}", "--mission", "{mission}", "--log",
      "nodir/t.csv"], 2, "folder nodir does not exist"),
    (["fly", "--link", "tcp:127.0.0.1:{closed}", "--mission", "{mission}", "--plot",
      "nodir/f.png"], 2, "folder nodir does not exist"),
    (["fly", "--link", "tcp:127.0.0.1:{closed}", "--mission", "{mission}", "--send-key"], 2,
     "--send-key needs --signing-key"),
    (["sitl", "--home", "47.3769,8.5417,408", "--duration", "1"], 2, "inside a building"),
    (["fly", "--link", "tcp:127.0.0.1:5760"], 2, "either --mission"),
    (["sitl", "--listen", "tcpin:10.1.2.3:5760", "--duration", "1"], 2, "only loopback"),
    (["sitl", "--listen", "carrier-pigeon", "--duration", "1"], 2, "not one pymavlink"),
] + [  # malformed URLs: refused up front (exit 2, the accepted forms named), never exit 3
    (["fly", "--link", url, "--mission", "{mission}"], 2, why) for url, why in [
        ("tcp:127.0.0.1", "lacks its :PORT"), ("tcp:127.0.0.1:abc", "'abc'"),
        ("tcp:", "lacks HOST:PORT"), ("udp:", "lacks HOST:PORT"),
        ("serial:/dev/nonexist", "does not exist"), ("udpin:0.0.0.0:99999", "'99999'"),
        ("tcp:nohost.invalid:5760", "does not resolve"), ("tcp::5760", "lacks its HOST")]
] + [
    (["sitl", "--listen", url, "--duration", "1"], 2, why) for url, why in [
        ("tcpin:127.0.0.1:abc", "'abc'"), ("tcpin:127.0.0.1:5760x", "'5760x'"),
        ("udpout:127.0.0.1:99999", "'99999'")]
])
def test_bad_links_are_one_line_errors(tmp_path, capsys, monkeypatch, argv, code, message):
    monkeypatch.chdir(tmp_path)
    mission = mission_from_enu_path(np.array([[0, 0, 10.0], [20, 5, 10.0]]), HOME)
    write_mission(tmp_path / "m.plan", mission)
    fill = {"{closed}": str(free_port()), "{mission}": str(tmp_path / "m.plan")}
    argv = [a.replace("{closed}", fill["{closed}"]).replace("{mission}", fill["{mission}"])
            for a in argv]
    t0 = time.monotonic()
    got, out, err = run(capsys, *argv)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert got == code and len(lines) == 1 and message in lines[0], err
    if "link URL" in lines[0]:
        assert "tcp:HOST:PORT" in lines[0] and "PORT 1-65535" in lines[0]  # the accepted forms
    assert "sleeping" not in out + err  # pymavlink's retry lines are not shown
    # Not a speed claim: a hang guard. The refused connect tries for 1.5 s; 60 s (3x the old
    # 20 s) cannot flake on a loaded 2-core machine yet still catches a retry loop.
    assert time.monotonic() - t0 < 60
    assert not (tmp_path / "telemetry.csv").exists()  # nothing written by a refused run


@pytest.mark.slow
def test_demo_plans_and_flies_downtown(tmp_path, capsys):
    code, out, err = run(capsys, "demo", "--out", str(tmp_path))
    assert code == 0, err
    assert "completion" in out and (tmp_path / "flight.png").exists()
    for suffix in (".plan", ".waypoints", ".kml", ".geojson"):
        assert (tmp_path / f"mission{suffix}").exists()


def test_sitl_command_serves_mavlink2_heartbeats_over_udp():
    import subprocess
    import sys

    port = free_port(socket.SOCK_DGRAM)
    listener = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    listener.bind(("127.0.0.1", port))
    listener.settimeout(20)
    proc = subprocess.Popen([sys.executable, "-m", "cargo_prm.cli", "sitl", "--listen",
                             f"udpout:127.0.0.1:{port}", "--speedup", "5", "--duration", "8",
                             "--default-streams"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        from pymavlink.dialects.v20 import ardupilotmega as mav

        parser = mav.MAVLink(None)
        kinds = set()
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not {"HEARTBEAT", "GLOBAL_POSITION_INT"} <= kinds:
            data, _ = listener.recvfrom(65535)
            assert data[0] == 0xFD  # MAVLink 2 framing
            for msg in parser.parse_buffer(data) or []:
                kinds.add(msg.get_type())
        assert {"HEARTBEAT", "GLOBAL_POSITION_INT"} <= kinds
    finally:
        proc.wait(timeout=30)
        listener.close()
    assert proc.returncode == 0, proc.stderr


def test_a_mission_beyond_mavlinks_limit_is_refused_before_connecting(tmp_path, capsys):
    from cargo_prm.flight import check_mission
    from cargo_prm.missions import Mission, MissionItem
    from cargo_prm.missions.model import Home, ItemKind

    home = Home(HOME[0], HOME[1], HOME[2])
    wp = MissionItem(ItemKind.WAYPOINT, HOME[0], HOME[1], 10.0)
    ok = Mission(home, (wp,) * 65_534)  # + ArduPilot's home item = 65,535
    assert len(check_mission(ok)) == 65_535
    big = Mission(home, (wp,) * 65_535)
    with pytest.raises(Exception, match="at most 65535"):
        check_mission(big)
    write_mission(tmp_path / "big.waypoints", big)
    code, _, err = run(capsys, "fly", "--link", f"tcp:127.0.0.1:{free_port()}", "--mission",
                       str(tmp_path / "big.waypoints"), "--log", str(tmp_path / "t.csv"),
                       "--plot", str(tmp_path / "f.png"))
    assert code == 2 and "at most 65535" in err and "internal error" not in err


def _interrupt_when_up(progress, mission, ardupilot, link_swing=None):
    """A flight-progress stand-in that presses Ctrl-C once the vehicle is 5 m up."""
    def show(state, row):
        if row["alt_rel"] > 5.0:
            raise KeyboardInterrupt
    return progress.task("flying"), show


def test_ctrl_c_keeps_the_log_and_commands_rtl(tmp_path, monkeypatch):
    """The telemetry CSV is flushed row by row: an interrupted flight keeps what was flown;
    --on-interrupt rtl sends the vehicle home and says so."""
    import cargo_prm.flight as flight

    port = free_port()
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", SitlConfig(home=HOME, speedup=20.0, echo=True))
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()

    monkeypatch.setattr(flight, "_flight_progress", _interrupt_when_up)
    mission = mission_from_enu_path(np.array([[0, 0, 10.0], [40, 0, 10.0]]), HOME)
    log = tmp_path / "t.csv"
    try:
        with pytest.raises(flight.Interrupted, match="sent RTL; the vehicle returns"):
            flight.fly_mission(f"tcp:127.0.0.1:{port}", mission, log, tmp_path / "f.png",
                               options=flight.FlightOptions(on_interrupt="rtl"))
        assert ap.vehicle.mode == 6
    finally:
        stop.set()
        thread.join(timeout=5)
        ap.conn.close()
    rows = log.read_text().splitlines()
    assert rows[0] == "time_boot_ms,lat,lon,alt_rel,swing_deg" and len(rows) > 5
    assert float(rows[-1].split(",")[3]) > 5.0  # the last row flown is there
    assert not (tmp_path / "f.png").exists()


def test_ctrl_c_says_what_the_vehicle_will_do(tmp_path, monkeypatch):
    """--on-interrupt leave: the vehicle flies on; the message reads its failsafe parameters."""
    import cargo_prm.flight as flight

    port = free_port()
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", SitlConfig(home=HOME, speedup=20.0,
                                                         gcs_timeout_s=3.0))
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()

    monkeypatch.setattr(flight, "_flight_progress", _interrupt_when_up)
    mission = mission_from_enu_path(np.array([[0, 0, 10.0], [40, 0, 10.0]]), HOME)
    try:
        with pytest.raises(flight.Interrupted, match="still flying in AUTO; without our "
                           "heartbeats, after 3 s its ground-station failsafe returns to launch"):
            flight.fly_mission(f"tcp:127.0.0.1:{port}", mission, None, None,
                               options=flight.FlightOptions(on_interrupt="leave"))
        assert ap.vehicle.mode == 3 and ap.vehicle.armed  # left flying its mission
    finally:
        stop.set()
        thread.join(timeout=5)
        ap.conn.close()


def test_sitl_prints_its_events_and_help_gives_units_and_defaults(capsys):
    ap = Autopilot(f"tcpin:127.0.0.1:{free_port()}", SitlConfig(home=HOME, echo=True))
    try:
        ap.statustext("Mode GUIDED")
    finally:
        ap.conn.close()
    assert "Mode GUIDED" in capsys.readouterr().out
    for argv, words in ((["sitl", "--help"], ("--speedup", "--failsafe", "--gcs-timeout")),
                        (["fly", "--link", "x", "--help"], ("--log", "--plot", "--timeout"))):
        _, out, _ = run(capsys, *argv)
        flat = " ".join(out.split())
        for word in words:
            assert word in flat
        assert flat.count("(default") >= len(words)
    _, out, _ = run(capsys, "sitl", "--help")
    assert "wall-clock seconds without a ground-station heartbeat" in " ".join(out.split())


def test_a_dropped_link_is_one_error_naming_the_url():
    from cargo_prm.link import LinkConfig, LinkError

    port = free_port()
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", SitlConfig(home=HOME, speedup=20.0))
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()
    link = Link(f"tcp:127.0.0.1:{port}", LinkConfig(silence_timeout=2.0))
    try:
        link.wait_heartbeat()
        stop.set()  # the vehicle goes away
        thread.join(timeout=5)
        ap.conn.close()
        t0 = time.monotonic()
        with pytest.raises(LinkError, match=f"tcp:127.0.0.1:{port}"):
            while time.monotonic() - t0 < 30:
                link.recv("HEARTBEAT", 0.5)
        # silence_timeout is 2 s: 15 s (3x the old 5 s) only tells "ended by the silence
        # time-out" from "never ended"; it is no speed claim and cannot flake under load.
        assert time.monotonic() - t0 < 15
    finally:
        link.conn.close()


def test_fly_help_and_readme_give_the_same_exit_codes(capsys):
    """Exit 1 is "no path, or the vehicle or link failed" in both places (a refused connection
    exits 1: see test_bad_links_are_one_line_errors)."""
    from pathlib import Path

    _, out, _ = run(capsys, "fly", "--help")
    flat = " ".join(out.split())
    assert "1 no path, or the vehicle or link failed: connection refused, no heartbeat" in flat
    assert "2 bad input (a malformed link URL" in flat
    readme = " ".join((Path(__file__).parents[1] / "README.md").read_text().split())
    assert "or the vehicle or link failed (`fly`, `demo`: connection refused, no heartbeat" \
        in readme
