"""The local-planner seam and PRM-SL's straight-line planner.

A local planner answers, for a batch of ordered pairs ``(a[i], b[i])``: can the robot travel from
``a[i]`` to ``b[i]``, at what cost, and with what success rate. PRM-SL's answer is geometric (the
straight segment is free); PRM-RL's comes from rolling out a learned policy many times.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from cargo_prm.collision import CollisionChecker
from cargo_prm.space import Space


@dataclass(frozen=True)
class EdgeBatch:
    """Verdicts for m candidate edges.

    Attributes:
        ok: bool (m,), the edge is kept in the roadmap.
        cost: float (m,), traversal cost (metres for straight lines; may be time for policies).
            Meaningful only where ``ok``.
        success_rate: float (m,) in [0, 1], the fraction of trials that reached the end.
    """

    ok: np.ndarray
    cost: np.ndarray
    success_rate: np.ndarray

    def __post_init__(self) -> None:
        m = np.shape(self.ok)[0]
        if np.shape(self.cost) != (m,) or np.shape(self.success_rate) != (m,):
            raise ValueError("EdgeBatch arrays must all have shape (m,)")


@runtime_checkable
class LocalPlanner(Protocol):
    """Connects configurations.

    Attributes:
        space: the configuration space.
        checker: the collision checker used for node sampling and for shortcut smoothing.
        symmetric: True when ``connect(a, b)`` equals ``connect(b, a)``; a roadmap built with an
            asymmetric planner stores directed edges.
    """

    space: Space
    checker: CollisionChecker
    symmetric: bool

    def connect(self, a: np.ndarray, b: np.ndarray) -> EdgeBatch:
        """(m, d) starts and (m, d) ends -> verdict for each ordered pair."""
        ...

    def fingerprint(self) -> str:
        """Digest of the planner's settings and its checker's map."""
        ...


class StraightLine:
    """PRM-SL: an edge exists where the straight segment is collision-free; cost is its length.

    Args:
        space: configuration space (its metric gives the cost).
        checker: decides segment validity exactly.
        max_distance: optional longest edge (same units as the space); longer pairs are refused.
    """

    symmetric = True

    def __init__(
        self, space: Space, checker: CollisionChecker, max_distance: float | None = None
    ) -> None:
        self.space = space
        self.checker = checker
        self.max_distance = max_distance

    def connect(self, a: np.ndarray, b: np.ndarray) -> EdgeBatch:
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        cost = self.space.distance(a, b)
        if self.max_distance is None:
            ok = np.asarray(self.checker.segments_free(a, b), dtype=bool)
        else:
            ok = cost <= self.max_distance
            idx = np.flatnonzero(ok)
            ok[idx] = self.checker.segments_free(a[idx], b[idx])
        return EdgeBatch(ok=ok, cost=cost, success_rate=ok.astype(float))

    def connect_indexed(self, nodes: np.ndarray, pairs: np.ndarray) -> EdgeBatch:
        """``connect(nodes[pairs[:, 0]], nodes[pairs[:, 1]])`` for (n, d) free nodes (a
        roadmap's) and (m, 2) index pairs. A checker with ``segments_free_indexed`` (free,
        Euclidean length) answers without gathered copies of the ends when that length is the
        space's metric (unit weights, 2-D) and no ``max_distance`` is set; one with
        ``segments_free_from_free`` skips re-checking the (free) ends."""
        fused = getattr(self.checker, "segments_free_indexed", None)
        if fused is not None and self.max_distance is None and self.space.dim == 2 \
                and np.all(self.space.weights == 1.0):
            ok, cost = fused(nodes, pairs)
            return EdgeBatch(ok=ok, cost=cost, success_rate=ok.astype(float))
        from_free = getattr(self.checker, "segments_free_from_free", None)
        if from_free is not None:  # roadmap nodes are free: only the sweep between them
            a, b = nodes[pairs[:, 0]], nodes[pairs[:, 1]]
            cost = self.space.distance(a, b)
            ok = cost <= self.max_distance if self.max_distance is not None \
                else np.ones(len(a), dtype=bool)
            idx = np.flatnonzero(ok)
            ok[idx] = from_free(a[idx], b[idx])
            return EdgeBatch(ok=ok, cost=cost, success_rate=ok.astype(float))
        return self.connect(nodes[pairs[:, 0]], nodes[pairs[:, 1]])

    def fingerprint(self) -> str:
        text = f"StraightLine(max_distance={self.max_distance})|{self.checker.fingerprint()}"
        return hashlib.sha256(text.encode()).hexdigest()[:32]
