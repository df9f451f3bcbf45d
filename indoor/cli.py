"""``cargo-prm indoor``: plan on an occupancy map with PRM-SL or PRM-RL, evaluate the agent.

``plan --local-planner sl`` (default) builds a straight-line roadmap; ``--local-planner rl``
builds the PRM-RL roadmap of the trained diff-drive agent (edges kept by noisy rollouts),
queries it for the fastest (``--objective cost``) or most reliable path and flies the agent
along it with the executive. ``eval-agent`` and ``eval-prm`` live in :mod:`indoor.rl_cli`.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cargo_prm.cli_args import (
    add_quiet_argument,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
    vector,
)
from cargo_prm.errors import InputError

DEFAULT_NODES = 350
FLIGHT_FAILED = 4  # exit code: a path was found but the noisy flight along it failed
DEFAULT_CONNECTION_DISTANCE = 3.0


def add_map_arguments(parser: argparse.ArgumentParser) -> None:
    """Options that choose and prepare the map (shared with ``cargo-prm roadmap build``)."""
    parser.add_argument("--map", type=Path, help="occupancy map: .txt/.csv/.npy logical matrix, "
                        ".png/.pgm image or ROS .yaml (default: the shipped env2 map)")
    parser.add_argument("--resolution", type=positive_float,
                        help="metres per cell for matrix and image maps (default 1)")
    parser.add_argument("--robot-radius", type=non_negative_float, default=0.2,
                        help="inflate obstacles by this radius, metres (default 0.2)")


def add_roadmap_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--nodes", type=positive_int,
                        help=f"number of roadmap nodes (default {DEFAULT_NODES})")
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--connection-distance", type=positive_float,
                       help=f"try every pair closer than this, metres "
                            f"(default {DEFAULT_CONNECTION_DISTANCE})")
    group.add_argument("--k", type=positive_int, help="try each node's k nearest neighbours "
                       "instead of a connection distance (default: off)")
    parser.add_argument("--seed", type=non_negative_int,
                        help="seed of the node sampler (default 0)")


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="indoor_command", metavar="SUBCOMMAND",
                                parser_class=type(parser))
    sub.required = True
    plan = sub.add_parser("plan", help="build or load a roadmap and plan a path",
                          description="Build (or load) a PRM-SL roadmap on an occupancy map, "
                          "plan from --start to --goal, write the path and a picture. Exit "
                          "codes: 0 path found (and, with --local-planner rl, flown to the "
                          "goal); 1 no path; 2 bad input; 4 a path was found but the agent's "
                          "noisy flight along it failed (collision or time-out; the path and "
                          "picture are still written).")
    add_map_arguments(plan)
    plan.add_argument("--start", type=vector(2, "X,Y"),
                      help="start X,Y in metres, map frame (default 3,3 on the default map)")
    plan.add_argument("--goal", type=vector(2, "X,Y"),
                      help="goal X,Y in metres, map frame (default 23,23 on the default map)")
    add_roadmap_arguments(plan)
    plan.add_argument("--roadmap", type=Path,
                      help="roadmap file (.npz): loaded if it exists and matches the options "
                           "given, otherwise built and saved there (default: none)")
    plan.add_argument("--rebuild", action="store_true",
                      help="build the --roadmap file anew and overwrite it (default: reuse it)")
    plan.add_argument("--smooth", action="store_true",
                      help="shortcut-smooth the path (default: off)")
    plan.add_argument("--local-planner", choices=("sl", "rl"), default="sl",
                      help="sl: straight lines (PRM-SL); rl: the trained agent's rollouts "
                           "(PRM-RL), then the agent flies the path (default: sl)")
    plan.add_argument("--objective", choices=("cost", "reliability"), default="cost",
                      help="cost: shortest (sl) or fastest (rl); reliability: highest product "
                           "of edge success rates (default: cost)")
    from indoor.rl_cli import add_rl_arguments, add_scale_arguments
    from indoor.rl_cli import register as register_rl

    add_rl_arguments(plan)
    add_scale_arguments(plan)
    plan.add_argument("--out", type=Path, help="write the path (.csv or .json; default: none)")
    plan.add_argument("--plot", type=Path,
                      help="write a picture of map, roadmap and path (.png; default: none)")
    add_quiet_argument(plan)
    plan.set_defaults(handler=run_plan)
    register_rl(sub)


def rule_text(distance: float | None, k: int | None) -> str:
    """The connection rule in words: ``k=10`` or ``connection distance 3 m``."""
    if k is not None:
        return f"k={k}" + (f" within {distance:g} m" if distance not in (None, float("inf"))
                           else "")
    return f"connection distance {distance:g} m"


def connection_of(args: argparse.Namespace) -> tuple[float | None, int | None]:
    if args.k is not None:
        return None, args.k
    return (args.connection_distance or DEFAULT_CONNECTION_DISTANCE), None


def asked_settings(args: argparse.Namespace) -> dict:
    """The roadmap settings given explicitly (for checking a reused ``--roadmap`` file)."""
    return {"nodes": args.nodes, "k": args.k, "seed": args.seed,
            "connection_distance": args.connection_distance
            if args.k is None or args.connection_distance is not None else None}


def warn(message: str) -> None:
    """Print a one-line warning on stderr (the run goes on)."""
    import sys

    print(f"cargo-prm: warning: {message}", file=sys.stderr, flush=True)


def run_plan(args: argparse.Namespace) -> int:
    """``indoor plan``; the Ray workers of ``--workers`` / ``--ray-address`` are released
    when it ends (a second plan in the same process, e.g. a test, can start its own)."""
    releases: list = []
    try:
        return _run_plan(args, releases)
    finally:
        for release in releases:
            release()


def _run_plan(args: argparse.Namespace, releases: list) -> int:
    import numpy as np

    from cargo_prm.cli_args import progress_of
    from cargo_prm.outputs import OutputFiles
    from cargo_prm.path_io import write_path
    from cargo_prm.query import check_endpoints, query
    from cargo_prm.roadmap import Roadmap
    from cargo_prm.roadmap_reuse import reuse_or_build
    from indoor.rl_cli import check_scale_arguments
    from indoor.world import DEFAULT_GOAL, DEFAULT_START, IndoorWorld

    if args.map is not None and (args.start is None or args.goal is None):
        raise InputError("with --map, give --start X,Y and --goal X,Y (metres, map frame)")
    check_scale_arguments(args)
    for target, suffixes in ((args.out, (".csv", ".json")), (args.plot, (".png",)),
                             (args.roadmap, (".npz",))):
        if target is not None and target.suffix.lower() not in suffixes:
            raise InputError(f"{target} must end in {' or '.join(suffixes)}")
    # every output is checked before the work; none is written unless all are
    writes_roadmap = args.roadmap is not None and (args.rebuild or not args.roadmap.exists())
    outputs = OutputFiles(out=args.out, plot=args.plot,
                          roadmap=args.roadmap if writes_roadmap else None)
    start = np.asarray(DEFAULT_START if args.start is None else args.start, dtype=float)
    goal = np.asarray(DEFAULT_GOAL if args.goal is None else args.goal, dtype=float)

    progress = progress_of(args)
    t0 = time.perf_counter()
    world = IndoorWorld.load(args.map, args.robot_radius, args.resolution, warn=warn)
    t_map = time.perf_counter() - t0
    print(f"map       {world.raw.source} ({world.raw.cols} x {world.raw.rows} cells, "
          f"{world.raw.resolution:g} m/cell, robot radius {world.robot_radius:g} m)", flush=True)
    planner, policy = world.planner, None
    if args.local_planner == "rl":
        from cargo_prm.torch_policy import single_thread_torch
        from indoor.evaluation import rl_config_from
        from indoor.prm_rl import load_policy, make_rl_planner, robot_for

        single_thread_torch()
        policy = load_policy(args.policy, robot=robot_for(world))
        planner = make_rl_planner(world, policy, rl_config_from(args, seed=args.seed or 0))
    check_endpoints(world.space, planner, start, goal)  # before minutes of building
    if policy is not None:  # --workers / --ray-address: edges validated on Ray workers
        from cargo_prm.sharding import sharded

        planner, release = sharded(planner, args.workers, args.ray_address)
        releases.append(release)
    with outputs:
        def build() -> Roadmap:
            distance, k = connection_of(args)
            nodes, seed = args.nodes or DEFAULT_NODES, args.seed or 0
            print(f"settings  {nodes} nodes, {rule_text(distance, k)}, seed {seed}; "
                  "building ...", flush=True)
            return Roadmap.build(world.space, planner, nodes, connection_distance=distance,
                                 k=k, seed=seed, meta=world.meta(), progress=progress)

        if policy is None:
            roadmap, origin, t_build = reuse_or_build(args.roadmap, planner,
                                                      asked_settings(args), args.rebuild, build)
        else:  # PRM-RL: verdicts per candidate edge, lazy or eager (indoor.rl_cli)
            from indoor.rl_cli import rl_query, rl_roadmap

            distance, k = connection_of(args)
            lazy, origin, t_build = rl_roadmap(args, world, planner, {
                "nodes": args.nodes or DEFAULT_NODES, "connection_distance": distance, "k": k,
                "seed": args.seed or 0, "asked": asked_settings(args)}, progress)
            roadmap = lazy.validated_roadmap()
        info = roadmap.summary()
        rule = rule_text(info["connection_distance"], info["k"])
        kind = "PRM-RL, directed" if policy is not None else "PRM-SL"
        print(f"roadmap   {info['nodes']} nodes, {info['edges']} edges, {info['components']} "
              f"components, {rule} ({kind}, {origin})", flush=True)
        t2 = time.perf_counter()
        try:
            path = query(roadmap, planner, start, goal, smooth=args.smooth,
                         objective=args.objective) if policy is None else \
                rl_query(args, world, lazy, planner, start, goal, progress)
        finally:
            t_query = time.perf_counter() - t2
            print(f"timing    map {t_map * 1e3:.1f} ms, build {t_build * 1e3:.1f} ms, "
                  f"query {t_query * 1e3:.1f} ms")
        print(f"path      {path.n_waypoints} waypoints, length {path.length:.3f} m "
              f"from ({start[0]:g}, {start[1]:g}) to ({goal[0]:g}, {goal[1]:g})")
        flight = None if policy is None else _fly(world, policy, path, args.seed or 0)
        if "out" in outputs:
            meta = {**world.meta(), "start": start.tolist(), "goal": goal.tolist(),
                    "local_planner": args.local_planner}
            if flight is not None:
                from cargo_prm.executive import OUTCOMES

                meta.update(policy=policy.name, objective=args.objective, flight={
                    "outcome": OUTCOMES[int(flight.outcome[0])],
                    "time_s": float(flight.time[0]), "driven_m": float(flight.path_length[0]),
                    "seed": args.seed or 0})
            write_path(outputs.staged("out"), path, frame="map frame: x right, y up, metres",
                       meta=meta)
        if "plot" in outputs:
            from indoor.plot import plot_plan

            plot_plan(outputs.staged("plot"), world.raw, world.inflated, roadmap, path, start,
                      goal, title=f"{Path(world.raw.source).name}: {info['nodes']} nodes, "
                                  f"{rule}, path {path.length:.2f} m",
                      robot_radius=world.robot_radius,
                      trace=None if flight is None else flight.traces[0])
        outputs.commit()
    for name in ("out", "plot"):
        if name in outputs:
            print(f"wrote     {outputs.targets[name]}")
    if flight is not None and int(flight.outcome[0]) != 1:
        return FLIGHT_FAILED  # a path exists, but the agent did not complete this noisy flight
    return 0


def _fly(world, policy, path, seed: int):
    """Fly the agent along ``path`` once, with noise (seeded), and print the outcome."""
    import numpy as np

    from cargo_prm.executive import OUTCOMES
    from indoor.evaluation import fly_paths

    print(f"path      expected {path.cost:.1f} s, success probability "
          f"{path.success_probability:.3f} (product of the edges' rollout success rates)")
    flight = fly_paths(world, policy, [path.waypoints], np.random.default_rng(seed),
                       record=True)
    print(f"flight    {OUTCOMES[int(flight.outcome[0])]} after {flight.time[0]:.1f} s, "
          f"driven {flight.path_length[0]:.2f} m, {int(flight.legs_done[0])} of "
          f"{path.n_waypoints - 1} legs (noisy, seed {seed})")
    return flight
