"""Indoor robots on 2-D occupancy maps, planned with the cargo_prm roadmap core."""

from indoor.grid_checker import GridChecker
from indoor.occupancy import OccupancyMap, inflate

__all__ = ["GridChecker", "OccupancyMap", "inflate"]
