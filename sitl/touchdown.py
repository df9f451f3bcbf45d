"""Where the simulated vehicle touches down: the scene surface below it while it lands.

ArduPilot lands when its land detector sees touchdown, wherever that is: on the ground at home,
or on the roof a delivery lands on (``plan --land-on roof``). Our vehicle model
(:class:`sitl.vehicle.Vehicle`) touches down when its height in the home east-north-up frame
reaches ``Vehicle.floor``; this module gives that floor from the scene while the vehicle is in a
landing phase (LAND or RTL mode, or a mission's NAV_LAND item): the first building surface
straight below the quadrotor plus the height at which its load rests on it
(:func:`urban.flight_checks.rest_height`), or the ground (0 m, home's level) where no roof lies
below. Outside landing phases contact with a building stays a crash, as before.
"""

from __future__ import annotations

import numpy as np

from sitl.vehicle import MODES


def landing_floor(autopilot) -> float:
    """Touchdown height (metres, up in the home ENU frame) for ``autopilot``'s vehicle now."""
    v, checker = autopilot.vehicle, autopilot.checker
    landing = v.mode in (MODES["LAND"], MODES["RTL"]) or autopilot._landing_item()
    if checker is None or not landing:
        return 0.0
    from urban.flight_checks import rest_height

    enu = v.position
    scene = autopilot._scene_point(enu)
    roof = checker.roof_below(scene[None])[0]
    if not np.isfinite(roof):
        return 0.0
    # the same vertical offset between the two frames at this point (a projected CRS keeps
    # heights): the roof's height in the home frame
    return max(0.0, float(enu[2] - (scene[2] - roof - rest_height(checker))))
