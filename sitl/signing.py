"""MAVLink 2 message signing on the vehicle's side: with a key, the vehicle signs what it sends
and ignores every message that is unsigned, wrongly signed or replayed (a timestamp not newer
than the last one of its link, system and component, or over a minute old for a new stream),
counting each kind. As on ArduPilot, RADIO_STATUS is the one message accepted unsigned.
"""

from __future__ import annotations

import struct
import time

UNSIGNED_OK = {109}  # RADIO_STATUS (radios cannot sign)
EPOCH_2015 = 1420070400


def signing_timestamp() -> int:
    """Now, in MAVLink signing units: 10 microseconds since 2015-01-01 00:00:00 UTC."""
    return int((time.time() - EPOCH_2015) * 100_000)


class SigningGuard:
    """Turns signing on for a pymavlink connection and counts what it rejects."""

    def __init__(self, conn, key: bytes) -> None:
        if len(key) != 32:
            raise ValueError("a MAVLink 2 signing key is 32 bytes")
        self.counts = {"unsigned": 0, "bad_signature": 0, "replayed": 0}
        self.conn = conn
        conn.setup_signing(key, sign_outgoing=True, initial_timestamp=signing_timestamp(),
                           allow_unsigned_callback=lambda mav, msg_id: msg_id in UNSIGNED_OK)
        mav = conn.mav
        original = mav.check_signature

        def check(msgbuf, src_system, src_component):
            stamp = struct.unpack("<IH", bytes(msgbuf[-12:-6]))
            stamp = stamp[0] + (stamp[1] << 32)
            stream = (msgbuf[-13], src_system, src_component)
            last = mav.signing.stream_timestamps.get(stream)
            replay = (stamp <= last) if last is not None else \
                stamp + 6_000_000 < mav.signing.timestamp
            ok = original(msgbuf, src_system, src_component)
            if not ok:
                self.counts["replayed" if replay else "bad_signature"] += 1
            return ok

        mav.check_signature = check

    def refresh(self) -> dict:
        """The counts so far: pymavlink's reject count holds unsigned and badly signed ones."""
        signing = self.conn.mav.signing
        bad = self.counts["bad_signature"] + self.counts["replayed"]
        self.counts["unsigned"] = max(signing.reject_count - bad, 0)
        return dict(self.counts)
