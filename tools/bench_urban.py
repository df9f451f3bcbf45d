#!/usr/bin/env python3
"""Benchmark the urban pipeline on the downtown scene.

    python tools/bench_urban.py [--nodes 5000] [--radius 100] [--ompl-nodes N] [--skip-ompl]

Prints, in one run:

1. roadmap build time for ``--nodes`` nodes (connection distance ``--radius``), candidate
   edges validated per second, and how many needed FCL;
2. collision checks per second: our batched capsule check against a bare python-fcl loop
   (``CollisionObject`` + ``collide`` per capsule, transforms precomputed) on the same
   capsules - the practical limit of python-fcl - and the per-check ratio;
3. query time (median of 20 start/goal pairs);
4. OMPL's PRM (Python bindings) with the same validity checker (our ``points_free`` as the
   state-validity callback, motions checked every metre), the same number of nodes and k nearest
   neighbours (OMPL's PRM has no radius option; cargo_prm is timed with the same k), and the
   time ratio.
"""

from __future__ import annotations

import argparse
import gc
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cargo_prm import NoPathError, Roadmap, query  # noqa: E402
from urban.collision import _rotation_z_to  # noqa: E402
from urban.world import UrbanWorld  # noqa: E402


def timed(fn, *args, **kwargs):
    gc.disable()
    try:
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        return time.perf_counter() - t0, out
    finally:
        gc.enable()


def bare_fcl_loop(checker, a, b, radius):
    """The practical limit: one python-fcl collide per capsule, nothing else."""
    import fcl

    axis = b - a
    length = np.linalg.norm(axis, axis=1)
    rot = _rotation_z_to(axis / length[:, None])
    mid = (a + b) / 2
    scene, request = checker._scene_obj, checker._request
    t0 = time.perf_counter()
    hits = 0
    for i in range(len(a)):
        obj = fcl.CollisionObject(fcl.Capsule(radius, float(length[i])),
                                  fcl.Transform(rot[i], mid[i]))
        hits += fcl.collide(obj, scene, request, fcl.CollisionResult()) > 0
    return time.perf_counter() - t0, hits


