"""Probabilistic roadmap: nodes sampled in free space, edges validated by a local planner.

Semantics follow MATLAB's ``mobileRobotPRM``: ``NumNodes`` nodes are sampled uniformly in the free
space and every pair closer than ``ConnectionDistance`` is offered to the local planner. A
k-nearest strategy (each new node offered its ``k`` nearest neighbours, as OMPL's PRM does) is
also available, alone or together with the distance bound. Neighbours come from a KD-tree;
candidate edges go to the planner in large batches.

When the planner is not symmetric (a learned agent flying ``a -> b`` is not ``b -> a``) both
directions are offered separately and the roadmap stores directed edges.

Files are ``.npz`` archives holding plain arrays plus a UTF-8 JSON header (format version,
space, parameters, the planner's fingerprint of map and checker); nothing is pickled.
"""

from __future__ import annotations

import json
import math
import time
import zipfile
from dataclasses import asdict, dataclass, field
from pathlib import Path as FilePath

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from cargo_prm.atomic import atomic_write
from cargo_prm.errors import InputError, RoadmapFileError
from cargo_prm.local_planner import LocalPlanner
from cargo_prm.memory import available_bytes, check_fits
from cargo_prm.progress import Progress, Task, resolve
from cargo_prm.space import Space

FORMAT_NAME = "cargo_prm.roadmap"
FORMAT_VERSION = 1
EDGE_BATCH = 65_536  # candidate edges handed to the planner per call (bounds peak memory)
# Peak bytes per node and per candidate pair during a build, measured with tools/bench_prm.py's
# office case (peak RSS over the arrays' count, rounded up): see estimate_build_bytes.
BYTES_PER_NODE_DIM = 64
BYTES_PER_PAIR = 160
SMALL_BUILD_BYTES = 256 * 2**20  # a build that needs less is never refused (no system query)



def edge_weights(objective: str, cost: np.ndarray, rate: np.ndarray) -> np.ndarray:
    """Dijkstra weights: edge cost, or -log(success rate) (ties broken by cost)."""
    if objective == "cost":
        weight = cost
    else:
        weight = -np.log(np.clip(rate, 1e-12, 1.0)) + 1e-9 * cost
    return np.maximum(weight, 1e-12)


@dataclass(frozen=True)
class RoadmapParams:
    """How the roadmap connects nodes.

    Attributes:
        connection_distance: longest candidate edge (space units; metres), ``inf`` for none.
        k: offer each new node only its ``k`` nearest neighbours (None: all within the distance).
        seed: seed of the node sampler; the same seed gives the same roadmap.
    """

    connection_distance: float = math.inf
    k: int | None = None
    seed: int = 0

    def __post_init__(self) -> None:
        if not (self.connection_distance > 0):
            raise InputError(
                f"connection distance must be positive, got {self.connection_distance}"
            )
        if self.k is not None and self.k < 1:
            raise InputError(f"k must be at least 1, got {self.k}")


def sample_free(
    space: Space, planner: LocalPlanner, n: int, rng: np.random.Generator, max_rounds: int = 200,
    progress: Progress | None = None,
) -> np.ndarray:
    """Draw ``n`` configurations uniformly from the free part of ``space``; returns (n, d).

    Rejection sampling in vectorised rounds whose size adapts to the free fraction seen so far.
    ``progress`` reports the free nodes found (one update per round).
    """
    with resolve(progress).task("sampling free nodes", total=n, unit="nodes") as task:
        return _sample_free(space, planner, n, rng, max_rounds, task)


def _sample_free(space: Space, planner: LocalPlanner, n: int, rng: np.random.Generator,
                 max_rounds: int, task: Task) -> np.ndarray:
    out: list[np.ndarray] = []
    have = 0
    drawn = kept = 0
    for _ in range(max_rounds):
        if have >= n:
            break
        need = n - have
        free_fraction = max(kept / drawn, 0.01) if drawn else 0.5
        batch = space.sample(int(math.ceil(need / free_fraction * 1.2)) + 16, rng)
        free = batch[planner.checker.points_free(batch)]
        drawn += len(batch)
        kept += len(free)
        take = free[:need]
        out.append(take)
        have += len(take)
        task.update(len(take))
    if have < n:
        raise InputError(
            f"could only sample {have} of {n} free configurations: the map is (almost) fully "
            "occupied; check the map, the robot radius or the altitude band"
        )
    return np.concatenate(out, axis=0) if out else np.empty((0, space.dim))


