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
from sitl.autopilot import Autopilot, SitlConfig
from sitl.items import mission_to_items

mavsdk_asyncio = pytest.importorskip("mavsdk.asyncio")
HOME = (47.3769, 8.5417, 408.0)


def test_mavsdk_flies_a_mission_on_our_sitl():
    from mavsdk.asyncio.plugins.action.action import ActionAsync
    from mavsdk.asyncio.plugins.mission_raw.mission_raw import MissionRawAsync
    from mavsdk.plugins.mission_raw import MissionItem

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", SitlConfig(home=HOME, speedup=20.0))
    stop = threading.Event()

    def serve():
        last = time.monotonic()
        while not stop.is_set():
            now = time.monotonic()
            ap.advance((now - last) * 20.0)
            last = now
            time.sleep(0.002)

    thread = threading.Thread(target=serve, daemon=True)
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
            await missions.upload_mission(items)
            result["downloaded"] = len(await missions.download_mission())
            for _ in range(40):
                try:
                    await action.arm()
                    break
                except Exception:  # PreArm: waiting for position estimate
                    await asyncio.sleep(0.25)
            await missions.start_mission()
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                if await missions.is_mission_finished():
                    result["finished"] = True
                    return
                await asyncio.sleep(0.25)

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
