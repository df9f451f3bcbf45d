#!/usr/bin/env python3
"""Which connection distance (and node count) connects 1 km queries across an urban scene.

    python tools/urban_connectivity.py [--scene downtown] [--nodes 5000] [--distances 30,40,50,60]
                                       [--seed 10200] [--pairs 4000]

For each node count and connection distance it builds the geometric roadmap of the edges whose
straight segment is clear for the whole vehicle (the PRM-SL check: what the swing-free agent,
which flies straight at its goal, can be expected to fly) and prints its edges, connected
components, the largest one, and the share of random node pairs at least 1 km apart
(horizontally) that lie in one component. Seeds: selection seeds (``urban/seeds.py``), as this
chooses PRM-RL's connection distance.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm.roadmap import Roadmap  # noqa: E402
from urban.seeds import seed_kind  # noqa: E402
from urban.world import UrbanWorld  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default=None)
    ap.add_argument("--nodes", default="5000")
    ap.add_argument("--distances", default="30,40,50,60")
    ap.add_argument("--seed", type=int, default=10_200)
    ap.add_argument("--pairs", type=int, default=4000)
    args = ap.parse_args()
    world = UrbanWorld.load(args.scene)
    print(f"{world.scene.name}, seed {args.seed} ({seed_kind(args.seed)} set)")
    rng = np.random.default_rng(args.seed)
    for n in (int(v) for v in args.nodes.split(",")):
        for d in (float(v) for v in args.distances.split(",")):
            t0 = time.perf_counter()
            rm = Roadmap.build(world.space, world.planner, n, connection_distance=d,
                               seed=args.seed)
            e = rm.edges
            graph = csr_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
            count, label = connected_components(graph, directed=False)
            i, j = rng.integers(0, n, args.pairs), rng.integers(0, n, args.pairs)
            far = np.linalg.norm(rm.nodes[i, :2] - rm.nodes[j, :2], axis=1) >= 1000.0
            joined = (label[i] == label[j])[far]
            print(f"{n} nodes, {d:g} m: {len(e):,} clear edges, {count} components, largest "
                  f"{np.bincount(label).max()}, 1 km pairs joined {joined.mean():.1%} of "
                  f"{far.sum()} ({time.perf_counter() - t0:.1f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
