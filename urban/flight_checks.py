"""Missions checked as they are flown: the take-off column and the final descent.

A delivery mission takes off vertically from home (the ground below the start) to the start,
flies the planned legs, and descends vertically at the goal onto the ground, or onto the roof
below the goal when that is chosen explicitly (``land_on="roof"``). The roadmap checks only the
legs inside the altitude band; these functions check the two vertical moves for the whole
vehicle (quadrotor, cable and load with their safety margin) with the same exact sweeps, from
(or to) the pose where the load's safety sphere rests on the surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cargo_prm.errors import InputError

LAND_ON = ("ground", "roof")
TOUCHDOWN_GAP = 0.01  # metres between the load's safety sphere and the surface at rest


@dataclass(frozen=True)
class FlownEnds:
    """Where the flight starts and ends on a surface (scene metres, z up).

    Attributes:
        home: (3,) the ground point below the start (the mission's home).
        land_z: scene z of the surface the vehicle lands on at the goal.
        land_on: ``"ground"`` or ``"roof"``.
    """

    home: np.ndarray
    land_z: float
    land_on: str


def _fmt(point: np.ndarray) -> str:
    return ", ".join(f"{v:.1f}" for v in point)


def rest_height(checker) -> float:
    """Height of the quadrotor's centre above a surface its load rests on (metres)."""
    return checker.vehicle.below + TOUCHDOWN_GAP


def check_takeoff(checker, start: np.ndarray) -> np.ndarray:
    """The vertical take-off from the ground below ``start`` up to ``start`` is clear; returns
    home (the ground point). :class:`InputError` when home is inside a building or the column
    touches one."""
    start = np.asarray(start, dtype=float)
    ground = checker.scene.ground_z
    home = np.array([start[0], start[1], ground])
    if checker.inside(np.array([home + [0.0, 0.0, 0.05]]))[0]:
        raise InputError(f"home ({_fmt(home)}), the ground below the start where the vehicle "
                         "takes off, is inside a building; move the start over open ground")
    bottom = home + [0.0, 0.0, rest_height(checker)]
    if not checker.sweeps_clear(bottom[None], start[None])[0]:
        roof = checker.roof_below(start[None])[0]
        what = (f"a building (roof at {roof - ground:.1f} m) lies in it" if np.isfinite(roof)
                else "it passes too close to a building for the vehicle and its load")
        raise InputError(f"the vertical take-off from home ({_fmt(home)}) to the start "
                         f"({_fmt(start)}) is blocked: {what}; move the start over open ground")
    return home


def check_landing(checker, goal: np.ndarray, land_on: str = "ground") -> float:
    """The vertical descent from ``goal`` to the ground (or to the roof below it) is clear;
    returns the scene z of the landing surface."""
    if land_on not in LAND_ON:
        raise InputError(f"land on must be one of {', '.join(LAND_ON)}, not {land_on!r}")
    goal = np.asarray(goal, dtype=float)
    ground = checker.scene.ground_z
    roof = checker.roof_below(goal[None])[0]
    if land_on == "roof":
        if not np.isfinite(roof):
            raise InputError(f"there is no roof below the goal ({_fmt(goal)}) to land on; "
                             "move the goal over a roof or land on the ground")
        surface = float(roof)
    else:
        surface = ground
    bottom = np.array([goal[0], goal[1], surface + rest_height(checker)])
    if bottom[2] > goal[2] or not checker.sweeps_clear(goal[None], bottom[None])[0]:
        if land_on == "ground" and np.isfinite(roof):
            raise InputError(f"the final descent from the goal ({_fmt(goal)}) to the ground "
                             f"would land on a roof {roof - ground:.1f} m high; move the goal "
                             "over open ground, or land on that roof with --land-on roof")
        raise InputError(f"the final descent from the goal ({_fmt(goal)}) to the {land_on} "
                         f"at {surface - ground:.1f} m passes too close to a building for the "
                         "vehicle and its load; move the goal")
    return surface


def check_flown_ends(checker, start: np.ndarray, goal: np.ndarray,
                     land_on: str = "ground") -> FlownEnds:
    """Both vertical moves of a delivery: take-off at the start, descent at the goal."""
    home = check_takeoff(checker, start)
    return FlownEnds(home, check_landing(checker, goal, land_on), land_on)
