"""An indoor planning world: a map, its inflation by the robot radius, checker and planner."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cargo_prm.local_planner import StraightLine
from cargo_prm.resources import scenes_dir
from cargo_prm.space import Space
from indoor.grid_checker import GridChecker
from indoor.map_io import load_map
from indoor.occupancy import OccupancyMap, inflate

DEFAULT_MAP = "indoor/env2.txt"
DEFAULT_START = (3.0, 3.0)
DEFAULT_GOAL = (23.0, 23.0)
DEFAULT_ROBOT_RADIUS = 0.2  # metres; rounds up to one cell on the 1-unit maps


def default_map_path() -> Path:
    return scenes_dir() / DEFAULT_MAP


@dataclass(frozen=True)
class IndoorWorld:
    """Everything PRM-SL needs on one map.

    Attributes:
        raw: the map as loaded.
        inflated: the map inflated by ``robot_radius`` (what the checker sees).
        robot_radius: metres.
        checker: grid collision checker on the inflated map.
        planner: straight-line local planner.
    """

    raw: OccupancyMap
    inflated: OccupancyMap
    robot_radius: float
    checker: GridChecker
    planner: StraightLine

    @property
    def space(self) -> Space:
        return self.planner.space

    @classmethod
    def load(
        cls,
        map_path: str | Path | None = None,
        robot_radius: float = DEFAULT_ROBOT_RADIUS,
        resolution: float | None = None,
        warn=None,
    ) -> IndoorWorld:
        """Load ``map_path`` (default env2), inflate it by ``robot_radius`` (m); ``warn`` gets
        one-line warnings about a map that looks wrong (see :func:`indoor.map_io.load_map`)."""
        raw = load_map(default_map_path() if map_path is None else map_path, resolution,
                       warn=warn)
        return cls.from_map(raw, robot_radius)

    @classmethod
    def from_map(cls, raw: OccupancyMap, robot_radius: float) -> IndoorWorld:
        inflated = inflate(raw, robot_radius)
        if inflated.occupied.all():
            from cargo_prm.errors import InputError

            what = "is fully occupied" if raw.occupied.all() else \
                f"inflated by the robot radius {robot_radius:g} m is fully occupied"
            raise InputError(f"map {raw.source} {what}: no free cell to plan in; check the map "
                             "or lower --robot-radius")
        checker = GridChecker(inflated)
        return cls(raw, inflated, robot_radius, checker, StraightLine(inflated.space(), checker))

    def meta(self) -> dict:
        return {
            "robot": "indoor",
            "map": self.raw.source,
            "resolution": self.raw.resolution,
            "origin": list(self.raw.origin),
            "robot_radius": self.robot_radius,
            "frame": "map frame: x right, y up, metres",
        }
