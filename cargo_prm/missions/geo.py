"""ENU <-> WGS84 (pymap3d), vectorised over arrays. ENU: x east, y north, z up, metres."""

from __future__ import annotations

import numpy as np


def enu_to_geodetic(e, n, u, lat0: float, lon0: float, alt0: float):
    """ENU metres at origin (lat0, lon0 degrees, alt0 metres above the WGS84 ellipsoid/MSL as
    given) -> latitude, longitude (degrees), altitude (same datum as ``alt0``)."""
    import pymap3d

    return pymap3d.enu2geodetic(np.asarray(e, float), np.asarray(n, float), np.asarray(u, float),
                                lat0, lon0, alt0)


def geodetic_to_enu(lat, lon, alt, lat0: float, lon0: float, alt0: float) -> np.ndarray:
    """Latitude, longitude (degrees), altitude -> (n, 3) ENU metres at the origin."""
    import pymap3d

    e, n, u = pymap3d.geodetic2enu(np.asarray(lat, float), np.asarray(lon, float),
                                   np.asarray(alt, float), lat0, lon0, alt0)
    return np.stack([np.atleast_1d(e), np.atleast_1d(n), np.atleast_1d(u)], axis=1)
