"""Roadmap queries: connect start and goal through the local planner, then a shortest path.

The start and goal are joined to the roadmap with the same local planner and the same
connection rule that built it (every node within the connection distance, or the k nearest),
then Dijkstra (``scipy.sparse.csgraph``) finds the cheapest path. ``objective="reliability"``
instead maximises the product of edge success rates (PRM-RL's most-reliable path).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from cargo_prm.errors import InputError, NoPathError
from cargo_prm.local_planner import LocalPlanner
from cargo_prm.roadmap import Roadmap, edge_weights


@dataclass(frozen=True)
class Path:
    """A planned path.

    Attributes:
        waypoints: (p, d) configurations from start to goal (space units; metres).
        node_ids: (p,) roadmap node index of each waypoint, -1 for the start and the goal and
            for points that smoothing kept from neither.
        edge_costs: (p - 1,) planner cost of each leg.
        edge_success: (p - 1,) planner success rate of each leg.
    """

    waypoints: np.ndarray
    node_ids: np.ndarray
    edge_costs: np.ndarray
    edge_success: np.ndarray

    @property
    def length(self) -> float:
        """Sum of straight-line leg lengths (Euclidean, space units)."""
        return float(np.linalg.norm(np.diff(self.waypoints, axis=0), axis=1).sum())

    @property
    def cost(self) -> float:
        """Sum of the planner's leg costs."""
        return float(self.edge_costs.sum())

    @property
    def success_probability(self) -> float:
        """Product of leg success rates: the chance the agent flies the whole path."""
        return float(np.prod(self.edge_success))

    @property
    def n_waypoints(self) -> int:
        return int(len(self.waypoints))


def check_endpoints(space, planner: LocalPlanner, start: np.ndarray, goal: np.ndarray) -> None:
    """Start and goal must be finite, inside ``space`` and collision-free (one batched check);
    raises :class:`InputError` saying which is not. Commands call it before building."""
    dim = space.dim
    pair = (("start", start), ("goal", goal))
    for name, point in pair:
        if point.shape != (dim,) or not np.all(np.isfinite(point)):
            coords = ", ".join(f"{v:g}" for v in point)
            raise InputError(f"{name} must be {dim} finite numbers, got ({coords})")
    both = np.stack([start, goal])
    inside = space.contains(both)
    free = planner.checker.points_free(both) if inside.all() else inside
    for (name, point), is_inside, is_free in zip(pair, inside, free, strict=True):
        coords = ", ".join(f"{v:g}" for v in point)
        if not is_inside:
            lo = ", ".join(f"{v:g}" for v in space.low)
            hi = ", ".join(f"{v:g}" for v in space.high)
            raise InputError(f"{name} ({coords}) is outside the map, which spans ({lo}) to ({hi})")
        if not is_free:
            raise InputError(
                f"{name} ({coords}) is inside an obstacle (or its inflation by the robot "
                "radius); choose a free point"
            )


def _neighbours(roadmap: Roadmap, point: np.ndarray) -> np.ndarray:
    """Roadmap nodes that the connection rule offers to ``point`` (radius and/or k nearest)."""
    tree = roadmap.neighbour_tree()
    scaled = roadmap.space.scaled(point)
    r = roadmap.params.connection_distance
    if roadmap.params.k is not None:
        kk = min(roadmap.params.k, roadmap.n_nodes)
        dist, idx = tree.query(scaled, k=kk, distance_upper_bound=r)
        return np.atleast_1d(idx)[np.isfinite(np.atleast_1d(dist))].astype(np.int64)
    return np.asarray(tree.query_ball_point(scaled, r), dtype=np.int64)


def _attach_both(roadmap: Roadmap, planner: LocalPlanner, start: np.ndarray, goal: np.ndarray):
    """Edges ``start -> node``, ``node -> goal`` and ``start -> goal`` (when within the rule),
    validated in one planner call. Returns ``(ids, cost, rate)`` for start and goal edges and
    ``(cost, rate)`` or None for the direct edge."""
    s_idx = _neighbours(roadmap, start) if roadmap.n_nodes else np.empty(0, np.int64)
    g_idx = _neighbours(roadmap, goal) if roadmap.n_nodes else np.empty(0, np.int64)
    gap = float(roadmap.space.distance(start[None], goal[None])[0])
    with_direct = gap <= roadmap.params.connection_distance
    a = np.concatenate([np.repeat(start[None], s_idx.size, 0), roadmap.nodes[g_idx],
                        start[None][:int(with_direct)]])
    b = np.concatenate([roadmap.nodes[s_idx], np.repeat(goal[None], g_idx.size, 0),
                        goal[None][:int(with_direct)]])
    batch = planner.connect(a, b)
    ok, cost, rate = batch.ok, batch.cost, batch.success_rate
    ns, ng = s_idx.size, g_idx.size
    s_ok, g_ok = ok[:ns], ok[ns:ns + ng]
    start_edges = (s_idx[s_ok], cost[:ns][s_ok], rate[:ns][s_ok])
    goal_edges = (g_idx[g_ok], cost[ns:ns + ng][g_ok], rate[ns:ns + ng][g_ok])
    direct = (float(cost[-1]), float(rate[-1])) if with_direct and ok[-1] else None
    return start_edges, goal_edges, direct