@dataclass
class Roadmap:
    """A roadmap graph.

    Attributes:
        space: configuration space of the nodes.
        nodes: (n, d) node configurations.
        edges: (m, 2) int64 node indices ``(from, to)``; for undirected roadmaps ``from < to``.
        cost: (m,) edge costs (space units for straight lines).
        success_rate: (m,) fraction of planner trials that crossed each edge.
        directed: edges are one-way (asymmetric local planner).
        params: connection parameters and seed.
        fingerprint: the planner's fingerprint (map + checker + planner settings).
        meta: free-form JSON-able description saved in the header (map file, robot radius).
        stats: timings and counts of the last build/extension (not saved).
    """

    space: Space
    nodes: np.ndarray
    edges: np.ndarray
    cost: np.ndarray
    success_rate: np.ndarray
    directed: bool
    params: RoadmapParams
    fingerprint: str
    meta: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)

    # ----------------------------------------------------------------------------- building
    @classmethod
    def empty(cls, space: Space, planner: LocalPlanner, params: RoadmapParams) -> Roadmap:
        """A roadmap with no nodes, ready for :meth:`add_nodes`."""
        return cls(
            space=space,
            nodes=np.empty((0, space.dim)),
            edges=np.empty((0, 2), dtype=np.int64),
            cost=np.empty(0),
            success_rate=np.empty(0),
            directed=not planner.symmetric,
            params=params,
            fingerprint=planner.fingerprint(),
        )

    @classmethod
    def build(
        cls,
        space: Space,
        planner: LocalPlanner,
        n_nodes: int,
        *,
        connection_distance: float | None = None,
        k: int | None = None,
        seed: int = 0,
        meta: dict | None = None,
        progress: Progress | None = None,
        memory_limit: float | None = None,
    ) -> Roadmap:
        """Sample ``n_nodes`` free nodes and connect them through ``planner``.

        Args:
            space: where nodes are sampled.
            planner: the local planner that validates edges (and whose checker rejects samples).
            n_nodes: number of nodes (MATLAB ``NumNodes``).
            connection_distance: MATLAB ``ConnectionDistance``: every pair closer than this is
                tried. Defaults to ``inf`` (MATLAB's default) unless ``k`` is given.
            k: try only each node's ``k`` nearest neighbours (within ``connection_distance`` if
                both are given).
            seed: the node sampler's seed; the same seed gives the same roadmap.
            meta: JSON-able description saved in the file's header.
            progress: reports sampling and edge validation (nothing when None).
            memory_limit: bytes the build may use (default: the memory available now); a
                build estimated to need more is refused before it allocates (InputError).
        """
        if n_nodes < 1:
            raise InputError(f"the number of nodes must be at least 1, got {n_nodes}")
        params = RoadmapParams(
            connection_distance=math.inf if connection_distance is None else connection_distance,
            k=k,
            seed=seed,
        )
        roadmap = cls.empty(space, planner, params)
        roadmap.meta = dict(meta or {})
        roadmap.add_nodes(n_nodes, planner, rng=np.random.default_rng(seed), progress=progress,
                          memory_limit=memory_limit)
        return roadmap

    @classmethod
    def from_nodes(cls, space: Space, planner: LocalPlanner, nodes: np.ndarray, *,
                   connection_distance: float | None = None, k: int | None = None,
                   meta: dict | None = None, progress: Progress | None = None) -> Roadmap:
        """A roadmap on given free configurations ``nodes`` (n, d) instead of sampled ones,
        connected by the same rule and planner as :meth:`build` (seed recorded as 0)."""
        nodes = np.atleast_2d(np.asarray(nodes, dtype=float))
        params = RoadmapParams(
            connection_distance=math.inf if connection_distance is None else connection_distance,
            k=k, seed=0)
        roadmap = cls.empty(space, planner, params)
        roadmap.meta = dict(meta or {})
        roadmap.add_nodes(len(nodes), planner, progress=progress, nodes=nodes)
        return roadmap

    def add_nodes(
        self, n: int, planner: LocalPlanner, rng: np.random.Generator | None = None,
        progress: Progress | None = None, memory_limit: float | None = None,
        nodes: np.ndarray | None = None,
    ) -> np.ndarray:
        """Sample ``n`` more free nodes and connect them to the roadmap; returns their indices.

        Without ``rng`` the sampler is seeded from the roadmap's seed and current size, so the
        same sequence of calls always gives the same roadmap. ``progress`` reports sampling and
        edge validation. A build estimated to need more than ``memory_limit`` bytes (default:
        the memory available) is refused with the estimate before the big arrays exist: once
        from the node count (before sampling), once from the counted candidate pairs.
        ``nodes`` (n, d): connect these configurations instead of sampling (they must be free;
        OMPL's ``addMilestone`` for a batch), e.g. to compare planners on the same samples.
        """
        self._check_planner(planner)
        if rng is None:
            rng = np.random.default_rng([self.params.seed, len(self.nodes)])
        total_nodes = len(self.nodes) + n
        n_new, k = total_nodes - len(self.nodes), self.params.k
        most = n_new * (n_new - 1) // 2 + n_new * len(self.nodes) if k is None else n_new * k
        if memory_limit is not None:
            limit = memory_limit
        elif self.estimate_build_bytes(total_nodes, most) <= SMALL_BUILD_BYTES:
            limit = math.inf  # fits any machine: no need to read the system's figures
        else:
            limit = available_bytes()
        least = self._fewest_pairs(n_new, len(self.nodes))
        what = self._what(total_nodes) + (f": at least {least:,} candidate edges," if least
                                          else "")
        check_fits(self.estimate_build_bytes(total_nodes, least), what,
                   "use fewer --nodes" + (f" or {self._shrink_option()}" if least else ""), limit)
        t0 = time.perf_counter()
        if nodes is None:
            new = sample_free(self.space, planner, n, rng, progress=progress)
        else:
            new = np.asarray(nodes, dtype=float).reshape(n, self.space.dim)
            bad = ~planner.checker.points_free(new)
            if bad.any():  # edges are validated as moves between free nodes
                raise InputError(f"{int(bad.sum())} of the {n} given nodes are not free "
                                 f"configurations (the first: {new[np.argmax(bad)].tolist()})")
        t1 = time.perf_counter()
        first_new = len(self.nodes)
        self.nodes = np.concatenate([self.nodes, new], axis=0)
        with resolve(progress).task("finding candidate pairs", unit="pairs") as task:
            # counting costs a KD-tree pass: only when even every pair might not fit
            n_pairs = most if self.estimate_build_bytes(total_nodes, most) <= limit \
                else self.count_candidates(first_new)
            check_fits(self.estimate_build_bytes(total_nodes, n_pairs),
                       f"{self._what(total_nodes)}: {n_pairs:,} candidate edges,",
                       f"use fewer --nodes or {self._shrink_option()}", limit)
            pairs = self._candidate_pairs(first_new)
            task.update(len(pairs))
        t2 = time.perf_counter()
        if not planner.symmetric:
            pairs = np.concatenate([pairs, pairs[:, ::-1]], axis=0)
        ok, cost, rate = self._validate(planner, pairs, progress)
        t3 = time.perf_counter()
        self.edges = np.concatenate([self.edges, pairs[ok]], axis=0)
        self.cost = np.concatenate([self.cost, cost[ok]])
        self.success_rate = np.concatenate([self.success_rate, rate[ok]])
        self._graphs = {}
        self.stats = {
            "sample_s": t1 - t0,
            "neighbours_s": t2 - t1,
            "validate_s": t3 - t2,
            "total_s": t3 - t0,
            "candidates": int(len(pairs)),
            "accepted": int(ok.sum()),
        }
        return np.arange(first_new, len(self.nodes))

    def _shrink_option(self) -> str:
        """The option that shrinks this build's candidate edges: ``--k`` for k-nearest builds,
        ``--connection-distance`` for radius builds (both when a k build also has a radius)."""
        p = self.params
        if p.k is None:
            return "a shorter --connection-distance"
        if math.isfinite(p.connection_distance):
            return "a smaller --k or a shorter --connection-distance"
        return "a smaller --k"

    def _what(self, n_nodes: int) -> str:
        p = self.params
        rule = []
        if p.k is not None:
            rule.append(f"k={p.k}")
        if math.isfinite(p.connection_distance):
            rule.append(f"connection distance {p.connection_distance:g}")
        return f"a roadmap of {n_nodes:,} nodes with {' and '.join(rule) or 'every pair tried'}"

    def _fewest_pairs(self, n_new: int, n_old: int) -> int:
        """A low estimate of the candidate pairs, before any node is sampled: half of ``k`` per
        new node (pairs found from both ends merge), or a quarter of the pairs expected within
        the connection distance for uniform nodes (the free space's boundary and shape can
        only lower the count so far). A build refused on it would certainly not fit."""
        if self.params.k is not None:
            return n_new * min(self.params.k, max(n_new + n_old - 1, 0)) // 2
        r = self.params.connection_distance
        if not math.isfinite(r):
            return n_new * (n_new - 1) // 2 + n_new * n_old
        d = self.space.dim
        side = self.space.scaled(self.space.high) - self.space.scaled(self.space.low)
        ball = math.pi ** (d / 2) / math.gamma(d / 2 + 1) * r**d
        share = min(ball / float(np.prod(side)), 1.0)  # chance that two nodes are within r
        total = n_new + n_old
        return int(0.25 * share * (total * (total - 1) / 2 - n_old * (n_old - 1) / 2))

    def estimate_build_bytes(self, n_nodes: int, n_pairs: int) -> float:
        """Peak bytes of a build with ``n_nodes`` nodes and ``n_pairs`` candidate pairs (all
        nodes and their KD-tree, the pair arrays while they are de-duplicated, the verdicts, the
        kept edges and the sparse graph of the first query)."""
        d = self.space.dim
        return float(n_nodes) * (d + 1) * BYTES_PER_NODE_DIM + float(n_pairs) * BYTES_PER_PAIR

    def count_candidates(self, first_new: int, sample: int = 2048) -> int:
        """About how many candidate pairs :meth:`_candidate_pairs` will return (an upper bound
        for ``k`` nearest: ``k`` per new node). For the radius rule the neighbours within the
        distance are counted on the KD-tree for ``sample`` of the new nodes (all of them when
        fewer) and scaled to all, without listing any pair."""
        r = self.params.connection_distance
        pts = self.space.scaled(self.nodes)
        n = len(pts)
        n_new = n - first_new
        if n < 2:
            return 0
        if self.params.k is not None:
            return n_new * min(self.params.k, n - 1)
        if not math.isfinite(r):
            return n_new * (n_new - 1) // 2 + n_new * first_new
        tree = cKDTree(pts)
        picked = np.arange(first_new, n)
        if n_new > sample:
            picked = np.random.default_rng(0).choice(picked, sample, replace=False)
        within = tree.query_ball_point(pts[picked], r, return_length=True) - 1  # not itself
        # each pair among new nodes is seen from both ends, a pair with an old node from one
        return int(math.ceil(float(np.mean(within)) * n_new * (1.0 if first_new else 0.5)))

    def _candidate_pairs(self, first_new: int) -> np.ndarray:
        """Unordered candidate pairs (i < j) with at least one node index >= ``first_new``."""
        r = self.params.connection_distance
        pts = self.space.scaled(self.nodes)
        n = len(pts)
        self._tree = None
        if n < 2:
            return np.empty((0, 2), dtype=np.int64)
        new_idx = np.arange(first_new, n)
        if self.params.k is not None:
            tree = cKDTree(pts)
            self._tree = tree  # over all nodes: reused by queries
            kk = min(self.params.k + 1, n)  # +1: each node finds itself first
            dist, nbr = tree.query(pts[new_idx], k=kk, distance_upper_bound=r)
            src = np.repeat(new_idx, kk)
            dst = nbr.reshape(-1)
            keep = np.isfinite(dist.reshape(-1)) & (dst != src) & (dst < n)
            pairs = np.stack([src[keep], dst[keep]], axis=1)
        else:
            new_tree = cKDTree(pts[first_new:])
            self._tree = new_tree if first_new == 0 else None
            within_new = new_tree.query_pairs(r, output_type="ndarray").astype(np.int64)
            within_new += first_new
            if first_new > 0:
                old_tree = cKDTree(pts[:first_new])
                sdm = old_tree.sparse_distance_matrix(new_tree, r, output_type="ndarray")
                old_new = np.stack([sdm["i"], sdm["j"] + first_new], axis=1).astype(np.int64)
                pairs = np.concatenate([within_new, old_new], axis=0)
            else:
                pairs = within_new
        if len(pairs) == 0:
            return np.empty((0, 2), dtype=np.int64)
        lo = np.minimum(pairs[:, 0], pairs[:, 1]).astype(np.int64)
        hi = np.maximum(pairs[:, 0], pairs[:, 1]).astype(np.int64)
        key = np.sort(lo * n + hi)  # sort + compare: much faster than np.unique(axis=0)
        key = key[np.concatenate(([True], key[1:] != key[:-1]))]
        return np.stack([key // n, key % n], axis=1)

    def _validate(
        self, planner: LocalPlanner, pairs: np.ndarray, progress: Progress | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        m = len(pairs)
        ok = np.zeros(m, dtype=bool)
        cost = np.zeros(m)
        rate = np.zeros(m)
        kept = 0
        with resolve(progress).task("validating edges", total=m, unit="edges") as task:
            step = max(1, min(EDGE_BATCH, int(getattr(planner, "batch_edges", EDGE_BATCH))))
            indexed = getattr(planner, "connect_indexed", None)  # optional fast path
            for lo in range(0, m, step):  # a planner may ask for smaller batches (progress)
                sl = slice(lo, min(lo + step, m))
                batch = indexed(self.nodes, pairs[sl]) if indexed is not None else \
                    planner.connect(self.nodes[pairs[sl, 0]], self.nodes[pairs[sl, 1]])
                ok[sl], cost[sl], rate[sl] = batch.ok, batch.cost, batch.success_rate
                kept += int(np.count_nonzero(batch.ok))
                task.update(sl.stop - sl.start, note=f"{kept:,} kept")
        return ok, cost, rate

    def _check_planner(self, planner: LocalPlanner) -> None:
        if planner.fingerprint() != self.fingerprint:
            raise RoadmapFileError(
                "this roadmap was built for another map, checker or planner "
                f"(fingerprint {self.fingerprint[:12]} != {planner.fingerprint()[:12]}); "
                "rebuild it for this map"
            )
        if self.directed == planner.symmetric:
            raise RoadmapFileError(
                "roadmap directedness does not match the planner's symmetry; rebuild the roadmap"
            )

    # ----------------------------------------------------------------------------- graph
    @property
    def n_nodes(self) -> int:
        return int(len(self.nodes))

    @property
    def n_edges(self) -> int:
        return int(len(self.edges))

    def neighbour_tree(self) -> cKDTree:
        """KD-tree over the (metric-scaled) nodes, cached until nodes change."""
        tree = getattr(self, "_tree", None)
        if tree is None or tree.n != len(self.nodes):
            tree = cKDTree(self.space.scaled(self.nodes))
            self._tree = tree
        return tree

    def adjacency(self, weights: np.ndarray | None = None, extra: int = 0) -> csr_matrix:
        """Sparse (n + extra, n + extra) matrix of edge weights (``cost`` by default).

        Undirected roadmaps get both directions. Zero weights are nudged to 1e-12 so that
        coincident nodes stay connected in the sparse representation.
        """
        w = self.cost if weights is None else weights
        w = np.maximum(w, 1e-12)  # a zero would vanish from the sparse matrix
        src, dst = self.edges[:, 0], self.edges[:, 1]
        if not self.directed:
            src, dst, w = np.concatenate([src, dst]), np.concatenate([dst, src]), np.tile(w, 2)
        size = self.n_nodes + extra
        # scipy's COO -> CSR conversion is a linear counting sort (1.7x faster than an argsort
        # at 8,000 entries, 4x at 4 million); edges are unique, so nothing is summed
        return csr_matrix((w, (src.astype(np.int32), dst.astype(np.int32))), shape=(size, size))

    def graph(self, objective: str = "cost") -> csr_matrix:
        """Cached (n, n) sparse matrix of Dijkstra weights for ``objective`` ("cost" or
        "reliability"); undirected roadmaps get both directions."""
        graphs = self.__dict__.setdefault("_graphs", {})
        if objective not in graphs:
            weights = edge_weights(objective, self.cost, self.success_rate)
            graphs[objective] = self.adjacency(weights)
        return graphs[objective]

    def edge_lookup(self, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
        """Index into ``edges`` of each edge ``src[i] -> dst[i]`` (either order if undirected).

        Raises ``KeyError`` if one of them is not an edge of the roadmap."""
        src = np.asarray(src, dtype=np.int64)
        dst = np.asarray(dst, dtype=np.int64)
        if not self.directed:
            src, dst = np.minimum(src, dst), np.maximum(src, dst)
        graphs = self.__dict__.setdefault("_graphs", {})
        if "edge_order" not in graphs:
            keys = self.edges[:, 0] * self.n_nodes + self.edges[:, 1]
            order = np.argsort(keys, kind="stable")
            graphs["edge_order"] = (keys[order], order)
        keys, order = graphs["edge_order"]
        want = src * self.n_nodes + dst
        pos = np.minimum(np.searchsorted(keys, want), max(len(keys) - 1, 0))
        if len(keys) == 0 or np.any(keys[pos] != want):
            raise KeyError("not an edge of the roadmap")
        return order[pos]

    def components(self) -> tuple[int, np.ndarray]:
        """Number of (weakly) connected components and each node's component label."""
        return connected_components(self.adjacency(), directed=self.directed, connection="weak")

    def summary(self) -> dict:
        """Counts and degree statistics, as printed by ``cargo-prm roadmap info``."""
        n_comp, labels = self.components() if self.n_nodes else (0, np.empty(0, dtype=int))
        degree = np.bincount(self.edges.reshape(-1), minlength=self.n_nodes) if self.n_nodes else []
        largest = int(np.bincount(labels).max()) if self.n_nodes else 0
        return {
            "nodes": self.n_nodes,
            "edges": self.n_edges,
            "directed": self.directed,
            "components": int(n_comp),
            "largest_component": largest,
            "mean_degree": float(np.mean(degree)) if self.n_nodes else 0.0,
            "mean_edge_cost": float(self.cost.mean()) if self.n_edges else 0.0,
            "mean_success_rate": float(self.success_rate.mean()) if self.n_edges else 0.0,
            "connection_distance": self.params.connection_distance,
            "k": self.params.k,
            "seed": self.params.seed,
            "dim": self.space.dim,
            "fingerprint": self.fingerprint,
        }

    # ----------------------------------------------------------------------------- files
    def header(self) -> dict:
        """The JSON header saved with the arrays."""
        params = asdict(self.params)
        if math.isinf(params["connection_distance"]):
            params["connection_distance"] = None
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "space": self.space.to_dict(),
            "directed": self.directed,
            "params": params,
            "fingerprint": self.fingerprint,
            "n_nodes": self.n_nodes,
            "n_edges": self.n_edges,
            "meta": self.meta,
        }

    def save(self, path: str | FilePath) -> None:
        """Write the roadmap atomically as ``.npz`` (arrays + JSON header, no pickle)."""
        header = json.dumps(self.header(), sort_keys=True).encode("utf-8")
        with atomic_write(path, "wb") as handle:
            np.savez_compressed(
                handle,
                header=np.frombuffer(header, dtype=np.uint8),
                nodes=self.nodes.astype(np.float64),
                edges=self.edges.astype(np.int64),
                cost=self.cost.astype(np.float64),
                success_rate=self.success_rate.astype(np.float64),
            )

    @classmethod
    def load(cls, path: str | FilePath, expected_fingerprint: str | None = None) -> Roadmap:
        """Read a roadmap written by :meth:`save`.

        Raises:
            RoadmapFileError: missing, corrupt or truncated file, unknown format version, arrays
                that do not fit together, or (with ``expected_fingerprint``) a roadmap built for
                another map, checker or planner.
        """
        path = FilePath(path)
        hint = "rebuild it with `cargo-prm roadmap build`"
        if path.is_dir():
            raise RoadmapFileError(f"roadmap {path} is a folder, not a roadmap file; give the "
                                   f".npz file inside it or {hint}")
        if not path.is_file():
            raise RoadmapFileError(f"roadmap file {path} does not exist; {hint}")
        try:
            with np.load(path, allow_pickle=False) as archive:
                arrays = {key: archive[key] for key in archive.files}
            header = json.loads(bytes(arrays["header"].astype(np.uint8)).decode("utf-8"))
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, UnicodeError) as exc:
            raise RoadmapFileError(
                f"{path} is not a readable roadmap file ({type(exc).__name__}); {hint}"
            ) from None
        if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
            raise RoadmapFileError(f"{path} is not a cargo_prm roadmap file; {hint}")
        if header.get("version") != FORMAT_VERSION:
            raise RoadmapFileError(
                f"{path} has roadmap format version {header.get('version')}, this cargo_prm reads "
                f"version {FORMAT_VERSION}; {hint}"
            )
        try:
            space = Space.from_dict(header["space"])
            p = header["params"]
            params = RoadmapParams(
                connection_distance=math.inf
                if p["connection_distance"] is None
                else float(p["connection_distance"]),
                k=None if p["k"] is None else int(p["k"]),
                seed=int(p["seed"]),
            )
            nodes = np.asarray(arrays["nodes"], dtype=float)
            edges = np.asarray(arrays["edges"], dtype=np.int64)
            cost = np.asarray(arrays["cost"], dtype=float)
            rate = np.asarray(arrays["success_rate"], dtype=float)
            directed = bool(header["directed"])
            fingerprint = str(header["fingerprint"])
        except (KeyError, TypeError, ValueError) as exc:
            raise RoadmapFileError(f"{path} has a malformed header ({exc}); {hint}") from None
        n, m = len(nodes), len(edges)
        consistent = (
            nodes.ndim == 2
            and nodes.shape[1] == space.dim
            and edges.shape == (m, 2)
            and cost.shape == (m,)
            and rate.shape == (m,)
            and n == header.get("n_nodes")
            and m == header.get("n_edges")
            and np.all(np.isfinite(nodes))
            and np.all(np.isfinite(cost))
            and (m == 0 or (edges.min() >= 0 and edges.max() < n))
        )
        if not consistent:
            raise RoadmapFileError(f"{path} is damaged: its arrays do not fit together; {hint}")
        if expected_fingerprint is not None and fingerprint != expected_fingerprint:
            raise RoadmapFileError(
                f"{path} was built for another map or checker settings (fingerprint "
                f"{fingerprint[:12]}, this map {expected_fingerprint[:12]}); {hint}"
            )
        meta = header.get("meta", {})
        if not isinstance(meta, dict):
            raise RoadmapFileError(f"{path} has a malformed header (meta); {hint}")
        return cls(space, nodes, edges, cost, rate, directed, params, fingerprint, meta)
