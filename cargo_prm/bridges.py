"""Query-time bridge nodes around a poorly connected start or goal.

A roadmap of uniformly sampled nodes leaves thin spots: near the map's edges, its ceiling and
its walls the ball of the connection distance around a point is cut, and a query's start or
goal may find no node in it, or only one or two whose edges the agent then refuses. PRM's
expansion step (Kavraki et al. 1996) samples more nodes where the roadmap is poorly
connected; here it is done at the query, for its two ends only: an end with fewer than
``min_neighbours`` roadmap nodes in its connection rule gets up to ``count`` **bridge nodes**,
drawn uniformly in the ball of the connection distance around it (in the space's metric),
inside the space, collision-free, and each within the connection distance of at least one
roadmap node. The query then offers ``end -> bridge -> node`` (``node -> bridge -> end`` at
the goal) besides the direct attachments; bridge edges are judged by the local planner like
any start or goal edge and, like them, are not kept in the roadmap.

The draw is a function of the end's coordinates alone (its bytes seed the generator), so a
query is answered the same way every time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cargo_prm.errors import InputError


@dataclass(frozen=True)
class BridgeRule:
    """When and how many bridge nodes a query's end gets (module docstring).

    Attributes:
        min_neighbours: an end with fewer roadmap nodes in its connection rule gets bridges.
        count: bridge nodes kept per such end.
        rounds: sampling rounds (of ``8 * count`` points each) before giving up with fewer.
    """

    min_neighbours: int = 3
    count: int = 16
    rounds: int = 20

    def __post_init__(self) -> None:
        if self.min_neighbours < 1 or self.count < 1 or self.rounds < 1:
            raise InputError("bridge nodes need min_neighbours, count and rounds of 1 or more")


def end_generator(point: np.ndarray) -> np.random.Generator:
    """The generator of the bridges around ``point``: seeded by its float64 bytes only."""
    words = np.frombuffer(np.ascontiguousarray(point, dtype=np.float64).tobytes(),
                          dtype=np.uint32)
    return np.random.default_rng(words.tolist())


def bridge_nodes(roadmap, checker, point: np.ndarray, rule: BridgeRule) -> np.ndarray:
    """(k, d) bridge nodes (k <= ``rule.count``) around ``point`` for ``roadmap``: in its
    space, free for ``checker``, within its connection distance of ``point`` and of at least
    one of its nodes. Empty with a connection rule without a finite distance (k nearest:
    every end has neighbours) or an empty roadmap."""
    r = float(roadmap.params.connection_distance)
    dim = roadmap.space.dim
    if not math.isfinite(r) or roadmap.n_nodes == 0:
        return np.empty((0, dim))
    space = roadmap.space
    point = np.asarray(point, dtype=float).reshape(-1)
    # a box around the ball in the space's units: weight w stretches a coordinate by sqrt(w)
    half = r / np.sqrt(space.weights)
    lo = np.maximum(space.low, point - half)
    hi = np.minimum(space.high, point + half)
    rng = end_generator(point)
    tree = roadmap.neighbour_tree()
    kept = np.empty((0, dim))
    for _ in range(rule.rounds):
        cand = rng.uniform(lo, hi, size=(8 * rule.count, dim))
        cand = cand[space.distance(cand, point[None]) <= r]
        if len(cand):
            near = tree.query(space.scaled(cand), k=1, distance_upper_bound=r)[0]
            cand = cand[np.isfinite(near)]
        if len(cand):
            cand = cand[np.asarray(checker.points_free(cand), dtype=bool)]
        kept = np.concatenate([kept, cand])[:rule.count]
        if len(kept) >= rule.count:
            break
    return kept
