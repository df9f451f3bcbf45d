"""The simulated autopilot and the link client over loopback TCP: mission protocol, arming,
a whole flight, refusals of bad items, and the GCS failsafe."""

import threading
import time

import numpy as np
import pytest

import sitl  # noqa: F401  (sets MAVLINK20 before pymavlink loads)
from cargo_prm.link import Link, LinkError, check_url
from cargo_prm.missions import mission_from_enu_path
from cargo_prm.missions.mavlink import items_to_mission, mission_to_items
from sitl.autopilot import Autopilot, SitlConfig
from tests.sitl_helpers import free_port, serve

HOME = (47.3769, 8.5417, 408.0)


@pytest.fixture
def vehicle():
    port = free_port()
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", SitlConfig(home=HOME, speedup=20.0,
                                                         gcs_timeout_s=1.5))
    stop = threading.Event()

    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()
    link = Link(f"tcp:127.0.0.1:{port}")
    link.wait_heartbeat()
    assert link.request_streams() == "interval"  # nothing streams until asked, as ArduCopter
    yield ap, link
    stop.set()
    thread.join(timeout=5)
    ap.conn.close()
    link.conn.close()


def _mission():
    path = np.array([[0.0, 0.0, 10.0], [25.0, 0.0, 10.0], [25.0, 20.0, 12.0]])
    return mission_from_enu_path(path, HOME, hold_s=2.0)


def test_upload_verifies_and_download_round_trips(vehicle):
    ap, link = vehicle
    mission = _mission()
    items = mission_to_items(mission)
    link.upload_mission(items)  # verify=True downloads and compares
    assert len(ap.store.lists[0]) == len(items)
    back = items_to_mission(link.download_mission(), mission.home)
    assert back.close_to(mission, deg=1e-7, metres=1e-3)


def test_bad_items_are_refused_and_the_old_mission_kept(vehicle):
    ap, link = vehicle
    items = mission_to_items(_mission())
    link.upload_mission(items)
    bad = [dict(it) for it in items]
    bad[2]["x"] = 950_000_000  # latitude 95 degrees
    with pytest.raises(LinkError, match="refused"):
        link.upload_mission(bad, verify=False)
    assert len(ap.store.lists[0]) == len(items)
    frame = [dict(it) for it in items]
    frame[1]["frame"] = 7
    with pytest.raises(LinkError, match="refused"):
        link.upload_mission(frame, verify=False)
    assert [it.x for it in ap.store.lists[0]] == [it["x"] for it in items]


def test_arming_waits_for_the_position_estimate_and_a_flight_completes(vehicle):
    ap, link = vehicle
    link.upload_mission(mission_to_items(_mission()))
    link.set_mode(4, window=30.0)  # GUIDED, once the position estimate is ready
    link.arm()
    assert ap.vehicle.armed
    link.takeoff(10.0)
    link.start_mission()
    try:
        state = link.monitor(90.0)
    except LinkError:
        raise AssertionError(f"sim t={ap.vehicle.time:.1f} mode={ap.vehicle.mode} "
                             f"item={ap.current} events={ap.events[-6:]}") from None
    assert state["complete"] and state["landed"]
    assert state["completion"] in ("landed after the last item started",
                                   "disarmed after the last item started")
    assert ap.current == 1  # as ArduCopter: the mission starts over after the landing
    assert not ap.vehicle.armed and not ap.vehicle.crashed
    assert np.linalg.norm(ap.vehicle.position[:2] - [25.0, 20.0]) < 1.5
    assert state["log"] and state["swing_max"] < 10.0


def test_silent_ground_station_triggers_the_failsafe(vehicle):
    ap, link = vehicle
    link.upload_mission(mission_to_items(_mission()))
    link.set_mode(4, window=30.0)
    link.arm()
    link.takeoff(10.0)
    link.start_mission()
    time.sleep(2.5)  # no heartbeats from us: the vehicle's GCS failsafe fires (1.5 s)
    assert ap.failsafe_active and ap.vehicle.mode == 6
    assert any("Failsafe" in t for t in ap.events)
    # The client reads the vehicle's STATUSTEXT, follows the return home and stops with the
    # reason instead of waiting for a mission that will not finish.
    with pytest.raises(LinkError, match=r"abandoned the mission \(Failsafe: GCS lost, RTL\)"):
        link.monitor(60.0)
    assert ap.vehicle.landed and np.linalg.norm(ap.vehicle.position[:2]) < 1.5


