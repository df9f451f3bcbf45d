#!/usr/bin/env python3
"""Benchmark: cargo_prm's PRM-SL against OMPL's PRM (Python bindings), in one run.

    python tools/bench_prm.py [--repeats 5] [--quick]

Both planners get the same map (inflated by the same robot radius), the same number of samples,
the same connection rule and an equivalent validity checker:

* cargo_prm: ``Roadmap.build`` + ``query`` with the grid checker (exact cell traversal).
* OMPL: ``og.PRM`` with a Python state-validity callback looking up the same inflated grid,
  motion checks discretised at half a cell (``setStateValidityCheckingResolution``),
  ``constructRoadmap`` until the same number of milestones, then ``solve`` (start and goal
  attached to the roadmap, shortest path by A*).

OMPL's PRM in its Python bindings connects each milestone to its k nearest neighbours (it has
no radius option), so both use ``k`` nearest neighbours (k = 10, OMPL's default). cargo_prm's
MATLAB-style radius rule is timed as well, for reference.

Cases: the 26 x 27 env2 map with 350 nodes and the 100 m x 60 m office with 10,000 nodes.
Each planner runs its seeds back to back (steady state, as ``timeit`` repeats a statement) with
the garbage collector paused during each timed run, for both planners alike. Prints per case the
median build + query time of each, the time ratio (OMPL / cargo_prm) and the mean path-length
ratio (cargo_prm / OMPL) over the seeds where both found a path.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm import NoPathError, Roadmap, query  # noqa: E402
from cargo_prm.resources import scenes_dir  # noqa: E402
from indoor.world import IndoorWorld  # noqa: E402


@dataclass(frozen=True)
class Case:
    name: str
    map_file: str
    nodes: int
    k: int
    radius: float
    robot_radius: float
    start: tuple[float, float]
    goal: tuple[float, float]


CASES = (
    Case("env2 26x27, 350 nodes", "indoor/env2.txt", 350, 10, 3.0, 0.2, (3.0, 3.0),
         (23.0, 23.0)),
    Case("office 100x60 m, 10k nodes", "indoor/office.yaml", 10_000, 10, 1.5, 0.2,
         (2.0, 18.5), (97.5, 41.5)),
)


def paused_gc(fn):
    """Run ``fn`` with the garbage collector paused (as ``timeit`` does)."""

    def wrapper(*args, **kwargs):
        gc.disable()
        try:
            return fn(*args, **kwargs)
        finally:
            gc.enable()

    return wrapper


@paused_gc
def run_cargo(world: IndoorWorld, case: Case, seed: int, use_k: bool) -> tuple[float, float]:
    t0 = time.perf_counter()
    roadmap = Roadmap.build(world.space, world.planner, case.nodes,
                            k=case.k if use_k else None,
                            connection_distance=None if use_k else case.radius, seed=seed)
    try:
        length = query(roadmap, world.planner, np.array(case.start), np.array(case.goal)).length
    except NoPathError:
        length = float("nan")
    return time.perf_counter() - t0, length


@paused_gc
def run_ompl(world: IndoorWorld, case: Case, seed: int) -> tuple[float, float, int]:
    from ompl import base as ob
    from ompl import geometric as og

    grid = world.inflated
    occ_rows = grid.occupied.tolist()  # nested lists: the fastest look-up from Python
    ox, oy = grid.origin
    inv = 1.0 / grid.resolution
    rows, cols = grid.rows, grid.cols

    def valid(state) -> bool:
        ix = int((state[0] - ox) * inv)
        iy = int((state[1] - oy) * inv)
        return 0 <= ix < cols and 0 <= iy < rows and not occ_rows[iy][ix]

    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    for axis in range(2):
        bounds.setLow(axis, float(world.space.low[axis]))
        bounds.setHigh(axis, float(world.space.high[axis]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(valid)
    si.setStateValidityCheckingResolution(0.5 * grid.resolution / space.getMaximumExtent())
    si.setup()
    start, goal = space.allocState(), space.allocState()
    start[0], start[1] = case.start
    goal[0], goal[1] = case.goal
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(start, goal)
    prm = og.PRM(si)
    prm.setMaxNearestNeighbors(case.k)
    prm.setProblemDefinition(pdef)
    prm.setup()
    t0 = time.perf_counter()
    prm.constructRoadmap(ob.PlannerTerminationCondition(lambda: prm.milestoneCount() >= case.nodes))
    status = prm.solve(ob.timedPlannerTerminationCondition(30.0))
    elapsed = time.perf_counter() - t0
    solved = str(status) == "Exact solution"
    length = pdef.getSolutionPath().length() if solved else float("nan")
    return elapsed, length, prm.milestoneCount()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20, help="seeds per case (default 20)")
    parser.add_argument("--quick", action="store_true", help="only the small case")
    args = parser.parse_args(argv)
    try:
        import ompl  # noqa: F401
    except ImportError:
        print("OMPL's Python bindings are missing: pip install ompl (the dev extra has it)")
        return 2
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    ou.RNG.setSeed(1)  # OMPL allows one seed per process, before any sampling
    for case in CASES[:1] if args.quick else CASES:
        world = IndoorWorld.load(scenes_dir() / case.map_file, case.robot_radius)
        run_cargo(world, case, 0, True)  # warm caches and imports
        # each planner runs its seeds back to back (steady state, as timeit repeats a statement)
        seeds = range(args.repeats)
        runs_k = [run_cargo(world, case, seed, True) for seed in seeds]
        runs_r = [run_cargo(world, case, seed, False) for seed in seeds]
        runs_o = [run_ompl(world, case, seed) for seed in seeds]
        ours_k = [t for t, _ in runs_k]
        ours_r = [t for t, _ in runs_r]
        theirs = [t for t, _, _ in runs_o]
        ompl_nodes = [m for _, _, m in runs_o]
        len_ratio = [lk / lo for (_, lk), (_, lo, _) in zip(runs_k, runs_o, strict=True)
                     if np.isfinite(lk) and np.isfinite(lo)]
        med_k, med_r, med_o = (statistics.median(v) for v in (ours_k, ours_r, theirs))
        print(f"== {case.name} (k={case.k}, robot radius {case.robot_radius} m, "
              f"{args.repeats} seeds)")
        print(f"  cargo_prm build+query, k={case.k}:        {med_k * 1e3:9.1f} ms")
        print(f"  cargo_prm build+query, radius {case.radius:g} m:  {med_r * 1e3:9.1f} ms")
        print(f"  OMPL PRM  build+query, k={case.k}:        {med_o * 1e3:9.1f} ms "
              f"(milestones after solve: {int(np.median(ompl_nodes))})")
        print(f"  speed-up (OMPL / cargo_prm, same k):      {med_o / med_k:9.1f} x")
        if len_ratio:
            print(f"  path length ratio (cargo_prm / OMPL):     {np.mean(len_ratio):9.3f} "
                  f"(mean of {len(len_ratio)} seeds where both found a path)")
        else:
            print("  path length ratio: no seed where both found a path")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
