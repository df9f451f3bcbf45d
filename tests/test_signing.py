"""MAVLink 2 signing on our SITL: with a key it obeys a signed ground station and ignores (and
counts) a second, keyless ground station on the same UDP link, a wrongly signed one and a
replayed signed command."""

import os
import socket
import threading
import time

import pytest

import sitl  # noqa: F401
from cargo_prm.link import Link, LinkError, read_signing_key
from cargo_prm.missions import mission_from_enu_path
from cargo_prm.missions.mavlink import mission_to_items
from sitl.autopilot import Autopilot, SitlConfig
from tests.sitl_helpers import free_port, serve

HOME = (47.3769, 8.5417, 408.0)
ARM = 400


def _gcs(port, key=None):
    """A raw pymavlink ground station (sysid 255) on UDP, optionally signing with ``key``."""
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=255,
                                      source_component=190)
    if key is not None:
        conn.setup_signing(key, sign_outgoing=True)
    return conn


def _attack(conn, copies=3):
    """Arm, clear the mission, switch to LAND, start a zero-item upload: what an intruder
    would send."""
    m = conn.mav
    for _ in range(copies):
        m.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
        m.mission_clear_all_send(1, 1, 0)
        m.command_long_send(1, 1, 176, 0, 1, 9, 0, 0, 0, 0, 0)
        m.mission_count_send(1, 1, 0, 0)
        time.sleep(0.02)


def test_signed_vehicle_ignores_and_counts_unsigned_wrong_and_replayed(tmp_path):
    key = os.urandom(32)
    port = free_port(socket.SOCK_DGRAM)
    ap = Autopilot(f"udpin:127.0.0.1:{port}", SitlConfig(home=HOME, speedup=20.0,
                                                         signing_key=key, gcs_timeout_s=30))
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()
    link = Link(f"udpout:127.0.0.1:{port}", signing_key=key)
    sent = []
    link.mav.set_send_callback(lambda msg: sent.append(bytes(msg.get_msgbuf())))
    others = [_gcs(port), _gcs(port, os.urandom(32))]
    try:
        link.wait_heartbeat()
        assert link.request_streams() == "interval"
        items = mission_to_items(mission_from_enu_path([[0, 0, 10.0], [20, 0, 10.0]], HOME))
        link.upload_mission(items)
        link.wait_ready()
        link.set_mode(0)  # STABILIZE: LAND from an intruder would be visible
        assert ap.vehicle.mode == 0
        arm_bytes = []
        link.mav.set_send_callback(lambda msg: arm_bytes.append(bytes(msg.get_msgbuf())))
        link.arm()
        assert link.command(ARM, 0) == 0  # disarm again (signed): accepted
        link.mav.set_send_callback(None)
        assert arm_bytes and not ap.vehicle.armed
        before = ap.signing_counts()
        _attack(others[0])  # keyless
        _attack(others[1])  # another key
        for data in arm_bytes[:1] * 3:  # our own signed ARM, sent again as it was
            others[0].write(data)
        link.recv((), 1.0)  # let the vehicle read it all
        counts = ap.signing_counts()
        assert counts["unsigned"] - before["unsigned"] >= 12
        assert counts["bad_signature"] - before["bad_signature"] >= 12
        assert counts["replayed"] - before["replayed"] >= 3
        assert not ap.vehicle.armed and ap.vehicle.mode == 0
        assert len(ap.store.lists[0]) == len(items)
        assert link.download_mission()[1:] != []  # the signed ground station still works
        link.set_mode(4)
        assert ap.vehicle.mode == 4
    finally:
        stop.set()
        thread.join(timeout=5)
        ap.conn.close()
        link.conn.close()
        for c in others:
            c.close()


def test_a_keyless_client_gets_no_answer_from_a_signed_vehicle():
    key = os.urandom(32)
    port = free_port()
    ap = Autopilot(f"tcpin:127.0.0.1:{port}", SitlConfig(home=HOME, speedup=20.0,
                                                         signing_key=key))
    stop = threading.Event()
    thread = threading.Thread(target=serve, args=(ap, stop), daemon=True)
    thread.start()
    link = Link(f"tcp:127.0.0.1:{port}")
    try:
        link.wait_heartbeat()  # signed heartbeats are readable without the key
        with pytest.raises(LinkError, match="no acknowledgement"):
            link.command(ARM, 1, retries=1)
        assert ap.signing_counts()["unsigned"] >= 2 and not ap.vehicle.armed
    finally:
        stop.set()
        thread.join(timeout=5)
        ap.conn.close()
        link.conn.close()


def test_signing_key_files(tmp_path):
    from cargo_prm.errors import InputError

    hexfile = tmp_path / "k.hex"
    hexfile.write_text("ab" * 32 + "\n")
    assert read_signing_key(hexfile) == bytes.fromhex("ab" * 32)
    raw = tmp_path / "k.bin"
    raw.write_bytes(bytes(range(32)))
    assert read_signing_key(raw) == bytes(range(32))
    (tmp_path / "short").write_text("abcd")
    for bad in (tmp_path / "short", tmp_path / "missing"):
        with pytest.raises(InputError):
            read_signing_key(bad)
    spaced = tmp_path / "k.txt"
    spaced.write_bytes(b" " + b"AB" * 16 + b"\r\n" + b"ab" * 16 + b"\r\n")
    assert read_signing_key(spaced) == bytes.fromhex("ab" * 32)


@pytest.mark.parametrize("content,why", [
    (b"a" * 31 + b"\n", "holds 31 hex digits"),  # 32 bytes, but hex text: not a raw key
    (b"0123456789abcdef" * 2, "holds 32 hex digits"),  # 32 hex characters, no newline
    (b"ab" * 33, "holds 66 hex digits"),
    (bytes(range(33)), "not 33 bytes"),
    (b"", "not 0 bytes"),
])
def test_signing_key_files_are_decided_by_content(tmp_path, content, why):
    from cargo_prm import InputError

    path = tmp_path / "k"
    path.write_bytes(content)
    with pytest.raises(InputError, match=why):
        read_signing_key(path)
    raw = bytes(range(200, 232))  # 32 raw bytes that are not hex text: a raw key
    path.write_bytes(raw)
    assert read_signing_key(path) == raw


def test_sitl_command_takes_a_signing_key(tmp_path, capsys):
    from tests.cli_helpers import one_line, run

    bad = tmp_path / "bad.key"
    bad.write_text("not a key")
    code, _, err = run(capsys, "sitl", "--signing-key", str(bad), "--duration", "1")
    assert code == 2 and "64 hex digits" in one_line(err)
    good = tmp_path / "good.key"
    good.write_text(os.urandom(32).hex())
    code, out, err = run(capsys, "sitl", "--signing-key", str(good), "--duration", "0.5",
                         "--listen", f"tcpin:127.0.0.1:{free_port()}")
    assert code == 0 and "signed" in out, err