def query(
    roadmap: Roadmap,
    planner: LocalPlanner,
    start: np.ndarray,
    goal: np.ndarray,
    *,
    smooth: bool = False,
    objective: str = "cost",
) -> Path:
    """Plan from ``start`` to ``goal`` over ``roadmap``.

    Args:
        roadmap: a roadmap built with ``planner`` (checked by fingerprint).
        planner: local planner used to attach start and goal (and to smooth).
        start, goal: (d,) configurations in the space's frame.
        smooth: apply :func:`shortcut_smooth` to the result.
        objective: ``"cost"`` (shortest by edge cost) or ``"reliability"`` (highest product of
            edge success rates, ties broken by cost).

    Raises:
        InputError: start or goal outside the space or in collision, unknown objective.
        NoPathError: start or goal cannot be attached, or they lie in different components.
    """
    if objective not in ("cost", "reliability"):
        raise InputError(f"objective must be 'cost' or 'reliability', not {objective!r}")
    roadmap._check_planner(planner)
    start = np.asarray(start, dtype=float).reshape(-1)
    goal = np.asarray(goal, dtype=float).reshape(-1)
    check_endpoints(roadmap.space, planner, start, goal)

    n = roadmap.n_nodes
    s = n
    (s_ids, s_cost, s_rate), (g_ids, g_cost, g_rate), direct = _attach_both(
        roadmap, planner, start, goal
    )

    if s_ids.size == 0 and direct is None:
        raise NoPathError(_unattached_reason(roadmap, "start", start))
    if g_ids.size == 0 and direct is None:
        raise NoPathError(_unattached_reason(roadmap, "goal", goal))

    def edge_weight(cost: np.ndarray, rate: np.ndarray) -> np.ndarray:
        return edge_weights(objective, cost, rate)

    # Dijkstra from the start over the roadmap plus one appended row (the start's edges); the
    # goal's edges are added afterwards: best = min over goal edges of dist[node] + weight.
    base = roadmap.graph(objective)
    aug = csr_matrix(
        (np.concatenate([base.data, edge_weight(s_cost, s_rate)]),
         np.concatenate([base.indices, s_ids]),
         np.append(base.indptr, base.indptr[-1] + s_ids.size)),
        shape=(n + 1, n + 1),
    )
    dist, pred = dijkstra(aug, directed=True, indices=s, return_predecessors=True)
    via = dist[g_ids] + edge_weight(g_cost, g_rate) if g_ids.size else np.empty(0)
    best = int(np.argmin(via)) if via.size else -1
    best_total = via[best] if via.size else np.inf
    if direct is not None and edge_weight(np.array([direct[0]]),
                                          np.array([direct[1]]))[0] <= best_total:
        return Path(np.stack([start, goal]), np.array([-1, -1]), np.array([direct[0]]),
                    np.array([direct[1]]))
    if not np.isfinite(best_total):
        raise NoPathError(
            f"start and goal are not connected through the roadmap ({roadmap.n_nodes} nodes, "
            f"{roadmap.n_edges} edges, {roadmap.components()[0]} components); add nodes or "
            "raise the connection distance"
        )
    order = [int(g_ids[best])]
    while order[-1] != s:
        order.append(int(pred[order[-1]]))
    inner = np.asarray(order[::-1][1:], dtype=np.int64)  # roadmap nodes, first to last
    edge_id = roadmap.edge_lookup(inner[:-1], inner[1:])
    first = int(np.flatnonzero(s_ids == inner[0])[0])
    leg_cost = np.concatenate([[s_cost[first]], roadmap.cost[edge_id], [g_cost[best]]])
    leg_rate = np.concatenate([[s_rate[first]], roadmap.success_rate[edge_id], [g_rate[best]]])
    pts = np.concatenate([start[None], roadmap.nodes[inner], goal[None]])
    node_ids = np.concatenate([[-1], inner, [-1]])
    path = Path(pts, node_ids, leg_cost, leg_rate)
    return shortcut_smooth(path, planner) if smooth else path


def _unattached_reason(roadmap: Roadmap, name: str, point: np.ndarray) -> str:
    coords = ", ".join(f"{v:g}" for v in point)
    r = roadmap.params.connection_distance
    rule = f"within the connection distance {r:g}" if math.isfinite(r) else "reachable"
    return (
        f"no roadmap node {rule} of the {name} ({coords}) can be connected to it; add nodes or "
        "raise the connection distance"
    )


def shortcut_smooth(path: Path, planner: LocalPlanner) -> Path:
    """Greedy shortcutting: from each kept waypoint jump to the farthest later waypoint that the
    local planner connects directly. Only shortcuts the planner accepts are kept, so the result
    is as valid as the input. All candidate shortcuts from one waypoint go in one batch."""
    wps = path.waypoints
    p = len(wps)
    if p <= 2:
        return path
    keep = [0]
    costs: list[float] = []
    rates: list[float] = []
    i = 0
    while i < p - 1:
        later = np.arange(i + 1, p)
        batch = planner.connect(np.repeat(wps[i][None], later.size, axis=0), wps[later])
        ok = np.flatnonzero(batch.ok)
        if ok.size == 0:  # a stochastic planner may refuse its own edge: keep the original leg
            j, c, r = i + 1, path.edge_costs[i], path.edge_success[i]
        else:
            best = ok[-1]
            j, c, r = int(later[best]), batch.cost[best], batch.success_rate[best]
            if j == i + 1:
                c, r = path.edge_costs[i], path.edge_success[i]
        keep.append(j)
        costs.append(float(c))
        rates.append(float(r))
        i = j
    idx = np.asarray(keep)
    return Path(wps[idx], path.node_ids[idx], np.asarray(costs), np.asarray(rates))
