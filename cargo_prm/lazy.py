"""Lazy validation (Lazy PRM, Bohlin and Kavraki 2000, applied to PRM-RL).

PRM-RL's cost is edge validation: every candidate edge costs N noisy rollouts of the agent.
Lazy PRM builds the graph **geometrically** (nodes and candidate edges, no local planner) and
validates an edge only when a query's best path uses it:

1. shortest path on the graph of every candidate edge not yet rejected, each weighted by its
   verdict when validated and by an optimistic estimate otherwise;
2. validate that path's not-yet-validated edges with the expensive planner, in one batch;
3. drop the rejected ones and re-plan; stop when a path is fully validated or none is left.

A round may also validate, speculatively in the same batch, the unjudged edges of the next
best paths around the first one's (``paths_per_round``): a batched simulator pays for a round
about as much for a few edges as for dozens, so fewer, larger rounds are faster.

Estimates. An unvalidated edge counts with its :class:`EdgeEstimate`: success rate 1 (never
below the true rate) and a cost no higher than the planner's (for PRM-RL: the distance to the
goal radius at a top speed, seconds; for straight lines: the length). With estimates that never
exceed the truth, the first fully validated path is optimal over the roadmap's validated edges
for every objective here (any other path costs at least its estimate, which is at least the
returned path's), so lazy and eager validation answer a query with the same cost or
reliability (up to ties). With ``objective="reliability"`` and ``prefer_judged``, ties in
reliability go to a path already judged: a round stops as soon as some fully judged path is
as reliable as the best optimistic one (every unjudged edge counting with rate 1), so on a
roadmap whose edges mostly pass every rollout the first judged all-sure path is the answer;
the lazy answer then has the eager one's reliability, but among equally reliable paths not
necessarily the eager one's cost. A speed estimate is only as optimistic as the speed given
(noise may push a robot past its nominal top speed: give the top speed with its noise
margin).

Candidate edges. PRM-RL edges may bend around corners, so by default every pair within the
connection rule (and within the planner's ``max_distance``) is a candidate. Only a planner that
says its edges are straight (``EdgeEstimate.prefilter``) prunes candidates whose straight
segment is blocked.

Cache. Every verdict (ok, cost, success rate, validated flag) is stored per candidate edge and
saved in the roadmap file (``.npz``, plain arrays); later queries and reloads reuse them. The
file's ``edges``/``cost``/``success_rate`` arrays hold the validated, accepted edges only, so a
reader that knows nothing of laziness (:meth:`Roadmap.load`) sees a roadmap whose every edge was
validated. :meth:`LazyRoadmap.validate_all` is the eager (full) validation.
"""

from __future__ import annotations

import json
import time
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path as FilePath

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from cargo_prm.atomic import atomic_write
from cargo_prm.bridges import BridgeRule, bridge_nodes
from cargo_prm.constrained import constrained_shortest_path, reliability_budget
from cargo_prm.errors import InputError, NoPathError, RoadmapFileError
from cargo_prm.local_planner import EdgeBatch, LocalPlanner
from cargo_prm.progress import Progress, resolve
from cargo_prm.query import (
    Path,
    _neighbours,
    _unattached_reason,
    check_endpoints,
    shortcut_smooth,
)
from cargo_prm.roadmap import EDGE_BATCH, Roadmap, edge_weights

LAZY_ARRAYS = ("candidate_edges", "candidate_estimate", "candidate_validated", "candidate_ok",
               "candidate_cost", "candidate_success_rate")
OBJECTIVES = ("cost", "reliability")


