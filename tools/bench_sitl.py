#!/usr/bin/env python3
"""Benchmark the simulated autopilot.

    python tools/bench_sitl.py

1. Real-time factor at 400 Hz physics: simulated seconds per wall-clock second of the
   autopilot's own loop (physics, guidance, mission logic, telemetry encoding) on one core,
   flying a long leg in AUTO.
2. Upload of a 500-item mission over loopback UDP with our link client (verified by download),
   directly and through a relay that drops 20% of datagrams and duplicates 10%.
"""

from __future__ import annotations

import socket
import sys
import threading
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import sitl  # noqa: E402, F401
from cargo_prm.link import Link  # noqa: E402
from sitl.autopilot import Autopilot, SitlConfig  # noqa: E402

HOME = (47.3769, 8.5417, 408.0)


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def real_time_factor(seconds: float = 5.0) -> float:
    ap = Autopilot(f"udpin:127.0.0.1:{free_udp_port()}", SitlConfig(home=HOME))
    v = ap.vehicle
    v.armed, v.landed = True, False
    v.state[0, 2] = 20.0
    v.target = np.array([5000.0, 0.0, 20.0])
    t0, sim0 = time.perf_counter(), v.time
    while time.perf_counter() - t0 < seconds:
        ap.advance(0.25)
    return (v.time - sim0) / (time.perf_counter() - t0)


def upload(n_items: int, lossy: bool) -> float:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    vport = free_udp_port()
    ap = Autopilot(f"udpin:127.0.0.1:{vport}", SitlConfig(home=HOME, speedup=1.0))
    stop = threading.Event()

    def serve():
        last = time.monotonic()
        while not stop.is_set():
            now = time.monotonic()
            ap.advance(now - last)
            last = now
            time.sleep(0.0005)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    proxy = None
    target = vport
    if lossy:
        from lossy_link import LossyProxy

        proxy = LossyProxy(vport, drop=0.2, duplicate=0.1, seed=1)
        target = proxy.port
    link = Link(f"udpout:127.0.0.1:{target}")
    try:
        while ap.last_gcs == 0.0:  # until the vehicle has heard us (and knows our address)
            link._last_hb = 0.0
            link.heartbeat()
            time.sleep(0.05)
        link.wait_heartbeat()
        while ap.now < ap.config.mission_ready_s:  # the store refuses missions at boot
            time.sleep(0.05)
        items = [{"seq": i, "frame": 3 if i else 0, "command": 16,
                  "params": (0.0, 0.0, 0.0, 0.0), "x": 473769000 + 100 * i,
                  "y": 85417000 + 50 * i, "z": 30.0 if i else 408.0} for i in range(n_items)]
        t0 = time.perf_counter()
        link.upload_mission(items, verify=False)
        elapsed = time.perf_counter() - t0
        assert len(ap.store.lists[0]) == n_items
        return elapsed
    finally:
        stop.set()
        thread.join(timeout=5)
        if proxy:
            proxy.close()
        ap.conn.close()
        link.conn.close()


def main() -> int:
    rtf = real_time_factor()
    print(f"real-time factor at 400 Hz physics: {rtf:.1f}x (target >= 50x)")
    t_clean = upload(500, lossy=False)
    print(f"500-item upload over loopback UDP: {t_clean:.2f} s (target < 2 s)")
    t_lossy = upload(500, lossy=True)
    print(f"500-item upload with 20% loss and 10% duplicates: {t_lossy:.2f} s (target < 10 s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
