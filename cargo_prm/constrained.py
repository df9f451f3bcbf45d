"""Fastest path above a reliability floor: a resource-constrained shortest path.

Each edge has a cost ``c >= 0`` (seconds for PRM-RL) and a resource ``r = -log(success rate)
>= 0``. The fastest path whose success probability (product of edge success rates) is at least
``P`` minimises ``sum c`` subject to ``sum r <= -log P``. The problem is NP-hard in general
(weakly: pseudo-polynomial), so no Dijkstra on one combined weight solves it; a Lagrangian
relaxation only gives bounds. This module solves it exactly by **label setting** with A*
ordering and two pruning bounds (as in Irnich and Desaulniers 2005, with the lower bounds of
the "pulse" algorithm, Lozano and Medaglia 2013):

1. ``h_c[v]``: least cost from ``v`` to the target ignoring the floor, and ``h_r[v]``: least
   resource from ``v`` to the target ignoring cost (two backward Dijkstras). A label
   ``(cost, res)`` at ``v`` is dropped when ``res + h_r[v] > budget`` (it cannot stay above
   the floor).
2. Labels are expanded in increasing ``cost + h_c[v]``. ``h_c`` is a consistent heuristic (an
   exact shortest-path distance), so labels at one node leave the queue in increasing cost;
   a label is dominated when an earlier-expanded label at its node had no more resource, and is
   then dropped (every extension of it is matched by a no-costlier, no-less-reliable extension
   of the other). The first label expanded at the target is therefore a fastest feasible path.

Worst-case exponential (as any exact method), fast on roadmaps: each node keeps one number,
the least resource expanded there so far. ``max_labels`` bounds the work.
"""

from __future__ import annotations

import heapq

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from cargo_prm.errors import InputError

TINY = 1e-12  # sparse matrices drop zeros: zero weights are nudged to this


def reliability_budget(min_reliability: float) -> float:
    """``-log P``: the largest sum of ``-log(success rate)`` a path may have."""
    if not (0.0 < min_reliability <= 1.0):
        raise InputError(f"--min-reliability must lie in (0, 1], got {min_reliability}")
    return float(-np.log(min_reliability))


def constrained_shortest_path(n: int, src: np.ndarray, dst: np.ndarray, cost: np.ndarray,
                              res: np.ndarray, source: int, target: int, budget: float,
                              max_labels: int = 2_000_000) -> list[int] | None:
    """Least-cost path from ``source`` to ``target`` with total resource at most ``budget``.

    Args:
        n: number of graph nodes.
        src, dst: (m,) directed edges ``src[i] -> dst[i]`` (no duplicates).
        cost, res: (m,) non-negative edge costs and resources.
        source, target: node indices.
        budget: largest total resource (``-log`` of the reliability floor).
        max_labels: labels expanded before giving up (InputError saying so).

    Returns:
        the indices (into the edge arrays) of the path's edges in order, or None when no path
        satisfies the budget.
    """
    src = np.asarray(src, dtype=np.int64)
    dst = np.asarray(dst, dtype=np.int64)
    cost = np.asarray(cost, dtype=float)
    res = np.asarray(res, dtype=float)
    if source == target:
        return []
    tol = 1e-9 * max(1.0, budget)
    # backward bounds on the reversed graph
    rev_c = csr_matrix((np.maximum(cost, TINY), (dst, src)), shape=(n, n))
    rev_r = csr_matrix((np.maximum(res, TINY), (dst, src)), shape=(n, n))
    h_c = dijkstra(rev_c, directed=True, indices=target)
    h_r = dijkstra(rev_r, directed=True, indices=target) - TINY * n  # nudges never prune
    if not np.isfinite(h_c[source]) or h_r[source] > budget + tol:
        return None
    order = np.argsort(src, kind="stable")
    indptr = np.searchsorted(src[order], np.arange(n + 1))
    out_dst, out_c, out_r = dst[order], cost[order], res[order]
    best_res = np.full(n, np.inf)  # least resource of a label expanded at each node
    # label store: node, edge taken (sorted index), parent label
    lab_edge: list[int] = [-1]
    lab_parent: list[int] = [-1]
    heap = [(float(h_c[source]), 0.0, 0.0, int(source), 0)]
    expanded = 0
    while heap:
        _, c, r, v, lab = heapq.heappop(heap)
        if r >= best_res[v] - 1e-15:
            continue  # dominated by a label expanded earlier (no costlier, no more resource)
        best_res[v] = r
        if v == target:
            edges = []
            while lab_parent[lab] != -1:
                edges.append(int(order[lab_edge[lab]]))
                lab = lab_parent[lab]
            return edges[::-1]
        expanded += 1
        if expanded > max_labels:
            raise InputError(f"the reliability-floor search expanded {max_labels:,} labels "
                             "without finishing; lower --min-reliability or use a smaller "
                             "roadmap")
        lo, hi = indptr[v], indptr[v + 1]
        if lo == hi:
            continue
        w = out_dst[lo:hi]
        nc = c + out_c[lo:hi]
        nr = r + out_r[lo:hi]
        keep = (nr + h_r[w] <= budget + tol) & (nr < best_res[w]) & np.isfinite(h_c[w])
        for j in np.flatnonzero(keep):
            lab_edge.append(int(lo + j))
            lab_parent.append(lab)
            heapq.heappush(heap, (float(nc[j] + h_c[w[j]]), float(nc[j]), float(nr[j]),
                                  int(w[j]), len(lab_edge) - 1))
    return None
