"""Indoor robots on 2-D occupancy maps, planned with the cargo_prm roadmap core.

Importing the package registers the gymnasium env ``cargo_prm/DiffDriveNav-v0`` (the
diff-drive robot of :mod:`indoor.nav_env`; its module loads only when the env is made).
"""

import gymnasium as _gym

from indoor.grid_checker import GridChecker
from indoor.occupancy import OccupancyMap, inflate

DIFFDRIVE_ENV_ID = "cargo_prm/DiffDriveNav-v0"
if DIFFDRIVE_ENV_ID not in _gym.registry:
    _gym.register(id=DIFFDRIVE_ENV_ID, entry_point="indoor.nav_env:DiffDriveNavEnv")

__all__ = ["DIFFDRIVE_ENV_ID", "GridChecker", "OccupancyMap", "inflate"]
