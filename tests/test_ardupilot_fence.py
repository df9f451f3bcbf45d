"""The route's geofence on the real ArduCopter SITL: declared supported, uploaded as a
MAV_MISSION_TYPE_FENCE list, read back vertex by vertex. Skipped where the SITL is absent
(``../shared/ardupilot`` from the project root, or ``$CARGO_PRM_ARDUPILOT``) or where a private
network namespace cannot be made (it needs root and ``unshare``)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ARDUPILOT = Path(os.environ.get("CARGO_PRM_ARDUPILOT", ROOT.parent / "shared" / "ardupilot"))


def test_fence_upload_on_real_arducopter():
    runner = ARDUPILOT / "run-arducopter"
    if not runner.is_file() or shutil.which("unshare") is None or os.geteuid() != 0:
        pytest.skip("the ArduCopter SITL (or root and unshare) is not available here")
    script = (f"ip link set lo up; {runner} --speedup 10 >/dev/null 2>&1 & ap=$!; "
              f"{sys.executable} -m tests.ardupilot_fence_probe; code=$?; kill $ap; exit $code")
    done = subprocess.run(["unshare", "-n", "bash", "-c", script], cwd=ROOT, capture_output=True,
                          text=True, timeout=180,
                          env={**os.environ, "PYTHONPATH": str(ROOT)})
    if done.returncode != 0 and done.stderr.startswith("unshare:"):
        pytest.skip(f"no private network namespace here ({done.stderr.strip()})")
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["autopilot"] == 3  # MAV_AUTOPILOT_ARDUPILOTMEGA
    assert result["supported"] is True and result["uploaded"] is True, result
    want = [[5001, 4.0, round(lat * 1e7), round(lon * 1e7)] for lat, lon in result["square"]]
    assert result["back"] == want
