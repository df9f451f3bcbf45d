"""The flight's progress: plain periodic lines (no carriage returns) when not on a terminal,
nothing with --quiet (cargo_prm.flight._flight_progress)."""

import io

import numpy as np

from cargo_prm.flight import _flight_progress
from cargo_prm.missions import mission_from_enu_path
from cargo_prm.progress import Progress

HOME = (47.3769, 8.5417, 408.0)


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _fly(progress: Progress, clock: FakeClock, swing: bool = True) -> None:
    mission = mission_from_enu_path(np.array([[0, 0, 10.0], [50, 0, 10.0], [100, 0, 10.0]]),
                                    HOME)
    task, show = _flight_progress(progress, mission, ardupilot=False, link_swing=lambda: swing)
    with task:
        for step in range(40):  # 20 s of telemetry at 2 Hz, moving east
            clock.t = 0.5 * step
            row = {"lat": HOME[0], "lon": HOME[1] + 1e-5 * step, "alt_rel": 10.0}
            show({"current": 1 + step // 14, "swing": 1.25}, row)


def test_flight_progress_is_plain_lines_off_a_terminal():
    stream, clock = io.StringIO(), FakeClock()
    _fly(Progress(stream=stream, interval_s=5.0, clock=clock), clock)
    text = stream.getvalue()
    lines = text.splitlines()
    assert "\r" not in text
    assert 3 <= len(lines) <= 6  # one line per 5 s of the 20 s, and a closing line
    assert lines[0].startswith("flying: ") and "/" in lines[0] and "items" in lines[0]
    assert "next " in lines[0] and "alt 10.0 m" in lines[0] and "swing 1.2 deg" in lines[0]
    assert lines[-1].startswith("flying: done")


def test_flight_progress_leaves_out_an_unreported_swing_and_honours_quiet():
    stream, clock = io.StringIO(), FakeClock()
    _fly(Progress(stream=stream, interval_s=5.0, clock=clock), clock, swing=False)
    assert stream.getvalue() and "swing" not in stream.getvalue()
    stream, clock = io.StringIO(), FakeClock()
    _fly(Progress(stream=stream, quiet=True, clock=clock), clock)
    assert stream.getvalue() == ""