def test_a_stalled_simulation_step_is_not_a_lost_ground_station(vehicle):
    """A simulation step that takes longer than the GCS time-out (a slow machine, a compile)
    must not trip the failsafe while the ground station's heartbeats wait in the socket."""
    ap, link = vehicle
    link.upload_mission(mission_to_items(_mission()))
    link.set_mode(4, window=30.0)
    link.arm()
    link.takeoff(10.0)
    step, stalled = ap.vehicle.step, []

    def slow_step(dt):
        if not stalled:
            stalled.append(True)
            time.sleep(2 * ap.config.gcs_timeout_s)
        return step(dt)

    ap.vehicle.step = slow_step
    deadline = time.monotonic() + 2 * ap.config.gcs_timeout_s + 1.0
    while time.monotonic() < deadline:
        link.recv("STATUSTEXT", 0.2)  # keeps sending our heartbeats
    assert stalled and not ap.failsafe_active
    assert not any("Failsafe" in t for t in ap.events)


def test_clear_all_and_set_current(vehicle):
    ap, link = vehicle
    link.upload_mission(mission_to_items(_mission()))
    m = link.mavutil.mavlink
    assert link.command(m.MAV_CMD_DO_SET_MISSION_CURRENT, 3) == m.MAV_RESULT_ACCEPTED
    assert ap.current == 3
    link.mav.mission_clear_all_send(1, 1, 0)
    ack = link.recv("MISSION_ACK", 2.0)
    assert ack is not None and ack.type == m.MAV_MISSION_ACCEPTED
    assert link.download_mission() == []


def test_garbage_on_the_port_is_ignored(vehicle):
    ap, link = vehicle
    link.conn.write(b"\xfd\x09garbage\x00\xff" * 20)
    link.conn.write(bytes(range(256)))
    assert link.recv("HEARTBEAT", 3.0) is not None


def test_bad_link_urls_are_input_errors():
    from cargo_prm import InputError

    for url in ("http://x", "127.0.0.1:5760", ""):
        with pytest.raises(InputError):
            check_url(url)
    assert check_url("udpin:127.0.0.1:14550") == "udpin:127.0.0.1:14550"


def test_message_interval_and_request_message(vehicle):
    ap, link = vehicle
    m = link.mavutil.mavlink
    assert link.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, 33, 20_000) == m.MAV_RESULT_ACCEPTED
    assert ap.rates["GLOBAL_POSITION_INT"] == pytest.approx(50.0)
    assert link.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, 30, -1) == m.MAV_RESULT_ACCEPTED
    assert ap.rates["ATTITUDE"] == 0.0
    link.set_mode(4, window=30.0)  # GUIDED: needs the position estimate, as home does
    assert link.command(m.MAV_CMD_REQUEST_MESSAGE, 242) == m.MAV_RESULT_ACCEPTED
    home = link.recv("HOME_POSITION", 2.0)
    assert home is not None and home.latitude == int(HOME[0] * 1e7)
    assert link.command(m.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000) == m.MAV_RESULT_UNSUPPORTED


def test_fence_and_rally_lists_are_separate(vehicle):
    ap, link = vehicle
    mission = mission_to_items(_mission())
    link.upload_mission(mission)
    fence = [{"seq": 0, "frame": 3, "command": 5003, "params": (50.0, 0, 0, 0),
              "x": int(HOME[0] * 1e7), "y": int(HOME[1] * 1e7), "z": 0.0}]
    link.upload_mission(fence, mission_type=1)
    assert len(ap.store.lists[1]) == 1 and len(ap.store.lists[0]) == len(mission)
    assert link.download_mission(mission_type=1)[0]["command"] == 5003


def test_flying_into_a_building_is_reported_as_a_crash():
    from urban.world import UrbanWorld

    port = free_port()
    world = UrbanWorld.load()
    home = world.scene.origin
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", SitlConfig(home=home), checker=world.checker)
    building = world.scene.buildings()[0].bounds.mean(axis=0)
    v = ap.vehicle
    v.armed, v.landed = True, False
    v.state[0, :3] = [building[0], building[1], 5.0]
    v.target = v.position
    ap.advance(0.2)
    assert v.crashed and not v.armed
    assert any("Crash" in t for t in ap.events)
    ap.conn.close()


