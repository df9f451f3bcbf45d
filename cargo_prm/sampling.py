"""Node samplers for narrow passages (robot-agnostic): the bridge test and its flank nodes.

Uniform sampling puts few nodes in narrow passages (a door is a small share of the free
space), so a roadmap often has no short edge through them. The **bridge test** (Hsu et al.,
2003, "The bridge test for sampling narrow passages with probabilistic roadmap planners")
draws a configuration ``x1`` in collision, a second one ``x2 = x1 + N(0, sigma^2 I)`` and
keeps the midpoint of the bridge when ``x1`` and ``x2`` are both in collision and the midpoint
is free: the midpoint then lies in a gap narrower than about the bridge's length, between two
obstacles.

**Flank nodes**: the bridge joins the gap's two sides, so the passage runs across it. Each
bridge midpoint ``m`` with unit bridge direction ``u`` also offers the two points
``m +- flank * w`` with ``w`` perpendicular to ``u`` (in 2-D the passage's normal; in more
dimensions a random direction orthogonal to ``u``). The midpoint is kept only when it lies in
a passage (:func:`passages`): both flanks free and joined by a free straight segment through
``m``; bridges at corners and wall ends fail that and are dropped. A kept midpoint enters the
roadmap with both flanks, so a local planner finds short edges that cross the gap straight
(flank -> flank through ``m``, or flank -> ``m`` -> flank), approaching it along its normal.

:class:`NodeSampler` mixes the two: ``uniform`` (plain rejection sampling in the free space,
:func:`cargo_prm.roadmap.sample_free`) or ``bridge`` (a share ``bridge_share`` of the nodes
from passage midpoints and their flanks, or from bare bridge midpoints when ``flank`` is 0; the
rest uniform). Everything is vectorised in rounds; every draw comes from the ``rng`` given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cargo_prm.collision import CollisionChecker
from cargo_prm.errors import InputError
from cargo_prm.space import Space

SAMPLERS = ("uniform", "bridge")


def perpendicular(u: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Unit vectors (n, d) perpendicular to the unit rows of ``u`` (n, d): in 2-D ``u`` turned
    by +90 degrees (no draw); in more dimensions a random direction of ``u``'s orthogonal
    complement. In 1-D there is none (InputError)."""
    u = np.atleast_2d(np.asarray(u, dtype=float))
    n, d = u.shape
    if d < 2:
        raise InputError("flank nodes need at least 2 dimensions")
    if d == 2:
        return np.column_stack([-u[:, 1], u[:, 0]])
    w = rng.normal(size=(n, d))
    w -= np.sum(w * u, axis=1, keepdims=True) * u
    norm = np.linalg.norm(w, axis=1, keepdims=True)
    return w / np.maximum(norm, 1e-12)


