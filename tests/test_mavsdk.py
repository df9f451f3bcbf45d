"""Proven against another implementation: MAVSDK (the C++ library inside the ``mavsdk`` package,
written by others) connects to our SITL, uploads and downloads a mission with MissionRaw, arms
(retrying through our pre-arm refusal), starts the mission and sees it finish."""

import asyncio
import socket
import threading
import time

import numpy as np
import pytest

import sitl  # noqa: F401
from cargo_prm.missions import mission_from_enu_path
from cargo_prm.missions.mavlink import mission_to_items
from sitl.autopilot import Autopilot, SitlConfig
from tests.sitl_helpers import free_port, serve

mavsdk_asyncio = pytest.importorskip("mavsdk.asyncio")
HOME = (47.3769, 8.5417, 408.0)


def test_mavsdk_flies_a_mission_on_our_sitl():
    from mavsdk.asyncio.plugins.action.action import ActionAsync
    from mavsdk.asyncio.plugins.mission_raw.mission_raw import MissionRawAsync
    from mavsdk.plugins.mission_raw import MissionItem, MissionRawError

    port = free_port()
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", SitlConfig(home=HOME, speedup=20.0))
    stop = threading.Event()

    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()
    mission = mission_from_enu_path(np.array([[0, 0, 10.0], [20, 0, 10.0], [20, 10, 10.0]]),
                                    HOME)
    raw = mission_to_items(mission)
    result = {}

    async def fly():
        config = mavsdk_asyncio.Configuration.create_with_component_type(
            mavsdk_asyncio.ComponentType.GROUND_STATION)
        async with mavsdk_asyncio.Mavsdk(config) as mavsdk:
            await mavsdk.add_any_connection(f"tcpout://127.0.0.1:{port}")
            system = await mavsdk.first_autopilot(timeout_s=10.0)
            assert system is not None
            missions, action = MissionRawAsync(system), ActionAsync(system)
            items = [MissionItem(seq=i["seq"], frame=i["frame"], command=i["command"],
                                 current=int(i["seq"] == 1), autocontinue=1,
                                 param1=i["params"][0], param2=i["params"][1],
                                 param3=i["params"][2], param4=i["params"][3], x=i["x"],
                                 y=i["y"], z=i["z"], mission_type=0) for i in raw]
            for _ in range(40):  # not ready for missions at boot (NO_SPACE), as ArduCopter
                try:
                    await missions.upload_mission(items)
                    break
                except MissionRawError as exc:
                    if exc.result.name != "TOO_MANY_MISSION_ITEMS":
                        raise
                    result["not_ready"] = result.get("not_ready", 0) + 1
                    await asyncio.sleep(0.1)
            result["downloaded"] = len(await missions.download_mission())
            for _ in range(40):
                try:
                    await action.arm()
                    break
                except Exception:  # PreArm: waiting for position estimate
                    await asyncio.sleep(0.25)
            for _ in range(40):  # AUTO needs the position estimate (STABILIZE arms earlier)
                try:
                    await missions.start_mission()
                    break
                except MissionRawError:
                    await asyncio.sleep(0.25)
            # As on ArduCopter, the final LAND ends with a landing, a disarm and the mission
            # reset to item 1 (MAVSDK's is_mission_finished never turns true): finished is
            # the last item in progress, then disarmed.
            last = len(raw) - 1
            deadline = time.monotonic() + 60
            while True:
                progress = await missions.mission_progress()
                await asyncio.sleep(0.1)
                if progress.current >= last:
                    result["last_started"] = True
                if result.get("last_started") and not ap.vehicle.armed:
                    result["finished"] = True
                    return
                if time.monotonic() > deadline:
                    return

    try:
        asyncio.run(fly())
    finally:
        stop.set()
        thread.join(timeout=5)
        ap.conn.close()
    assert result.get("downloaded") == len(raw)
    assert result.get("finished")
    assert len(ap.store.lists[0]) == len(raw)
    assert np.linalg.norm(ap.vehicle.position[:2] - [20.0, 10.0]) < 1.5
    assert ap.vehicle.landed and not ap.vehicle.crashed


def test_our_client_flies_a_vehicle_that_is_not_ours():
    """MAVSDK's server plugins (MissionRawServer, ActionServer) play the vehicle: our link
    client uploads and verifies a mission, arms, starts it (DO_SET_MODE, PX4 style) and sees
    every item reached."""
    from mavsdk.asyncio.plugins.action_server.action_server import ActionServerAsync
    from mavsdk.asyncio.plugins.mission_raw_server.mission_raw_server import (
        MissionRawServerAsync,
    )
    from mavsdk.plugins.action_server import AllowableFlightModes, FlightMode

    from cargo_prm.link import Link

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    events = []
    stop = threading.Event()

    async def vehicle():
        config = mavsdk_asyncio.Configuration.create_with_component_type(
            mavsdk_asyncio.ComponentType.AUTOPILOT)
        async with mavsdk_asyncio.Mavsdk(config) as mavsdk:
            await mavsdk.add_any_connection(f"tcpin://127.0.0.1:{port}")
            component = await mavsdk.server_component(0)
            action, missions = ActionServerAsync(component), MissionRawServerAsync(component)
            await action.set_armable(True, True)
            await action.set_disarmable(True, True)
            await action.set_allowable_flight_modes(AllowableFlightModes(
                can_auto_mode=True, can_guided_mode=True, can_stabilize_mode=True,
                can_auto_rtl_mode=True, can_auto_takeoff_mode=True, can_auto_land_mode=True,
                can_auto_loiter_mode=True))
            uploaded = []

            async def on_mission():
                async for _, plan in missions.subscribe_incoming_mission():
                    uploaded[:] = plan.mission_items
                    events.append(("mission", len(uploaded)))

            async def on_arm():
                async for _, _arm in action.subscribe_arm_disarm():
                    events.append(("arm",))

            async def on_mode():
                async for _, mode in action.subscribe_flight_mode_change():
                    events.append(("mode", mode))
                    if mode == FlightMode.MISSION:
                        for _ in uploaded:  # "fly" each item
                            await asyncio.sleep(0.1)
                            await missions.set_current_item_complete()

            tasks = [asyncio.create_task(c()) for c in (on_mission, on_arm, on_mode)]
            while not stop.is_set():
                await asyncio.sleep(0.05)
            for task in tasks:
                task.cancel()

    thread = threading.Thread(target=lambda: asyncio.run(vehicle()), daemon=True)
    thread.start()
    time.sleep(1.0)
    mission = mission_from_enu_path(np.array([[0, 0, 10.0], [20, 0, 10.0]]), HOME)
    items = mission_to_items(mission, home_item=False)  # not ArduPilot: no home item
    link = None
    try:
        deadline = time.monotonic() + 10
        while link is None and time.monotonic() < deadline:
            try:
                link = Link(f"tcp:127.0.0.1:{port}")
            except Exception:
                time.sleep(0.2)
        link.wait_heartbeat()
        link.upload_mission(items)  # verified by downloading from MAVSDK's server
        link.arm(window=5.0)
        link.start_mission()
        state = link.monitor(15.0, last_seq=len(items) - 1)
    finally:
        stop.set()
        thread.join(timeout=5)
        if link is not None:
            link.conn.close()
    assert state["complete"] and sorted(state["reached"]) == list(range(len(items)))
    assert ("mission", len(items)) in events and ("arm",) in events
    assert any(e[0] == "mode" and e[1] == FlightMode.MISSION for e in events)
