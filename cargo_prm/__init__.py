"""cargo_prm: the robot-agnostic roadmap core of PRM-RL style planning.

The core knows no robot. Robots plug in through three seams:

* :class:`~cargo_prm.space.Space` -- bounds, seeded sampling and the metric;
* :class:`~cargo_prm.collision.CollisionChecker` -- batched point and segment validity;
* :class:`~cargo_prm.local_planner.LocalPlanner` -- can the robot go from ``a`` to ``b``, at what
  cost and how reliably (straight line for PRM-SL, a learned policy for PRM-RL).

:class:`~cargo_prm.roadmap.Roadmap` builds, extends, saves and loads the graph;
:func:`~cargo_prm.query.query` answers start/goal queries over it.
"""

from cargo_prm.collision import CollisionChecker
from cargo_prm.errors import CargoPrmError, InputError, NoPathError, RoadmapFileError
from cargo_prm.local_planner import EdgeBatch, LocalPlanner, StraightLine
from cargo_prm.query import Path, query, shortcut_smooth
from cargo_prm.roadmap import Roadmap
from cargo_prm.rollout import BatchPolicy, BatchSimulator, PolicyRollout
from cargo_prm.space import Space

__all__ = [
    "BatchPolicy",
    "BatchSimulator",
    "PolicyRollout",
    "CargoPrmError",
    "CollisionChecker",
    "EdgeBatch",
    "InputError",
    "LocalPlanner",
    "NoPathError",
    "Path",
    "Roadmap",
    "RoadmapFileError",
    "Space",
    "StraightLine",
    "query",
    "shortcut_smooth",
]
