"""A route's geofence uploaded as a MAV_MISSION_TYPE_FENCE list to the simulated autopilot."""

import threading

import numpy as np

import sitl  # noqa: F401  (sets MAVLINK20 before pymavlink loads)
from cargo_prm.link import Link
from cargo_prm.missions import Geofence
from cargo_prm.missions.fence_items import fence_to_items, items_to_fence
from sitl.autopilot import Autopilot, SitlConfig
from tests.sitl_helpers import free_port, serve

HOME = (47.3769, 8.5417, 408.0)


def test_fence_upload_is_verified_and_kept_apart_from_the_mission():
    port = free_port()
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", SitlConfig(home=HOME, speedup=20.0))
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()
    link = Link(f"tcp:127.0.0.1:{port}")
    try:
        link.wait_heartbeat()
        d = 0.005
        square = tuple((HOME[0] + a, HOME[1] + b) for a, b in
                       ((-d, -d), (-d, d), (d, d), (d, -d)))
        fence = Geofence((square,), 10.0, 120.0)
        assert link.upload_fence(fence) is True
        back = link.download_mission(mission_type=1)
        sent = fence_to_items(fence)
        assert [(b["command"], b["params"][0], b["x"], b["y"]) for b in back] == \
            [(s["command"], s["params"][0], s["x"], s["y"]) for s in sent]
        assert np.allclose(np.array(items_to_fence(back).polygons), np.array(fence.polygons),
                           atol=1e-7)
        assert len(ap.store.lists[1]) == 4 and len(ap.store.lists[0]) == 0
    finally:
        stop.set()
        thread.join(timeout=5)
        ap.conn.close()
        link.conn.close()
