"""The two vehicles of the conformance suite, started and stopped by the tests.

* ``ours``: the simulated autopilot (``sitl``), served from a thread of the test process on a
  free loopback port, with the ``cargo-prm sitl`` defaults (home: a free spot of downtown).
* ``arducopter``: the real ArduCopter SITL (``../shared/ardupilot/`` from the project root, or
  the folder in ``CARGO_PRM_ARDUPILOT``). It binds every interface, so it only ever runs inside
  a private network namespace with loopback alone: the test re-runs the scenario through
  ``unshare -n`` (:mod:`tests.conformance.runner`), which starts ArduCopter there, runs the
  scenario against it and stops it.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import socket
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
ENV_VAR = "CARGO_PRM_ARDUPILOT"
ARDUCOPTER_SPEEDUP = 10.0
OUR_SPEEDUP = 20.0


def ardupilot_dir() -> Path:
    return Path(os.environ.get(ENV_VAR) or ROOT.parent / "shared" / "ardupilot")


def arducopter_missing() -> str | None:
    """Why ArduCopter scenarios cannot run here, or None."""
    folder = ardupilot_dir()
    if not (folder / "arducopter").is_file() or not (folder / "run-arducopter").is_file():
        return (f"ArduCopter SITL not found at {folder} (set {ENV_VAR} to the folder holding "
                "arducopter and run-arducopter)")
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        return "unshare and ip (util-linux, iproute2) are needed for a private network namespace"
    probe = subprocess.run(["unshare", "-n", "true"], capture_output=True, text=True)
    if probe.returncode != 0:
        return f"cannot make a private network namespace (unshare -n: {probe.stderr.strip()}); " \
               "run as root"
    return None


def default_home() -> tuple[float, float, float]:
    from sitl.cli import default_home as home_of
    from urban.world import UrbanWorld

    return home_of(UrbanWorld.load(None))


@dataclass
class Vehicle:
    """A running vehicle: its MAVLink URL for a ground station and what a scenario may need."""

    kind: str  # "ours" or "arducopter"
    url: str
    home: tuple[float, float, float]
    speedup: float
    udp_port: int | None = None  # the vehicle sends to this UDP port too (lossy scenario)
    autopilot: object = None  # ours: the Autopilot, for its counters
    proxy: object = None  # the lossy relay in front of ``udp_port``, where there is one
    second_url: str = ""  # another port of the same vehicle (ArduCopter: SERIAL1)


def free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def our_vehicle(udp_port: int | None = None, signing_key: bytes | None = None):
    """Our SITL as ``cargo-prm sitl`` makes it; with ``udp_port`` it sends there over UDP
    (``udpout:``) instead of serving TCP."""
    from sitl.cli import make_autopilot

    port = free_port()
    listen = f"udpout:127.0.0.1:{udp_port}" if udp_port else f"tcpin:127.0.0.1:{port}"
    ap = make_autopilot(listen, None, None, OUR_SPEEDUP, "pd", signing_key=signing_key)
    stop = threading.Event()
    thread = threading.Thread(target=ap.run, kwargs={"stop": stop, "tick": 0.001}, daemon=True)
    thread.start()
    try:
        url = f"tcp:127.0.0.1:{port}"
        yield Vehicle("ours", url, ap.config.home, OUR_SPEEDUP, udp_port, ap, second_url=url)
    finally:
        stop.set()
        thread.join(timeout=5)
        ap.conn.close()


def _connect_tcp(port: int, wall_s: float) -> socket.socket:
    deadline = time.monotonic() + wall_s
    while True:
        s = socket.socket()
        try:
            s.connect(("127.0.0.1", port))
            return s
        except ConnectionRefusedError:
            s.close()
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


@contextlib.contextmanager
def arducopter(udp_port: int | None = None, second_port: bool = False):
    """ArduCopter SITL on tcp:127.0.0.1:5760 (and ``udpclient`` to ``udp_port``; with
    ``second_port`` its SERIAL1 on tcp:127.0.0.1:5762, a channel where signing is enforced:
    ArduPilot always accepts unsigned messages on SERIAL0, taken for USB). ArduPilot SITL boots
    once SERIAL0 has a client; where the scenario talks elsewhere, a silent client holds it.
    Only call inside a private network namespace (the runner does)."""
    home = default_home()
    folder = ardupilot_dir()
    run_dir = tempfile.mkdtemp(prefix="arducopter.")
    cmd = [str(folder / "run-arducopter"), "--speedup", f"{ARDUCOPTER_SPEEDUP:g}", "--home",
           f"{home[0]:.7f},{home[1]:.7f},{home[2]:.2f},0", "--dir", run_dir]
    if udp_port:
        cmd += ["--serial1", f"udpclient:127.0.0.1:{udp_port}"]
    log = open(Path(run_dir) / "stdout.log", "w")  # noqa: SIM115
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    try:
        time.sleep(0.3)  # clients retry refused connections; a probe would use up SERIAL0
        if proc.poll() is not None:
            raise RuntimeError(f"arducopter exited with {proc.returncode}: "
                               f"{(Path(run_dir) / 'stdout.log').read_text()[-500:]}")
        holder = None
        if udp_port or second_port:  # SITL boots once SERIAL0 has a client: hold it, silent
            holder = _connect_tcp(5760, 10.0)
        try:
            yield Vehicle("arducopter", "tcp:127.0.0.1:5760", home, ARDUCOPTER_SPEEDUP,
                          udp_port, second_url="tcp:127.0.0.1:5762")
        finally:
            if holder is not None:
                holder.close()
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        log.close()
        shutil.rmtree(run_dir, ignore_errors=True)


@contextlib.contextmanager
def started(kind: str, udp: bool = False, second_port: bool = False):
    """A vehicle of ``kind`` ("ours" or "arducopter"); with ``udp`` it also talks UDP through
    a lossy relay (20% dropped each way, 10% duplicated), as ``vehicle.proxy``."""
    from tests.lossy_link import LossyProxy

    proxy = LossyProxy(None, drop=0.2, duplicate=0.1, seed=3) if udp else None
    port = proxy.back_port if proxy else None
    try:
        with (our_vehicle(udp_port=port) if kind == "ours" else
              arducopter(udp_port=port, second_port=second_port)) as vehicle:
            vehicle.proxy = proxy
            yield vehicle
    finally:
        if proxy is not None:
            proxy.close()
