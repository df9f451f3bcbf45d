#!/usr/bin/env python3
"""Repeat Table II of the DDPG+PRM paper: path length against PRM connection distance.

    python tools/table_connection_distance.py [--map scenes/indoor/env2.txt] [--runs 10]

Start (3, 3), goal (23, 23), 350 nodes, connection distance 1 to 5, ten seeded runs each
(seeds 0..runs-1). Prints the success rate, the mean number of waypoints (start and goal
included, as MATLAB's ``findpath`` returns them) and the mean path length over the successful
runs, beside the paper's figures.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm import NoPathError, Roadmap, query  # noqa: E402
from indoor.world import IndoorWorld, default_map_path  # noqa: E402

PAPER = {1: (0.0, 0.0), 2: (25.6, 34.616), 3: (17.8, 32.099), 4: (14.3, 32.036),
         5: (12.2, 31.369)}  # distance: (average nodes, average path distance)


def run(map_path: Path, runs: int, nodes: int, robot_radius: float) -> list[dict]:
    world = IndoorWorld.load(map_path, robot_radius)
    start, goal = np.array([3.0, 3.0]), np.array([23.0, 23.0])
    rows = []
    for distance in (1, 2, 3, 4, 5):
        lengths, waypoints = [], []
        for seed in range(runs):
            roadmap = Roadmap.build(world.space, world.planner, nodes,
                                    connection_distance=float(distance), seed=seed)
            try:
                path = query(roadmap, world.planner, start, goal)
            except NoPathError:
                continue
            lengths.append(path.length)
            waypoints.append(path.n_waypoints)
        rows.append({
            "distance": distance,
            "success": len(lengths) / runs,
            "waypoints": float(np.mean(waypoints)) if waypoints else 0.0,
            "length": float(np.mean(lengths)) if lengths else 0.0,
        })
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--map", type=Path, default=default_map_path())
    parser.add_argument("--runs", type=int, default=10)
    parser.add_argument("--nodes", type=int, default=350)
    parser.add_argument("--robot-radius", type=float, default=0.2)
    args = parser.parse_args(argv)
    rows = run(args.map, args.runs, args.nodes, args.robot_radius)
    print(f"map {args.map}, start (3, 3), goal (23, 23), {args.nodes} nodes, {args.runs} runs")
    print("| connection distance | success | mean waypoints | mean path length | "
          "paper: mean nodes | paper: mean path length |")
    print("|---:|---:|---:|---:|---:|---:|")
    for row in rows:
        paper_nodes, paper_length = PAPER[row["distance"]]
        length = f"{row['length']:.3f}" if row["success"] else "no path"
        paper = f"{paper_length:.3f}" if paper_length else "no path"
        print(f"| {row['distance']} | {row['success']:.0%} | {row['waypoints']:.1f} | {length} | "
              f"{paper_nodes:.1f} | {paper} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