def run_ompl(world, nodes: int, k: int, start, goal, resolution_m: float):
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_WARN)
    checker = world.checker
    space = ob.RealVectorStateSpace(3)
    bounds = ob.RealVectorBounds(3)
    for axis in range(3):
        bounds.setLow(axis, float(world.space.low[axis]))
        bounds.setHigh(axis, float(world.space.high[axis]))
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    calls = [0]

    def valid(state) -> bool:
        calls[0] += 1
        return bool(checker.points_free(np.array([[state[0], state[1], state[2]]]))[0])

    si.setStateValidityChecker(valid)
    si.setStateValidityCheckingResolution(resolution_m / space.getMaximumExtent())
    si.setup()
    s, g = space.allocState(), space.allocState()
    for i in range(3):
        s[i], g[i] = float(start[i]), float(goal[i])
    pdef = ob.ProblemDefinition(si)
    pdef.setStartAndGoalStates(s, g)
    prm = og.PRM(si)
    prm.setMaxNearestNeighbors(k)
    prm.setProblemDefinition(pdef)
    prm.setup()
    t0 = time.perf_counter()
    prm.constructRoadmap(ob.PlannerTerminationCondition(lambda: prm.milestoneCount() >= nodes))
    status = prm.solve(ob.timedPlannerTerminationCondition(60.0))
    elapsed = time.perf_counter() - t0
    solved = str(status) == "Exact solution"
    length = pdef.getSolutionPath().length() if solved else float("nan")
    return elapsed, length, prm.milestoneCount(), calls[0]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--nodes", type=int, default=5000)
    parser.add_argument("--radius", type=float, default=100.0)
    parser.add_argument("--k", type=int, default=10)
    parser.add_argument("--checks", type=int, default=20000)
    parser.add_argument("--ompl-nodes", type=int, default=None,
                        help="nodes for the OMPL comparison (default: --nodes)")
    parser.add_argument("--skip-ompl", action="store_true")
    args = parser.parse_args(argv)

    world = UrbanWorld.load()
    checker, planner, space = world.checker, world.planner, world.space
    start, goal = world.default_endpoints()
    print(f"scene: downtown, {len(world.scene.faces)} triangles, "
          f"{len(world.scene.buildings())} buildings; band {checker.band.min_height:g}-"
          f"{checker.band.max_height:g} m")

    # 1. roadmap build
    checker.fcl_calls = 0
    t_build, roadmap = timed(Roadmap.build, space, planner, args.nodes,
                             connection_distance=args.radius, seed=0)
    st = roadmap.stats
    print(f"build: {args.nodes} nodes, radius {args.radius:g} m: {t_build:.2f} s "
          f"(sampling {st['sample_s']:.2f} s, neighbours {st['neighbours_s']:.2f} s, "
          f"validation {st['validate_s']:.2f} s); {st['candidates']} candidate edges, "
          f"{st['accepted']} kept, {st['candidates'] / st['validate_s']:,.0f} edges validated/s, "
          f"{checker.fcl_calls} FCL calls")

    # 2. collision checks per second against a bare python-fcl loop
    rng = np.random.default_rng(1)
    a = space.sample(args.checks, rng)
    b = a + rng.normal(0.0, 30.0, a.shape)
    r = checker.vehicle.r_quad
    t_bare, hits_bare = bare_fcl_loop(checker, a, b, r)
    t_ours, ours = timed(checker._capsules_hit, a, b, r)
    assert int(ours.sum()) == hits_bare
    per_bare, per_ours = t_bare / args.checks * 1e6, t_ours / args.checks * 1e6
    print(f"capsule checks: bare python-fcl loop {args.checks / t_bare:,.0f}/s "
          f"({per_bare:.1f} us each); cargo_prm {args.checks / t_ours:,.0f}/s "
          f"({per_ours:.1f} us each): {per_ours / per_bare:.2f}x the limit per check")
    exact = type(checker)(world.scene, checker.vehicle, checker.band, fast_path=False)
    t_seg, _ = timed(exact.segments_free, a[:5000], b[:5000])
    t_fast, _ = timed(checker.segments_free, a[:5000], b[:5000])
    print(f"whole moves (vehicle sweep, exact FCL): {5000 / t_seg:,.0f}/s; with the Open3D "
          f"clearance pre-filter: {5000 / t_fast:,.0f}/s")

    # 3. queries
    free = space.sample(400, rng)
    free = free[checker.points_free(free)][:40]
    times = []
    for i in range(0, len(free) - 1, 2):
        try:
            t, _ = timed(query, roadmap, planner, free[i], free[i + 1])
        except NoPathError:
            continue
        times.append(t)
    t_default, path = timed(query, roadmap, planner, start, goal)
    print(f"query: median {statistics.median(times) * 1e3:.1f} ms over {len(times)} random "
          f"pairs; default start/goal {t_default * 1e3:.1f} ms, path {path.length:.0f} m")

    # 4. OMPL
    if args.skip_ompl:
        return 0
    try:
        import ompl  # noqa: F401
    except ImportError:
        print("OMPL comparison skipped: pip install ompl")
        return 0
    n = args.ompl_nodes or args.nodes
    t_k, rm_k = timed(Roadmap.build, space, planner, n, k=args.k, seed=0)
    t_qk, path_k = timed(query, rm_k, planner, start, goal)
    t_o, len_o, milestones, calls = run_ompl(world, n, args.k, start, goal, 1.0)
    ours_total = t_k + t_qk
    print(f"vs OMPL PRM (k={args.k}, {n} nodes, same validity checker, motions checked every "
          f"1 m): cargo_prm {ours_total:.2f} s, OMPL {t_o:.2f} s ({milestones} milestones, "
          f"{calls} validity calls): {t_o / ours_total:.1f}x faster; path length ratio "
          f"{path_k.length / len_o:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