def test_parameters_and_mavftp_refusal(vehicle):
    ap, link = vehicle
    m = link.mavutil.mavlink
    link.mav.param_request_list_send(1, 1)
    values = {}
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and len(values) < len(ap.params.params):
        msg = link.recv("PARAM_VALUE", 0.5)
        if msg is not None:
            values[msg.param_id] = msg.param_value
    for name in ("SYSID_THISMAV", "WPNAV_SPEED", "RTL_ALT", "FENCE_ENABLE"):
        assert name in values
    assert values["WPNAV_SPEED"] == pytest.approx(ap.vehicle.gains.v_max * 100)
    assert values["FENCE_ENABLE"] == 0 and values["SYSID_THISMAV"] == 1
    link.mav.param_set_send(1, 1, b"RTL_ALT", 2000.0, m.MAV_PARAM_TYPE_INT32)
    echo = link.recv("PARAM_VALUE", 2.0)
    assert echo is not None and echo.param_id == "RTL_ALT" and echo.param_value == 2000.0
    assert ap.config.rtl_alt == pytest.approx(20.0)
    payload = [0] * 251
    payload[0], payload[3] = 7, 3  # seq 7, ListDirectory
    link.mav.file_transfer_protocol_send(0, 1, 1, payload)
    # The NAK must come (MAVProxy then falls back to PARAM_REQUEST_LIST): 6 s is a hang guard,
    # 3x the old 2 s so a loaded machine cannot flake it, not a speed claim.
    nak = link.recv("FILE_TRANSFER_PROTOCOL", 6.0)
    assert nak is not None
    assert nak.payload[3] == 129 and nak.payload[5] == 3 and nak.payload[0] == 7  # NAK


def test_stored_like_ardupilot_and_refused_at_boot():
    from sitl import mission_store

    item = mission_store.Item(1, 3, 16, 0, 1, (2.5, 1.3, 0.7, 0.4), 1, 2, 77.4489)
    stored = mission_store.ardupilot_storage(item)
    assert stored.z == pytest.approx(77.44) and stored.params == (2.0, 0.0, 0.0, 0.0)
    ap = Autopilot(f"tcpin:127.0.0.1:{free_port()}", SitlConfig(home=HOME))
    sent = []
    ap._send = sent.append
    try:
        from pymavlink.dialects.v20 import ardupilotmega as mav

        count = mav.MAVLink_mission_count_message(1, 1, 3, 0)
        count._header = type("H", (), {"srcSystem": 255, "srcComponent": 190})()
        ap.handle(count)
        assert sent[0].get_type() == "MISSION_ACK" and sent[0].type == mav.MAV_MISSION_NO_SPACE
        assert ap.rates["GLOBAL_POSITION_INT"] == 0.0 and ap.rates["HEARTBEAT"] == 1.0
        assert ap._prearm_failure().startswith("PreArm")  # at boot
        ap.vehicle.time = ap.config.ins_ready_s
        assert ap._prearm_failure() is None  # STABILIZE: no position estimate needed
        ap.vehicle.mode = 4
        assert "Position" in ap._prearm_failure()
        ap.vehicle.time = ap.config.ekf_settle_s
        assert ap._prearm_failure() is None
        ap.vehicle.mode = 3
        assert ap._prearm_failure() == "Arm: Mode not armable"
    finally:
        ap.conn.close()


def test_armed_on_the_ground_it_disarms_itself():
    ap = Autopilot(f"tcpin:127.0.0.1:{free_port()}", SitlConfig(home=HOME))
    try:
        ap.vehicle.time = ap.config.ekf_settle_s
        ap.vehicle.armed = True
        for _ in range(int((ap.config.disarm_delay_s - 0.5) / 0.25)):
            ap.advance(0.25)
        assert ap.vehicle.armed
        for _ in range(8):
            ap.advance(0.25)
        assert not ap.vehicle.armed and "Disarming motors" in ap.events
    finally:
        ap.conn.close()


