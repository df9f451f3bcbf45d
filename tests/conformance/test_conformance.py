"""One set of scenarios, two vehicles: our SITL (always) and the real ArduCopter SITL (when
``../shared/ardupilot/arducopter`` exists, or ``CARGO_PRM_ARDUPILOT`` names its folder; each of
its scenarios runs in a private network namespace started and stopped by the test). Where the
two differ on the wire, ours is wrong."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from tests.conformance.scenarios import NEEDS_UDP, SCENARIOS, SLOW_SCENARIOS
from tests.conformance.vehicles import ROOT, arducopter_missing, started

ARDUCOPTER_TIMEOUT_S = 240  # wall seconds for one scenario, boot and shutdown included


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_ours(scenario, tmp_path):
    if scenario == "mavproxy_ground_station":
        pytest.importorskip("MAVProxy", reason="MAVProxy is in the dev extra")
    with started("ours", udp=scenario in NEEDS_UDP) as vehicle:
        SCENARIOS[scenario](vehicle, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", list(SLOW_SCENARIOS))
def test_ours_slow(scenario, tmp_path):
    with started("ours") as vehicle:
        SLOW_SCENARIOS[scenario](vehicle, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("scenario", list(SLOW_SCENARIOS))
def test_arducopter_slow(scenario, tmp_path):
    _on_arducopter(scenario, tmp_path, timeout_s=3 * ARDUCOPTER_TIMEOUT_S)  # plans first


@pytest.mark.parametrize("scenario", list(SCENARIOS))
def test_arducopter(scenario, tmp_path):
    _on_arducopter(scenario, tmp_path)


def _on_arducopter(scenario, tmp_path, timeout_s: float = ARDUCOPTER_TIMEOUT_S) -> None:
    reason = arducopter_missing()
    if reason:
        pytest.skip(reason)
    if scenario == "mavproxy_ground_station":
        pytest.importorskip("MAVProxy", reason="MAVProxy is in the dev extra")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])]))
    proc = subprocess.Popen(["unshare", "-n", sys.executable, "-m", "tests.conformance.runner",
                             scenario, str(tmp_path)], cwd=ROOT, env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the runner and the ArduCopter it started
        out, _ = proc.communicate()
        pytest.fail(f"{scenario} on ArduCopter ran past {timeout_s:g} s:\n{out[-2000:]}")
    lines = out.splitlines()
    results = [ln for ln in lines if ln.startswith("RESULT ")]
    assert proc.returncode == 0 and results, out[-3000:]
    json.loads(results[-1][len("RESULT "):])