def bridge_points(space: Space, checker: CollisionChecker, n: int, rng: np.random.Generator,
                  sigma: float, max_rounds: int = 200) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``n`` bridge-test midpoints (space units) and their unit bridge directions, both
    (k, d), k <= n (fewer when ``max_rounds`` rounds found fewer: a map without narrow gaps).

    ``sigma``: standard deviation of the bridge's length per axis (space units; pick about the
    width of the gaps to find: a gap wider than about 2.5 sigma is rarely bridged)."""
    if not (sigma > 0):
        raise InputError(f"the bridge length sigma must be positive, got {sigma}")
    mids, dirs = [], []
    have = drawn = 0
    for _ in range(max_rounds):
        if have >= n:
            break
        # round size from the yield so far (bridges per draw), at least 256 draws
        rate = max(have / drawn, 1e-4) if have else 1e-3
        batch = int(min(max(256, 1.2 * (n - have) / rate), 4_000_000))
        drawn += batch
        x1 = space.sample(batch, rng)
        x1 = x1[~checker.points_free(x1)]
        if not len(x1):
            continue
        x2 = x1 + rng.normal(scale=sigma, size=x1.shape)
        inside = space.contains(x2)
        x1, x2 = x1[inside], x2[inside]
        both = ~checker.points_free(x2)
        x1, x2 = x1[both], x2[both]
        mid = 0.5 * (x1 + x2)
        keep = checker.points_free(mid)
        x1, x2, mid = x1[keep], x2[keep], mid[keep]
        take = min(len(mid), n - have)
        if take:
            u = x2[:take] - x1[:take]
            mids.append(mid[:take])
            dirs.append(u / np.linalg.norm(u, axis=1, keepdims=True))
            have += take
    if not mids:
        return np.empty((0, space.dim)), np.empty((0, space.dim))
    return np.concatenate(mids), np.concatenate(dirs)


def passages(checker: CollisionChecker, space: Space, mids: np.ndarray, dirs: np.ndarray,
             flank: float, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray,
                                                            np.ndarray]:
    """The bridge midpoints that lie in a passage: both flank nodes ``mid +- flank * w`` (w
    perpendicular to the bridge direction) free and joined by a free straight segment through
    ``mid``. Returns the kept midpoints and their ``+`` and ``-`` flanks, each (k, d).

    A midpoint at a corner or at the end of a wall (where bridges also land) has an obstacle
    on at least one flank side and is dropped; a door in a wall keeps its midpoints."""
    d = space.dim
    if not len(mids):
        return np.empty((0, d)), np.empty((0, d)), np.empty((0, d))
    w = perpendicular(dirs, rng)
    plus, minus = mids + flank * w, mids - flank * w
    ok = space.contains(plus) & space.contains(minus)
    ok &= checker.points_free(plus) & checker.points_free(minus)
    ok[ok] = checker.segments_free(plus[ok], minus[ok])
    return mids[ok], plus[ok], minus[ok]


@dataclass(frozen=True)
class NodeSampler:
    """How roadmap nodes are drawn.

    Attributes:
        kind: ``uniform`` (rejection sampling in the free space) or ``bridge`` (a share of the
            nodes from bridge tests and their flank nodes, the rest uniform).
        bridge_share: share of the nodes drawn by bridge tests (midpoints and flanks), in
            [0, 1]; ``bridge`` only. The uniform rest keeps the roadmap's coverage.
        sigma: standard deviation of a bridge's length per axis (space units, metres indoors).
        flank: distance of the flank nodes from their midpoint along the passage's normal
            (space units); 0 for none.
    """

    kind: str = "uniform"
    bridge_share: float = 0.1
    sigma: float = 0.6
    flank: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in SAMPLERS:
            raise InputError(f"unknown sampler {self.kind!r}; use one of {', '.join(SAMPLERS)}")
        if not (0.0 <= self.bridge_share <= 1.0):
            raise InputError(f"the bridge share must lie in [0, 1], got {self.bridge_share}")
        if not (self.sigma > 0):
            raise InputError(f"the bridge length sigma must be positive, got {self.sigma}")
        if not (self.flank >= 0 and math.isfinite(self.flank)):
            raise InputError(f"the flank distance must be finite and >= 0, got {self.flank}")

    def describe(self) -> dict:
        """Plain-JSON description (for roadmap headers and reports)."""
        if self.kind == "uniform":
            return {"kind": "uniform"}
        return {"kind": "bridge", "bridge_share": self.bridge_share, "sigma": self.sigma,
                "flank": self.flank}

    def sample(self, space: Space, checker: CollisionChecker, n: int,
               rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """``n`` free nodes (n, d) and their origin (n,) int8: 0 uniform, 1 bridge midpoint,
        2 flank node. Bridge nodes come first; when the bridges find fewer than their share
        (few narrow gaps), uniform nodes make up the rest."""
        from cargo_prm.roadmap import sample_free

        if n < 1:
            raise InputError(f"the number of nodes must be at least 1, got {n}")
        parts, origin = [], []
        n_bridge = 0 if self.kind == "uniform" else int(round(self.bridge_share * n))
        if n_bridge:
            nodes, kinds = self._bridge_nodes(space, checker, n_bridge, rng)
            parts.append(nodes)
            origin.append(kinds)
        have = sum(len(p) for p in parts)
        if n - have:
            parts.append(sample_free(space, _CheckerOnly(checker), n - have, rng))
            origin.append(np.zeros(n - have, dtype=np.int8))
        return np.concatenate(parts), np.concatenate(origin)


    def _bridge_nodes(self, space: Space, checker: CollisionChecker, n: int,
                      rng: np.random.Generator, max_rounds: int = 50
                      ) -> tuple[np.ndarray, np.ndarray]:
        """Up to ``n`` bridge nodes and their origin codes: midpoints alone (``flank`` 0), or
        passage midpoints each with its two flanks, in rounds until ``n`` or ``max_rounds``."""
        if self.flank == 0:
            mids, _ = bridge_points(space, checker, n, rng, self.sigma)
            return mids, np.ones(len(mids), dtype=np.int8)
        got: list[np.ndarray] = []
        have = 0
        for _ in range(max_rounds):
            if have >= n:
                break
            want = int(math.ceil((n - have) / 3))
            mids, dirs = bridge_points(space, checker, 4 * want, rng, self.sigma, max_rounds=4)
            m, plus, minus = passages(checker, space, mids, dirs, self.flank, rng)
            if len(m):
                got.append(np.stack([m, plus, minus], axis=1).reshape(-1, space.dim))
                have += 3 * len(m)
        if not got:
            return np.empty((0, space.dim)), np.empty(0, dtype=np.int8)
        nodes = np.concatenate(got)[:n]
        kinds = np.tile(np.array([1, 2, 2], dtype=np.int8), len(nodes) // 3 + 1)[:len(nodes)]
        return nodes, kinds


class _CheckerOnly:
    """What :func:`cargo_prm.roadmap.sample_free` asks of a planner: its checker."""

    def __init__(self, checker: CollisionChecker) -> None:
        self.checker = checker
