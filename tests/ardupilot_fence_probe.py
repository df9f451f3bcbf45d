"""Run inside a private network namespace beside a real ArduCopter SITL (see
tests/test_ardupilot_fence.py): upload a geofence with the project's client, read it back, and
print what came back as one JSON line."""

import json
import sys
import time

import sitl  # noqa: F401  (sets MAVLINK20 before pymavlink loads)
from cargo_prm.link import Link
from cargo_prm.missions import Geofence
from cargo_prm.missions.fence_items import fence_supported

HOME = (47.3769, 8.5417)


def main() -> int:
    link = Link("tcp:127.0.0.1:5760")
    deadline = time.monotonic() + 60
    while True:  # the SITL opens its port a moment after it starts
        try:
            link.wait_heartbeat()
            break
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(1)
    d = 0.005
    square = tuple((HOME[0] + a, HOME[1] + b) for a, b in ((-d, -d), (-d, d), (d, d), (d, -d)))
    supported = fence_supported(link)
    uploaded, error = None, None
    for _ in range(10):  # the mission store is ready a few simulated seconds after boot
        try:
            uploaded = link.upload_fence(Geofence((square,), 10.0, 120.0))
            break
        except Exception as exc:
            error = str(exc)
            time.sleep(2)
    back = link.download_mission(mission_type=1) if uploaded else []
    print(json.dumps({"autopilot": link.autopilot, "supported": supported, "uploaded": uploaded,
                      "error": error, "square": square,
                      "back": [[b["command"], b["params"][0], b["x"], b["y"]] for b in back]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