def test_home_altitude_is_checked_where_given_a_roof_home_is_allowed():
    """check_home looks at the given altitude: a free roof is a home, the inside of the same
    building is not, nor a home in mid-air or under the ground."""
    import numpy as np

    from cargo_prm import InputError
    from sitl.cli import check_home, default_home
    from urban.world import UrbanWorld

    world = UrbanWorld.load(None)
    lat, lon, alt0 = world.scene.origin  # a building stands at the scene's origin
    roof = float(world.checker.roof_below(np.array([[0.0, 0.0, 500.0]]))[0])
    assert roof > 5.0
    check_home(world, (lat, lon, alt0 + roof))  # on its roof: allowed
    check_home(world, default_home(world))  # open ground: allowed
    for alt, why in [(alt0, "inside a building"), (alt0 + roof / 2, "inside a building"),
                     (alt0 + roof + 10.0, "above the roof below it"),
                     (alt0 - 8.0, "below the scene's ground")]:
        with pytest.raises(InputError, match=why):
            check_home(world, (lat, lon, alt))


def _served(config):
    port = free_port()
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", config)
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()
    link = Link(f"tcp:127.0.0.1:{port}")

    def close():
        stop.set()
        thread.join(timeout=5)
        ap.conn.close()
        link.conn.close()

    return ap, link, close


def test_a_mission_store_not_ready_is_backed_off_until_accepted():
    """At speed-up 1 our vehicle answers MISSION_COUNT with NO_SPACE for its first
    ``mission_ready_s`` (as ArduPilot at boot): the client waits and asks again."""
    from pymavlink.dialects.v20 import ardupilotmega as mav

    ap, link, close = _served(SitlConfig(home=HOME, speedup=1.0, mission_ready_s=4.0))
    results = []
    serve_items = link._serve_items

    def spy(*args):
        results.append(serve_items(*args))
        return results[-1]

    link._serve_items = spy
    try:
        link.wait_heartbeat()
        items = mission_to_items(_mission())
        link.upload_mission(items, verify=False)
        assert results[0] == mav.MAV_MISSION_NO_SPACE and results[-1] == mav.MAV_MISSION_ACCEPTED
        assert ap.now >= ap.config.mission_ready_s  # accepted only once the store was ready
        assert len(ap.store.lists[0]) == len(items)
    finally:
        close()


def test_a_vehicle_refusing_message_intervals_streams_by_request_data_stream():
    """SET_MESSAGE_INTERVAL answered UNSUPPORTED: the client falls back to REQUEST_DATA_STREAM
    and telemetry arrives."""
    ap, link, close = _served(SitlConfig(home=HOME, speedup=5.0, message_interval=False))
    try:
        link.wait_heartbeat()
        assert ap.rates["GLOBAL_POSITION_INT"] == 0.0  # nothing streams until asked
        assert link.request_streams() == "data_stream"
        for kind in ("GLOBAL_POSITION_INT", "SYS_STATUS"):
            assert link.recv(kind, 20.0) is not None, kind  # 20 s: a hang guard only
        assert ap.rates["GLOBAL_POSITION_INT"] > 0
    finally:
        close()


def _worst_distance_from_the_leg(straight: bool) -> float:
    """Fly from (0, 0, 60) to (200, 0, 20) m ENU; the largest distance from that segment."""
    from sitl.vehicle import Vehicle

    v = Vehicle()
    v.armed, v.landed = True, False
    v.state[0, :3] = [0.0, 0.0, 60.0]
    a, b = np.array([0.0, 0.0, 60.0]), np.array([200.0, 0.0, 20.0])
    if straight:
        v.fly_leg(b)
    else:
        v.target = b
    u = (b - a) / np.linalg.norm(b - a)
    worst = 0.0
    for _ in range(1200):  # 120 s of simulated time
        v.step(0.1)
        d = v.position - a
        worst = max(worst, float(np.linalg.norm(d - np.clip(d @ u, 0, 200 * 1.0198) * u)))
        if np.linalg.norm(v.position - b) < 1.0:
            break
    assert np.linalg.norm(v.position - b) < 1.0, "the leg was not flown to its end"
    return worst


def test_auto_legs_follow_the_straight_segment_the_roadmap_checked():
    """AUTO waypoint legs track the segment between waypoints (as ArduCopter's waypoint
    navigation does), not the curve a point-seeking law flies: that one descends 40 m within
    the first ~20 s while crossing only 80 m, far below the checked segment."""
    assert _worst_distance_from_the_leg(straight=True) < 1.5
    assert _worst_distance_from_the_leg(straight=False) > 10.0
