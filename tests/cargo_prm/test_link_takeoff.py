"""Take-off over a lossy link: a retried MAV_CMD_NAV_TAKEOFF refused because the first one was
carried out (its ACK lost) is not a failure; a real refusal still is."""

import pytest

import cargo_prm.link  # noqa: F401  (sets MAVLINK20 before pymavlink loads)
from cargo_prm.errors import LinkError
from cargo_prm.link_flight import FlightControl


def _mavlink():
    from pymavlink import mavutil

    return mavutil


class StandInLink(FlightControl):
    """The parts of the link takeoff() reads: the vehicle climbs (or not) 1 m per vehicle
    second once ``climbs`` is set; every recv advances the vehicle clock by 0.2 s."""

    def __init__(self, result: int, climbs: bool, landed_state: int | None = None) -> None:
        self.mavutil = _mavlink()
        self.result, self.climbs = result, climbs
        self.t, self.armed, self.landed_state = 0.0, True, landed_state
        self.last_position = {"alt_rel": 0.0}

    def command(self, *args):
        return self.result

    def vehicle_time(self) -> float:
        return self.t

    def recv(self, types, timeout):
        self.t += 0.2
        if self.climbs:
            self.last_position = {"alt_rel": self.last_position["alt_rel"] + 0.2}

    def last_text(self, prefixes=()):
        return "Arming motors"


def test_a_refused_retry_while_the_vehicle_climbs_is_a_take_off():
    m = _mavlink().mavlink
    StandInLink(m.MAV_RESULT_FAILED, climbs=True).takeoff(10.0)  # no error
    StandInLink(m.MAV_RESULT_FAILED, climbs=False,
                landed_state=m.MAV_LANDED_STATE_TAKEOFF).takeoff(10.0)


def test_a_refusal_on_the_ground_is_an_error():
    m = _mavlink().mavlink
    link = StandInLink(m.MAV_RESULT_FAILED, climbs=False,
                       landed_state=m.MAV_LANDED_STATE_ON_GROUND)
    with pytest.raises(LinkError, match="refused to take off .*Arming motors"):
        link.takeoff(10.0)
    assert 3.0 <= link.t < 3.5  # it watched the vehicle for the window, not longer
