"""Room at a query's ends for the swing-free agent's own position tolerance.

The agent holds a point at rest only to within its arrival radius (the task's
``goal_radius``, 0.5 m): it arrives at a delivery point anywhere inside that radius and
settles there, and it sits at a start the same way before it leaves. A start or goal is
therefore admissible for PRM-RL only if the vehicle's volume (quadrotor, cable and load
hanging straight down, each already grown by the vehicle's 0.5 m safety margin) keeps that
radius of room from every building: then every at-rest pose inside the tolerance is free.

Why it is a rule and not left to the rollouts: on selection seeds 10,102-10,121
(``python tools/urban_end_study.py --seeds 10102 10121 --end-radius 1``), of the 2,000 random
1 km queries, 11 found no path, every one with an end closer than 0.85 m of room; 9 had less
than this 0.5 m. Their edges' rollouts touched the building or crossed the clearance
margin while the agent took off or settled: no roadmap can give such an end an edge the
agent flies. Asking for the room up front turns a search of tens of seconds that ends in
"no path" into an immediate error that says what to move.
"""

from __future__ import annotations

import numpy as np

from cargo_prm.errors import InputError
from urban.dynamics import hover_state
from urban.rollout_checks import SweptVehicleCheck
from urban.swingfree import TaskConfig

END_ROOM = TaskConfig().goal_radius  # m, the agent's at-rest position tolerance


def ends_have_room(checker, points: np.ndarray, room: float = END_ROOM) -> np.ndarray:
    """(n,) bool: the vehicle hovering at rest at each of (n, 3) ``points`` (scene ENU m; the
    load straight below) keeps ``room`` metres beyond its safety volume from every building."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    states = hover_state(len(points))
    states[:, 0:3] = points
    cable = np.full(len(points), checker.vehicle.cable_length)
    samples = np.stack([states, states])  # a step at rest: two equal samples
    free, clear, _ = SweptVehicleCheck(checker).step_clear(samples, cable,
                                                           np.full(len(points), room))
    return free & clear


def check_end_room(checker, point: np.ndarray, name: str, room: float = END_ROOM) -> None:
    """Raise :class:`InputError` when ``point`` (the ``name``, start or goal) lacks the room
    of :func:`ends_have_room`."""
    if not ends_have_room(checker, point, room)[0]:
        coords = ", ".join(f"{v:.1f}" for v in np.asarray(point, dtype=float))
        raise InputError(f"{name} ({coords}) is closer than {room:g} m (the agent's at-rest "
                         "tolerance) beyond the vehicle's safety volume to a building; move it "
                         "farther from the wall")