@dataclass(frozen=True)
class EdgeEstimate:
    """Optimistic verdict of an edge that has not been validated.

    Attributes:
        speed: None: the estimate is the edge's length in the space's metric (straight lines,
            metres). Else a speed (space units per second) no lower than the planner's: the
            estimate is ``max(length - goal_radius, 0) / speed`` seconds (PRM-RL's cost is the
            mean flight time).
        goal_radius: the planner's arrival tolerance, same units as the space.
        min_cost: no edge costs less than this (e.g. one control step, s).
        prefilter: the planner's edges are straight segments: candidates whose segment the
            checker blocks are dropped at build time. Off for agents that may bend around
            corners.
    """

    speed: float | None = None
    goal_radius: float = 0.0
    min_cost: float = 0.0
    prefilter: bool = False

    def __post_init__(self) -> None:
        if self.speed is not None and not (self.speed > 0):
            raise InputError(f"the estimate's speed must be positive, got {self.speed}")

    def cost(self, planner: LocalPlanner, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(m,) optimistic costs of edges ``a[i] -> b[i]``."""
        d = planner.space.distance(np.atleast_2d(a), np.atleast_2d(b))
        if self.speed is not None:
            d = np.maximum(d - self.goal_radius, 0.0) / self.speed
        return np.maximum(d, self.min_cost)


class DeferredPlanner:
    """The geometric stand-in of ``planner`` for building a lazy roadmap: it accepts every
    candidate (within the planner's ``max_distance`` when it has one; with a clear straight
    segment when the estimate says ``prefilter``) at its estimated cost with success rate 1.
    Same space, checker, symmetry and fingerprint as ``planner``, so the geometric roadmap has
    the nodes and candidate pairs a full build with ``planner`` would try."""

    def __init__(self, planner: LocalPlanner, estimate: EdgeEstimate) -> None:
        self.planner, self.estimate = planner, estimate
        self.space, self.checker = planner.space, planner.checker
        self.symmetric = planner.symmetric

    def fingerprint(self) -> str:
        return self.planner.fingerprint()

    def connect(self, a: np.ndarray, b: np.ndarray) -> EdgeBatch:
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        ok = np.ones(len(a), dtype=bool)
        reach = getattr(self.planner, "max_distance", None)
        if reach is not None:
            ok &= self.space.distance(a, b) <= reach
        if self.estimate.prefilter:
            idx = np.flatnonzero(ok)
            ok[idx] = self.checker.segments_free(a[idx], b[idx])
        return EdgeBatch(ok=ok, cost=self.estimate.cost(self.planner, a, b),
                         success_rate=np.ones(len(a)))


def _validate_pairs(planner: LocalPlanner, nodes: np.ndarray, pairs: np.ndarray,
                    progress: Progress | None = None, what: str = "validating edges"
                    ) -> EdgeBatch:
    """The planner's verdicts on ``nodes[pairs[:, 0]] -> nodes[pairs[:, 1]]``, in batches of
    the planner's ``batch_edges`` (for progress)."""
    m = len(pairs)
    ok, cost, rate = np.zeros(m, dtype=bool), np.full(m, np.inf), np.zeros(m)
    step = max(1, min(EDGE_BATCH, int(getattr(planner, "batch_edges", EDGE_BATCH))))
    indexed = getattr(planner, "connect_indexed", None)
    kept = 0
    with resolve(progress).task(what, total=m, unit="edges") as task:
        for lo in range(0, m, step):
            sl = slice(lo, min(lo + step, m))
            batch = indexed(nodes, pairs[sl]) if indexed is not None else \
                planner.connect(nodes[pairs[sl, 0]], nodes[pairs[sl, 1]])
            ok[sl], cost[sl], rate[sl] = batch.ok, batch.cost, batch.success_rate
            kept += int(np.count_nonzero(batch.ok))
            task.update(sl.stop - sl.start, note=f"{kept:,} kept")
    return EdgeBatch(ok=ok, cost=cost, success_rate=rate)


@dataclass
class LazyRoadmap:
    """A geometric roadmap with a verdict cache per candidate edge.

    Attributes:
        base: the geometric roadmap: nodes, candidate edges (``base.edges``, directed when the
            planner is asymmetric), connection parameters, fingerprint; ``base.cost`` holds the
            estimates.
        validated: bool (m,), the planner has judged the candidate.
        ok: bool (m,), the planner accepted it (meaningful where validated).
        cost: (m,) the planner's cost (inf where not validated or rejected).
        success_rate: (m,) the planner's success rate (where validated).
        stats: counts and timings of the build and of validations (not saved).
    """

    base: Roadmap
    validated: np.ndarray
    ok: np.ndarray
    cost: np.ndarray
    success_rate: np.ndarray
    stats: dict = field(default_factory=dict)

    # ----------------------------------------------------------------------------- building
    @classmethod
    def build(cls, space, planner: LocalPlanner, n_nodes: int, *,
              estimate: EdgeEstimate | None = None, connection_distance: float | None = None,
              k: int | None = None, seed: int = 0, meta: dict | None = None,
              progress: Progress | None = None, memory_limit: float | None = None
              ) -> LazyRoadmap:
        """Sample nodes and list candidate edges exactly as :meth:`Roadmap.build` would with
        ``planner`` (same seed, same nodes, same pairs), validating none of them."""
        estimate = estimate or EdgeEstimate()
        t0 = time.perf_counter()
        base = Roadmap.build(space, DeferredPlanner(planner, estimate), n_nodes,
                             connection_distance=connection_distance, k=k, seed=seed,
                             meta=meta, progress=progress, memory_limit=memory_limit)
        lazy = cls.unvalidated(base)
        lazy.stats = {"build_s": time.perf_counter() - t0, "candidates": base.n_edges}
        return lazy

    @classmethod
    def unvalidated(cls, base: Roadmap) -> LazyRoadmap:
        m = base.n_edges
        return cls(base, np.zeros(m, dtype=bool), np.zeros(m, dtype=bool), np.full(m, np.inf),
                   np.zeros(m))

    @classmethod
    def from_validated(cls, roadmap: Roadmap) -> LazyRoadmap:
        """A fully validated roadmap (an eager build or an old file): its edges are the
        accepted candidates, the rejected ones are gone (never offered again)."""
        m = roadmap.n_edges
        base = Roadmap(roadmap.space, roadmap.nodes, roadmap.edges, roadmap.cost.copy(),
                       np.ones(m), roadmap.directed, roadmap.params, roadmap.fingerprint,
                       dict(roadmap.meta))
        return cls(base, np.ones(m, dtype=bool), np.ones(m, dtype=bool), roadmap.cost.copy(),
                   roadmap.success_rate.copy())

    # ----------------------------------------------------------------------------- verdicts
    @property
    def n_candidates(self) -> int:
        return self.base.n_edges

    @property
    def n_validated(self) -> int:
        return int(np.count_nonzero(self.validated))

    @property
    def complete(self) -> bool:
        """Every candidate has a verdict (the roadmap equals an eager build)."""
        return bool(self.validated.all())

    def record(self, idx: np.ndarray, batch: EdgeBatch) -> None:
        """Store the planner's verdicts ``batch`` on candidates ``idx``."""
        idx = np.asarray(idx, dtype=np.int64)
        self.validated[idx] = True
        self.ok[idx] = batch.ok
        self.cost[idx] = np.where(batch.ok, batch.cost, np.inf)
        self.success_rate[idx] = batch.success_rate
        self.base._graphs = {}

    def validate(self, planner: LocalPlanner, idx: np.ndarray,
                 progress: Progress | None = None) -> int:
        """Validate candidates ``idx`` not validated yet; returns how many were."""
        idx = np.asarray(idx, dtype=np.int64)
        idx = np.unique(idx[~self.validated[idx]])
        if idx.size:
            self.record(idx, _validate_pairs(planner, self.base.nodes, self.base.edges[idx],
                                             progress))
        return int(idx.size)

    def validate_all(self, planner: LocalPlanner, progress: Progress | None = None) -> int:
        """Eager validation of every remaining candidate; returns how many were validated."""
        self.base._check_planner(planner)
        t0 = time.perf_counter()
        done = self.validate(planner, np.flatnonzero(~self.validated), progress)
        self.stats["validate_all_s"] = time.perf_counter() - t0
        return done

    def validated_roadmap(self) -> Roadmap:
        """The roadmap of the validated, accepted edges (what an eager build keeps)."""
        keep = self.validated & self.ok
        b = self.base
        return Roadmap(b.space, b.nodes, b.edges[keep], self.cost[keep],
                       self.success_rate[keep], b.directed, b.params, b.fingerprint,
                       dict(b.meta))

    def summary(self) -> dict:
        s = self.validated_roadmap().summary()
        s.update(candidates=self.n_candidates, validated=self.n_validated,
                 rejected=int(np.count_nonzero(self.validated & ~self.ok)))
        return s

    # ----------------------------------------------------------------------------- files
    def save(self, path: str | FilePath) -> None:
        """Write atomically as a roadmap ``.npz`` (the validated, accepted edges as a plain
        roadmap) plus the candidate arrays with their verdicts; no pickle."""
        plain = self.validated_roadmap()
        header = plain.header()
        header["lazy"] = {"candidates": self.n_candidates, "validated": self.n_validated}
        text = json.dumps(header, sort_keys=True).encode("utf-8")
        with atomic_write(path, "wb") as handle:
            np.savez_compressed(
                handle, header=np.frombuffer(text, dtype=np.uint8),
                nodes=plain.nodes.astype(np.float64), edges=plain.edges.astype(np.int64),
                cost=plain.cost.astype(np.float64),
                success_rate=plain.success_rate.astype(np.float64),
                candidate_edges=self.base.edges.astype(np.int64),
                candidate_estimate=self.base.cost.astype(np.float64),
                candidate_validated=self.validated, candidate_ok=self.ok,
                candidate_cost=self.cost.astype(np.float64),
                candidate_success_rate=self.success_rate.astype(np.float64))

    @classmethod
    def load(cls, path: str | FilePath, expected_fingerprint: str | None = None
             ) -> LazyRoadmap:
        """Read a file written by :meth:`save`, or a plain (fully validated) roadmap file."""
        plain = Roadmap.load(path, expected_fingerprint)
        try:
            with np.load(path, allow_pickle=False) as archive:
                if not set(LAZY_ARRAYS) <= set(archive.files):
                    return cls.from_validated(plain)
                arrays = {key: archive[key] for key in LAZY_ARRAYS}
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
            raise RoadmapFileError(f"{path} is not a readable roadmap file "
                                   f"({type(exc).__name__}); rebuild it") from None
        edges = np.asarray(arrays["candidate_edges"], dtype=np.int64)
        m = len(edges)
        shaped = edges.shape == (m, 2) and all(
            np.shape(arrays[key]) == (m,) for key in LAZY_ARRAYS[1:])
        n = plain.n_nodes
        if not shaped or (m and (edges.min() < 0 or edges.max() >= n)):
            raise RoadmapFileError(f"{path} is damaged: its candidate edges do not fit its "
                                   "nodes; rebuild it")
        validated = np.asarray(arrays["candidate_validated"], dtype=bool)
        ok = np.asarray(arrays["candidate_ok"], dtype=bool)
        if int(np.count_nonzero(validated & ok)) != plain.n_edges:
            raise RoadmapFileError(f"{path} is damaged: its verdicts do not match its edges; "
                                   "rebuild it")
        base = Roadmap(plain.space, plain.nodes, edges,
                       np.asarray(arrays["candidate_estimate"], dtype=float),
                       np.ones(m), plain.directed, plain.params, plain.fingerprint, plain.meta)
        return cls(base, validated, ok, np.asarray(arrays["candidate_cost"], dtype=float),
                   np.asarray(arrays["candidate_success_rate"], dtype=float))


@dataclass
class QueryStats:
    """What a lazy query did.

    Attributes:
        rounds: shortest-path searches run.
        validated_roadmap_edges: roadmap candidates validated by this query (cached after).
        validated_attach_edges: start/goal edges validated (not cached: they end at the query).
        rejected: edges the planner rejected during this query.
        bridge_nodes: query-time bridge nodes offered around the start and the goal
            (:mod:`cargo_prm.bridges`).
        seconds: wall time of the query.
    """

    rounds: int = 0
    validated_roadmap_edges: int = 0
    validated_attach_edges: int = 0
    rejected: int = 0
    bridge_nodes: int = 0
    seconds: float = 0.0


def lazy_query(lazy: LazyRoadmap, planner: LocalPlanner, start: np.ndarray, goal: np.ndarray,
               *, objective: str = "cost", min_reliability: float | None = None,
               estimate: EdgeEstimate | None = None, smooth: bool = False,
               stats: QueryStats | None = None, paths_per_round: int = 3,
               progress: Progress | None = None, prefer_judged: bool = False,
               bridges: BridgeRule | None = None) -> Path:
    """Plan from ``start`` to ``goal``, validating only the edges the best path needs.

    Args:
        lazy: the roadmap (its verdict cache is updated in place; save it to keep them).
        planner: the expensive local planner (the one whose fingerprint built ``lazy``).
        start, goal: (d,) configurations in the space's frame.
        objective: ``"cost"`` (fastest) or ``"reliability"`` (highest product of success
            rates, ties by cost).
        min_reliability: with ``objective="cost"``: fastest path whose success probability
            (product of edge success rates) is at least this (exact label setting,
            :mod:`cargo_prm.constrained`).
        estimate: optimistic verdict of unvalidated start/goal edges (default: length).
        smooth: shortcut-smooth the validated path with ``planner``.
        stats: filled with what the query did.
        progress: reports the edges validated, round by round.
        paths_per_round: 1 validates only the best path's unjudged edges per round (Lazy
            PRM). k > 1 also validates, in the same batch, the unjudged edges of up to k - 1
            best paths that avoid the unjudged edges found so far in the round, when the best
            path has unjudged roadmap edges (speculation: fewer, larger batches for a batched
            simulator, perhaps more edges validated). The answer is the same: the loop still
            ends only when the best path is fully validated. Default 3 (measured in
            tools/bench_prm_rl.py's lazy section: fewer rounds and less time than k = 1).
        prefer_judged: with ``objective="reliability"``: ties in reliability go to a fully
            judged path (the round loop stops once one is as reliable as the best optimistic
            path; the module docstring). Default off: ties by cost, as an eager query breaks
            them.
        bridges: an end with few roadmap nodes in reach also gets query-time bridge nodes
            (:mod:`cargo_prm.bridges`: ``end -> bridge -> node`` legs, judged like start and
            goal edges, not cached). None: only the direct attachments.

    Raises:
        InputError: bad objective or floor, start or goal outside the space or in collision.
        NoPathError: no path of validated edges (above the floor) joins start and goal.
    """
    t0 = time.perf_counter()
    stats = stats if stats is not None else QueryStats()
    if objective not in OBJECTIVES:
        raise InputError(f"objective must be 'cost' or 'reliability', not {objective!r}")
    budget = None
    if min_reliability is not None:
        if objective != "cost":
            raise InputError("--min-reliability goes with --objective cost (the fastest path "
                             "above the floor)")
        budget = reliability_budget(min_reliability)
    base = lazy.base
    base._check_planner(planner)
    start = np.asarray(start, dtype=float).reshape(-1)
    goal = np.asarray(goal, dtype=float).reshape(-1)
    check_endpoints(base.space, planner, start, goal)
    estimate = estimate or EdgeEstimate()
    n = base.n_nodes
    s_node, g_node = n, n + 1

    a_pts, b_pts, a_src, a_dst, bridge_pts = _attach_candidates(base, planner, start, goal,
                                                                bridges, stats)
    geo = DeferredPlanner(planner, estimate).connect(a_pts, b_pts) if len(a_pts) else None
    keep = geo.ok if geo is not None else np.zeros(0, dtype=bool)
    a_pts, b_pts = a_pts[keep], b_pts[keep]
    a_src, a_dst = a_src[keep].astype(np.int64), a_dst[keep].astype(np.int64)
    a_est = geo.cost[keep] if geo is not None else np.zeros(0)
    n_att = len(a_src)
    if not np.any(a_src == s_node):
        raise NoPathError(_unattached_reason(base, "start", start))
    if not np.any(a_dst == g_node):
        raise NoPathError(_unattached_reason(base, "goal", goal))
    att_validated = np.zeros(n_att, dtype=bool)
    att_ok = np.zeros(n_att, dtype=bool)
    att_cost = np.full(n_att, np.inf)
    att_rate = np.zeros(n_att)

    m = lazy.n_candidates
    e_src, e_dst = base.edges[:, 0], base.edges[:, 1]
    if not base.directed:  # both directions of each candidate (index r + m: reversed)
        e_src, e_dst = np.concatenate([e_src, e_dst]), np.concatenate([e_dst, e_src])
    g_src = np.concatenate([e_src, a_src])
    g_dst = np.concatenate([e_dst, a_dst])
    size = n + 2 + len(bridge_pts)
    n_road = len(e_src)

    def unjudged(route: np.ndarray) -> np.ndarray:
        """The route's edges (graph indices) that have no verdict yet."""
        on_road = route < n_road
        judged = np.where(on_road, lazy.validated[route % max(m, 1)],
                          att_validated[np.maximum(route - n_road, 0) % max(n_att, 1)])
        return route[~judged]

    with resolve(progress).task("lazy query: validating the path's edges",
                                unit="edges") as task:
        while True:
            stats.rounds += 1
            road = np.arange(n_road) % max(m, 1)
            r_val = lazy.validated[road]
            r_cost = np.where(r_val, lazy.cost[road], base.cost[road])
            r_rate = np.where(r_val, lazy.success_rate[road], 1.0)
            r_alive = ~r_val | lazy.ok[road]
            cost = np.concatenate([r_cost, np.where(att_validated, att_cost, a_est)])
            rate = np.concatenate([r_rate, np.where(att_validated, att_rate, 1.0)])
            alive = np.concatenate([r_alive, ~att_validated | att_ok])
            route = _best_route(size, g_src, g_dst, cost, rate, alive, s_node, g_node, objective,
                                budget)
            if route is None:
                stats.seconds = time.perf_counter() - t0
                floor = "" if budget is None else f" above reliability {min_reliability:g}"
                raise NoPathError(
                    f"no path{floor} joins start and goal over the agent's edges ({n} nodes, "
                    f"{lazy.n_validated} of {m} candidate edges validated, "
                    f"{int(np.count_nonzero(lazy.validated & ~lazy.ok))} rejected); add nodes or "
                    "raise the connection distance")
            todo = unjudged(route)
            if todo.size == 0:
                break
            if prefer_judged and objective == "reliability" and budget is None:
                # a judged path as reliable as the best optimistic one is optimal: take it
                # (ties in reliability go to the judged path, not to the cheaper estimate)
                judged = alive & np.concatenate([r_val, att_validated])
                held = _best_route(size, g_src, g_dst, cost, rate, judged, s_node, g_node,
                                   objective, None)
                if held is not None and _risk(rate[held]) <= _risk(rate[route]) + 1e-12:
                    route = held
                    break
            if paths_per_round > 1 and np.any(todo < n_road):
                # speculative: the best routes around this one's unjudged edges (only while
                # roadmap edges are unjudged: a path over cached verdicts needs no alternatives)
                avoid = alive.copy()
                for _ in range(paths_per_round - 1):
                    avoid[todo] = False
                    other = _best_route(size, g_src, g_dst, cost, rate, avoid, s_node, g_node,
                                        objective, budget)
                    if other is None:
                        break
                    todo = np.union1d(todo, unjudged(other))
            road_pos, att_pos = todo[todo < n_road] % max(m, 1), todo[todo >= n_road] - n_road
            todo_road = np.unique(road_pos)
            todo_att = np.unique(att_pos)
            # one planner batch for every unjudged edge of the path (an undirected candidate in
            # its stored direction: its planner is symmetric)
            pa = np.concatenate([base.nodes[base.edges[todo_road, 0]], a_pts[todo_att]])
            pb = np.concatenate([base.nodes[base.edges[todo_road, 1]], b_pts[todo_att]])
            batch = planner.connect(pa, pb)
            k = todo_road.size
            lazy.record(todo_road, EdgeBatch(batch.ok[:k], batch.cost[:k], batch.success_rate[:k]))
            att_validated[todo_att] = True
            att_ok[todo_att] = batch.ok[k:]
            att_cost[todo_att] = np.where(batch.ok[k:], batch.cost[k:], np.inf)
            att_rate[todo_att] = batch.success_rate[k:]
            stats.validated_roadmap_edges += int(k)
            stats.validated_attach_edges += int(todo_att.size)
            stats.rejected += int(np.count_nonzero(~batch.ok))
            task.update(len(pa), note=f"round {stats.rounds}, {stats.rejected} rejected")

    pos = route  # graph edge indices: roadmap candidates first, then start/goal edges
    nodes_seq = np.concatenate([[g_src[route[0]]], g_dst[route]])
    pts = np.concatenate([base.nodes, start[None], goal[None], bridge_pts])[nodes_seq]
    leg_cost = np.where(pos < n_road, lazy.cost[pos % max(m, 1)],
                        att_cost[np.maximum(pos - n_road, 0) % max(n_att, 1)])
    leg_rate = np.where(pos < n_road, lazy.success_rate[pos % max(m, 1)],
                        att_rate[np.maximum(pos - n_road, 0) % max(n_att, 1)])
    node_ids = np.where(nodes_seq >= n, -1, nodes_seq)
    path = Path(pts, node_ids, leg_cost, leg_rate)
    stats.seconds = time.perf_counter() - t0
    return shortcut_smooth(path, planner) if smooth else path


def _attach_candidates(base: Roadmap, planner: LocalPlanner, start: np.ndarray, goal: np.ndarray,
                       bridges: BridgeRule | None, stats: QueryStats):
    """A query's candidate edges besides the roadmap's, as ``(a_pts, b_pts, a_src, a_dst,
    bridge_pts)``: start -> node, node -> goal, start -> goal (within the connection rule),
    and through bridge nodes (start -> bridge -> node, node -> bridge -> goal) where an end
    has fewer than ``bridges.min_neighbours`` nodes in reach. Graph indices: the roadmap's
    ``n`` nodes, then the start (``n``), the goal (``n + 1``) and the bridges."""
    n = base.n_nodes
    s_node, g_node = n, n + 1
    s_idx = _neighbours(base, start) if n else np.empty(0, np.int64)
    g_idx = _neighbours(base, goal) if n else np.empty(0, np.int64)
    direct = float(base.space.distance(start[None], goal[None])[0]) <= \
        base.params.connection_distance
    pieces = [(np.repeat(start[None], s_idx.size, 0), base.nodes[s_idx],
               np.full(s_idx.size, s_node), s_idx),
              (base.nodes[g_idx], np.repeat(goal[None], g_idx.size, 0),
               g_idx, np.full(g_idx.size, g_node)),
              (start[None][:int(direct)], goal[None][:int(direct)],
               [s_node] * int(direct), [g_node] * int(direct))]
    extra = [np.empty((0, base.space.dim))]
    if bridges is not None:
        for end, end_node, near, outward in ((start, s_node, s_idx, True),
                                             (goal, g_node, g_idx, False)):
            if near.size >= bridges.min_neighbours:
                continue
            pts = bridge_nodes(base, planner.checker, end, bridges)
            first = n + 2 + sum(len(e) for e in extra)  # graph index of its first bridge
            for j, bridge in enumerate(pts):
                b_node = first + j
                b_near = _neighbours(base, bridge)
                ends = end[None]
                here = np.repeat(bridge[None], b_near.size, 0)
                if outward:  # start -> bridge, bridge -> nodes
                    pieces.append((ends, bridge[None], [end_node], [b_node]))
                    pieces.append((here, base.nodes[b_near], np.full(b_near.size, b_node),
                                   b_near))
                else:  # nodes -> bridge, bridge -> goal
                    pieces.append((bridge[None], ends, [b_node], [end_node]))
                    pieces.append((base.nodes[b_near], here, b_near,
                                   np.full(b_near.size, b_node)))
            extra.append(pts)
            stats.bridge_nodes += len(pts)
    bridge_pts = np.concatenate(extra)
    a_pts = np.concatenate([np.reshape(p[0], (-1, base.space.dim)) for p in pieces])
    b_pts = np.concatenate([np.reshape(p[1], (-1, base.space.dim)) for p in pieces])
    a_src = np.concatenate([np.asarray(p[2], dtype=np.int64) for p in pieces])
    a_dst = np.concatenate([np.asarray(p[3], dtype=np.int64) for p in pieces])
    return a_pts, b_pts, a_src, a_dst, bridge_pts


def _risk(rates: np.ndarray) -> float:
    """-log of a route's success probability (the product of its edges' rates)."""
    return float(-np.log(np.clip(rates, 1e-300, 1.0)).sum())


def _best_route(size: int, src: np.ndarray, dst: np.ndarray, cost: np.ndarray,
                rate: np.ndarray, alive: np.ndarray, source: int, target: int,
                objective: str, budget: float | None) -> np.ndarray | None:
    """Indices of the edges of the best ``source -> target`` route over ``alive`` edges."""
    live = np.flatnonzero(alive)
    if budget is not None:
        res = -np.log(np.clip(rate[live], 1e-300, 1.0))
        found = constrained_shortest_path(size, src[live], dst[live], cost[live], res, source,
                                          target, budget)
        return None if found is None else live[np.asarray(found, dtype=np.int64)]
    w = edge_weights(objective, cost[live], rate[live])
    graph = csr_matrix((w, (src[live], dst[live])), shape=(size, size))
    dist, pred = dijkstra(graph, directed=True, indices=source, return_predecessors=True)
    if not np.isfinite(dist[target]):
        return None
    seq = [target]
    while seq[-1] != source:
        seq.append(int(pred[seq[-1]]))
    seq = np.asarray(seq[::-1], dtype=np.int64)
    keys = src[live] * size + dst[live]
    order = np.argsort(keys, kind="stable")
    at = order[np.searchsorted(keys[order], seq[:-1] * size + seq[1:])]
    return live[at]


def lazy_reuse_or_build(path: FilePath | None, planner: LocalPlanner, asked: dict,
                        rebuild: bool, build: Callable[[], LazyRoadmap]
                        ) -> tuple[LazyRoadmap, str, float]:
    """:func:`cargo_prm.roadmap_reuse.reuse_or_build` for lazy roadmaps: the ``path`` file's
    roadmap with its cached verdicts when it can serve (same checks: map, planner, settings
    asked), else ``build()``, saved to ``path`` at once when one is given.

    Returns:
        the roadmap, where it came from and the build time in seconds (0 when loaded).
    """
    from cargo_prm.roadmap_reuse import reuse_or_build

    return reuse_or_build(path, planner, asked, rebuild, build, load=LazyRoadmap.load)
