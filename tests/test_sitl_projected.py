"""The simulated autopilot places its vehicle in a projected-CRS scene through WGS84 (grid north
is not true north), so its crash check looks where the vehicle is."""

import numpy as np
import pymap3d

import sitl  # noqa: F401  (sets MAVLINK20 before pymavlink loads)
from sitl.autopilot import Autopilot, SitlConfig
from tests.sitl_helpers import free_port
from urban.world import UrbanWorld


def test_vehicle_position_maps_into_a_utm_scene_exactly():
    world = UrbanWorld.load("helsinki")
    frame = world.scene.geo_frame()
    home_scene = np.array([-367.0, -525.0, 0.0])  # the default start's ground point
    home = tuple(float(v[0]) for v in frame.to_geodetic(home_scene[None]))
    ap = Autopilot(f"tcpin:127.0.0.1:{free_port()}", SitlConfig(home=home),
                   checker=world.checker)
    try:
        far = np.array([336.0, 630.0, 20.0])  # the default goal, 1.36 km away
        lat, lon, alt = (v[0] for v in frame.to_geodetic(far[None]))
        enu = np.array(pymap3d.geodetic2enu(lat, lon, alt, *home), dtype=float)
        assert np.allclose(ap._scene_point(enu), far, atol=0.01)
        assert np.linalg.norm(enu + ap.scene_offset - far) > 20.0  # what adding ENU did
    finally:
        ap.conn.close()
