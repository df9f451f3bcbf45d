"""Our SITL lands where the vehicle touches down, a roof included (issue 13 review): a
``--land-on roof`` mission's final descent ends on the roof, disarmed, not in a crash."""

import numpy as np
import pymap3d

import sitl  # noqa: F401  (sets MAVLINK20 before pymavlink loads)
from sitl.autopilot import Autopilot, SitlConfig
from sitl.vehicle import MODES
from tests.sitl_helpers import free_port
from tests.urban.conftest import box_scene
from urban.collision import UrbanChecker
from urban.flight_checks import rest_height


def _autopilot(checker, home_scene):
    home = pymap3d.enu2geodetic(*home_scene, *checker.scene.origin)
    return Autopilot(f"tcpin:127.0.0.1:{free_port()}", SitlConfig(home=home),
                     checker=checker)


def _land_from(ap, enu):
    v = ap.vehicle
    v.state[0, :3] = enu
    v.armed, v.landed = True, False
    ap._set_mode(MODES["LAND"])
    for _ in range(400):  # 40 s of simulated time at most
        ap.advance(0.1)
        if v.landed:
            break
    return v


def test_a_land_over_a_roof_touches_down_on_the_roof_and_disarms():
    checker = UrbanChecker(box_scene([(-100, -100, 0, -98, -98, 1), (98, 98, 0, 100, 100, 1),
                                      (0, 0, 0, 20, 20, 20)]))
    home_scene = np.array([-50.0, -50.0, 0.0])
    ap = _autopilot(checker, home_scene)
    try:
        roof_enu = np.array([60.0, 60.0, 28.0])  # 8 m above the 20 m roof at (10, 10)
        v = _land_from(ap, roof_enu)
        assert v.landed and not v.crashed and not v.armed
        assert abs(v.position[2] - (20.0 + rest_height(checker))) < 0.05
        assert np.allclose(v.position[:2], roof_enu[:2], atol=1.0)
    finally:
        ap.conn.close()


def test_a_land_over_open_ground_still_ends_on_the_ground():
    checker = UrbanChecker(box_scene([(-100, -100, 0, -98, -98, 1), (98, 98, 0, 100, 100, 1),
                                      (0, 0, 0, 20, 20, 20)]))
    ap = _autopilot(checker, np.array([-50.0, -50.0, 0.0]))
    try:
        v = _land_from(ap, np.array([10.0, 0.0, 8.0]))  # over the lot, beside the building
        assert v.landed and not v.crashed and not v.armed
        assert abs(v.position[2]) < 0.05
    finally:
        ap.conn.close()
