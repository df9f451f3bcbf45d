"""``cargo-prm urban plan``: PRM-SL through a city mesh, written as a waypoint mission."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from cargo_prm.cli_args import (
    add_quiet_argument,
    non_negative_float,
    non_negative_int,
    positive_float,
    positive_int,
    vector,
)
from cargo_prm.errors import InputError

DEFAULT_NODES = 5000
DEFAULT_CONNECTION_DISTANCE = 100.0
MISSION_SUFFIXES = (".plan", ".waypoints", ".txt", ".kml", ".geojson")


CONTROLLERS = ("rl", "rl-net", "pd", "pd+shield", "mpc", "tracker")
CONDITIONS = ("baseline", "long-hops", "moving-start", "wind-gusts", "heavy-load",
              "pass-through", "near-limits")  # urban.conditions.CONDITIONS, without importing


def register(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="urban_command", metavar="SUBCOMMAND",
                                parser_class=type(parser))
    sub.required = True
    plan = sub.add_parser("plan", help="plan through a city mesh and write a mission",
                          description="Build (or load) a 3-D roadmap in a city scene, plan from "
                          "start to goal, write the mission and a picture.")
    plan.add_argument("--scene", type=Path, help="scene mesh (.glb/.gltf/.obj/.stl/.ply/.off) "
                      "or a shipped scene by name (downtown, helsinki, training_block) "
                      "with its sidecar (default: the shipped downtown)")
    start = plan.add_mutually_exclusive_group()
    start.add_argument("--start", type=vector(3, "E,N,U"),
                       help="start in scene ENU metres (--start=-5,3,30 for a negative value; "
                       "default: the scene's default start)")
    start.add_argument("--start-geo", type=vector(3, "LAT,LON,ALT"),
                       help="start as latitude, longitude (deg) and altitude (m above mean sea "
                       "level, not above ground; default: --start)")
    goal = plan.add_mutually_exclusive_group()
    goal.add_argument("--goal", type=vector(3, "E,N,U"),
                      help="goal in scene ENU metres (default: the scene's default goal)")
    goal.add_argument("--goal-geo", type=vector(3, "LAT,LON,ALT"),
                      help="goal as latitude, longitude (deg) and altitude (m above mean sea "
                      "level, not above ground; default: --goal)")
    plan.add_argument("--nodes", type=positive_int,
                      help=f"roadmap nodes (default {DEFAULT_NODES})")
    rule = plan.add_mutually_exclusive_group()
    rule.add_argument("--connection-distance", type=positive_float,
                      help=f"try every pair of nodes closer than this, metres "
                           f"(default {DEFAULT_CONNECTION_DISTANCE:g})")
    rule.add_argument("--k", type=positive_int,
                      help="connect each node's k nearest neighbours instead (default: off)")
    plan.add_argument("--alt-band", type=vector(2, "MIN,MAX"), default=None,
                      help="allowed height above ground, metres (default 10,120)")
    plan.add_argument("--seed", type=non_negative_int,
                      help="seed of the roadmap's node sampler (default 0)")
    plan.add_argument("--roadmap", type=Path,
                      help="roadmap file (.npz): loaded if it exists and matches the options "
                           "given, otherwise built and saved there (default: none)")
    plan.add_argument("--rebuild", action="store_true",
                      help="build the --roadmap file anew and overwrite it (default: reuse it)")
    smooth = plan.add_mutually_exclusive_group()
    smooth.add_argument("--no-smooth", dest="smooth", action="store_const", const=False,
                        help="keep the raw roadmap path (default with sl)")
    smooth.add_argument("--smooth", dest="smooth", action="store_const", const=True,
                        help="shortcut-smooth the path (default with sl; with rl every "
                        "shortcut is rolled out anew and replaces judged legs: off by default, "
                        "on downtown it took 5 minutes and shortened nothing)")
    plan.add_argument("--hold", type=non_negative_float, default=0.0,
                      help="seconds to hover at the delivery point (default 0)")
    plan.add_argument("--finish", choices=("land", "rtl"), default="land",
                      help="land at the goal or return to launch along the path reversed "
                      "(default land)")
    plan.add_argument("--land-on", choices=("ground", "roof"), default="ground",
                      help="where the final descent at the goal ends: the ground, or the roof "
                      "below the goal (default ground); the descent is checked either way")
    plan.add_argument("--out", type=Path, help="mission file: .plan, .waypoints, .kml, "
                      ".geojson (default: none)")
    plan.add_argument("--plot", type=Path, help="picture of the plan (.png; default: none)")
    add_local_planner_arguments(plan)
    add_quiet_argument(plan)
    plan.set_defaults(handler=run_plan)

    from urban.fly_sim import register_fly_sim

    register_fly_sim(sub)

    register_eval_prm(sub)

    ev = sub.add_parser("eval-controller", help="evaluate swing-free controllers",
                        description="Fly seeded random flights of one or every evaluation "
                        "condition (urban/conditions.py) with sensor and actuation noise and "
                        "wind; print a table per condition and controller and write a "
                        "picture of a typical flight.")
    ev.add_argument("--controller", type=_controllers, default=list(CONTROLLERS),
                    metavar="|".join(CONTROLLERS + ("all",)),
                    help="rl: the learned TD3+BC policy (--policy) behind its swing shield "
                    "(urban/shield.py), which replaces a command forecast to swing the load "
                    "past the bound; rl-net: the same policy network alone, no shield; pd: a "
                    "naive proportional-derivative position controller that ignores the "
                    "swing; pd+shield: that PD behind the same shield; mpc: a receding-"
                    "horizon linear MPC (urban/linear_mpc.py: one OSQP QP per flight and "
                    "control step from the measured state, warm-started; every condition); "
                    "tracker: a CasADi minimum-time plan within 60%% of the bound per task, "
                    "flown by a tracker (rest-to-rest conditions only); several separated by "
                    "commas; all: every one of them (default all)")
    ev.add_argument("--reference-tasks", type=non_negative_int, default=100,
                    help="the first N tasks of each condition get a CasADi minimum-time plan "
                    "with the full swing bound, the time reference (flights from rest only; "
                    "default 100)")
    ev.add_argument("--condition", choices=CONDITIONS + ("all",), default="baseline",
                    help="task distribution (urban/conditions.py; default baseline: the "
                    "shipped policy's training task with the 1 s dwell rule)")
    ev.add_argument("--wind", type=non_negative_float, default=None,
                    help="steady wind's maximum speed, m/s (default: the condition's, 1.5 "
                    "or 3 for wind-gusts)")
    ev.add_argument("--tasks", type=positive_int, default=1000,
                    help="number of random flights per controller and condition "
                    "(default 1000)")
    ev.add_argument("--seed", type=non_negative_int, default=None,
                    help="seed of the tasks, the same for every condition; the noise and wind "
                    "use seed + 1 (default: each condition's first seed of --seeds)")
    ev.add_argument("--seeds", choices=("report", "selection"), default="report",
                    help="declared seed set (urban/seeds.py) the default seeds come from: "
                    "report (the README's figures) or selection (choosing settings; "
                    "default report)")
    ev.add_argument("--policy", type=Path,
                    help="policy stem (.pt + .json; default: the shipped TD3+BC policy)")
    ev.add_argument("--no-noise", action="store_true",
                    help="fly without sensor and actuation noise and wind (default: with)")
    ev.add_argument("--plot", type=Path, default=Path("controller_flight.png"),
                    help="picture of a typical flight of the last condition (.png; default "
                    "controller_flight.png)")
    ev.add_argument("--json", type=Path, help="also write the tables as JSON (default: none)")
    add_quiet_argument(ev)
    ev.set_defaults(handler=run_eval)


def register_eval_prm(sub) -> None:
    """``cargo-prm urban eval-prm`` (the work is in :mod:`urban.eval_prm`)."""
    from urban.seeds import PRM_REPORT_SEED, PRM_SELECTION_SEEDS

    ev = sub.add_parser("eval-prm", help="PRM-SL vs PRM-RL on long random queries",
                        description="Random queries at least --min-distance apart across the "
                        "scene, each planned with PRM-SL and with PRM-RL (one lazily "
                        "validated roadmap shared by all queries) and flown with wind, gusts "
                        "and noise: the swing-free agent on the PRM-SL route, the agent on "
                        "the PRM-RL route, the naive PD on the PRM-SL route. Prints per "
                        "method success, bound violations, collisions, time-outs, flight "
                        "time and path length, and the roadmaps' build figures.")
    ev.add_argument("--scene", type=Path, help="scene mesh or shipped scene name (default: the "
                    "shipped downtown)")
    ev.add_argument("--alt-band", type=vector(2, "MIN,MAX"), default=None,
                    help="allowed height above ground, metres (default 10,120)")
    ev.add_argument("--queries", type=positive_int, default=100,
                    help="random queries (default 100)")
    ev.add_argument("--seed", type=non_negative_int, default=PRM_REPORT_SEED,
                    help=f"seed of queries, roadmaps, rollouts and flights (default "
                    f"{PRM_REPORT_SEED}, the report seed; settings were chosen on "
                    f"{PRM_SELECTION_SEEDS.start}-{PRM_SELECTION_SEEDS.stop - 1})")
    ev.add_argument("--min-distance", type=positive_float, default=1000.0,
                    help="least start-goal distance, metres (default 1000)")
    ev.add_argument("--nodes", type=positive_int, default=DEFAULT_NODES,
                    help=f"PRM-RL roadmap nodes (default {DEFAULT_NODES})")
    ev.add_argument("--connection-distance", type=positive_float, default=None,
                    help="PRM-RL connection distance, metres, at most the agent's validated "
                    "60 m (default 60)")
    ev.add_argument("--sl-nodes", type=positive_int, default=DEFAULT_NODES,
                    help=f"PRM-SL roadmap nodes (default {DEFAULT_NODES})")
    ev.add_argument("--sl-connection-distance", type=positive_float,
                    default=DEFAULT_CONNECTION_DISTANCE,
                    help=f"PRM-SL connection distance, metres (default "
                    f"{DEFAULT_CONNECTION_DISTANCE:g})")
    ev.add_argument("--rollouts", type=positive_int, default=20,
                    help="PRM-RL rollouts per candidate edge (default 20)")
    ev.add_argument("--threshold", type=positive_float, default=0.9,
                    help="least success fraction that keeps a PRM-RL edge, in (0, 1] "
                    "(default 0.9)")
    ev.add_argument("--objective", choices=("cost", "reliability"), default="reliability",
                    help="PRM-RL path: reliability, the highest product of edge success rates "
                    "(ties to paths already judged), or cost, the fastest (default "
                    "reliability)")
    ev.add_argument("--policy", type=Path,
                    help="policy stem (.pt + .json; default: the shipped TD3+BC policy)")
    ev.add_argument("--no-shield", action="store_true",
                    help="the policy network alone, in the rollouts and the flights (default: "
                    "behind its swing shield)")
    ev.add_argument("--no-margins", action="store_true",
                    help="PRM-RL rollouts succeed by the executive's rules alone (default: "
                    "they must also keep the validation margins, urban.prm_rl."
                    "ValidationMargins)")
    ev.add_argument("--roadmap", type=Path,
                    help="also save the PRM-RL roadmap with its verdicts here after each "
                    "query (.npz; default: none)")
    ev.add_argument("--json", type=Path, help="write the figures as JSON (default: none)")
    ev.add_argument("--missions-dir", type=Path,
                    help="write each PRM-RL route as a mission query_NNN.plan in this folder "
                    "(created if missing; default: none)")
    add_quiet_argument(ev)
    ev.set_defaults(handler=run_eval_prm)


def run_eval_prm(args: argparse.Namespace) -> int:
    import json

    from cargo_prm.atomic import write_text_atomic
    from cargo_prm.cli_args import progress_of
    from cargo_prm.outputs import check_writable
    from urban.eval_prm import METHODS, eval_prm
    from urban.prm_rl import DEFAULT_RL_CONNECTION, MAX_EDGE

    if args.json is not None:
        if args.json.suffix.lower() != ".json":
            raise InputError(f"report output {args.json} must end in .json")
        check_writable(args.json, "report")
    if args.roadmap is not None:
        if args.roadmap.suffix.lower() != ".npz":
            raise InputError(f"roadmap file {args.roadmap} must end in .npz")
        check_writable(args.roadmap, "roadmap")
    if args.missions_dir is not None:
        if args.missions_dir.exists() and not args.missions_dir.is_dir():
            raise InputError(f"--missions-dir {args.missions_dir} is a file; give a folder")
        check_writable(args.missions_dir / "query_001.plan" if args.missions_dir.is_dir()
                       else args.missions_dir, "missions folder")
    if not 0.0 < args.threshold <= 1.0:
        raise InputError(f"--threshold must lie in (0, 1], got {args.threshold:g}")
    args.connection_distance = args.connection_distance or DEFAULT_RL_CONNECTION
    if args.connection_distance > MAX_EDGE:
        raise InputError(f"--connection-distance {args.connection_distance:g} is longer than "
                         f"the {MAX_EDGE:g} m the swing-free agent was validated on")
    if args.policy is not None:
        from urban.policy import TorchPolicy

        TorchPolicy.load(args.policy)  # a bad policy file is refused before any work
    if args.missions_dir is not None:
        args.missions_dir.mkdir(exist_ok=True)
    report = eval_prm(args, progress=progress_of(args))
    print(f"{'method':<16} {'success':>8} {'violations':>10} {'building':>8} {'band':>5} "
          f"{'time-outs':>9} {'no path':>7} {'time s':>7} {'path m':>7} {'legs':>5}")
    for method in METHODS:
        m = report["methods"][method]
        print(f"{method:<16} {m['success']:>8.1%} {m['bound_violations']:>10d} "
              f"{m['collisions_building']:>8d} {m['collisions_band']:>5d} {m['timeouts']:>9d} "
              f"{m['no_path']:>7d} {_num(m['mean_flight_time_s']):>7} "
              f"{_num(m['mean_path_length_m']):>7} {_num(m['mean_legs']):>5}")
    sl, rl = report["roadmaps"]["prm-sl"], report["roadmaps"]["prm-rl"]
    print(f"roadmap PRM-SL: {sl['nodes']} nodes, {sl['edges']:,} edges, built in "
          f"{sl['build_s']:.1f} s")
    print(f"roadmap PRM-RL: {rl['nodes']} nodes, {rl['kept']:,} kept of {rl['judged']:,} "
          f"judged ({rl['candidates']:,} candidates), geometric build "
          f"{rl['geometric_build_s']:.1f} s, queries {rl['queries_s']:.0f} s (first "
          f"{_num(rl['first_query_s'])} s)")
    if args.json is not None:
        write_text_atomic(args.json, json.dumps(report, indent=2, default=_json_default) + "\n")
        print(f"wrote     {args.json}")
    return 0


def _num(value) -> str:
    return "-" if value is None else f"{value:.1f}"


def add_local_planner_arguments(parser: argparse.ArgumentParser) -> None:
    """``--local-planner rl|sl`` and the PRM-RL settings (urban/prm_rl.py)."""
    parser.add_argument("--local-planner", choices=("sl", "rl"), default="sl",
                        help="sl: PRM-SL, an edge is a collision-free straight segment (cost: "
                        "length); rl: PRM-RL, an edge is kept when the swing-free agent flies it "
                        "in enough noisy rollouts through the scene (cost: mean flight time; "
                        "default sl)")
    parser.add_argument("--policy", type=Path,
                        help="with rl: policy stem (.pt + .json; default: the shipped TD3+BC "
                        "policy)")
    parser.add_argument("--no-shield", action="store_true",
                        help="with rl: the policy network alone (default: behind its swing "
                        "shield, urban/shield.py)")
    parser.add_argument("--rollouts", type=positive_int,
                        help="with rl: rollouts per candidate edge (default 20)")
    parser.add_argument("--threshold", type=positive_float,
                        help="with rl: least success fraction that keeps an edge, in (0, 1] "
                        "(default 0.9)")
    parser.add_argument("--objective", choices=("cost", "reliability"), default="cost",
                        help="path the query picks: cost, the cheapest (PRM-SL: shortest; "
                        "PRM-RL: fastest by mean flight time), or reliability, the highest "
                        "product of edge success rates (ties by cost; default cost)")
    parser.add_argument("--rollout-seed", type=non_negative_int,
                        help="with rl: seed of the rollouts' noise and hand-over states "
                        "(default 0)")
    parser.add_argument("--no-margins", action="store_true",
                        help="with rl: a rollout succeeds by the executive's rules alone "
                        "(default: it must also keep the validation margins, clearance from "
                        "the buildings and time to spare, urban.prm_rl.ValidationMargins)")
    from urban.prm_rl_cli import add_rl_scale_arguments

    add_rl_scale_arguments(parser)


def rl_planner(args: argparse.Namespace, world, progress=None):
    """The PRM-RL local planner the arguments ask for (None with ``--local-planner sl``);
    bad settings are refused before any work."""
    rl_only = {"--policy": args.policy, "--rollouts": args.rollouts,
               "--threshold": args.threshold, "--rollout-seed": args.rollout_seed,
               "--no-shield": args.no_shield or None, "--no-margins": args.no_margins or None}
    if args.local_planner != "rl":
        given = [k for k, v in rl_only.items() if v is not None]
        if given:
            raise InputError(f"{', '.join(given)} only apply with --local-planner rl")
        return None
    from urban.prm_rl import (
        DEFAULT_RL_CONNECTION,
        MAX_EDGE,
        NO_MARGINS,
        RLPlannerConfig,
        UrbanRollout,
        ValidationMargins,
        load_agent,
        single_thread_torch,
    )

    reach = MAX_EDGE if args.k else (args.connection_distance or DEFAULT_RL_CONNECTION)
    if reach > MAX_EDGE:
        raise InputError(f"--connection-distance {reach:g} is longer than the {MAX_EDGE:g} m "
                         "the swing-free agent was validated on; give at most that with "
                         "--local-planner rl")
    single_thread_torch()
    config = RLPlannerConfig(n_rollouts=args.rollouts or 20,
                             threshold=0.9 if args.threshold is None else args.threshold,
                             seed=args.rollout_seed or 0, max_distance=reach,
                             margins=NO_MARGINS if args.no_margins else ValidationMargins())
    agent = load_agent(args.policy, shield=not args.no_shield)
    return UrbanRollout(world, agent, config)


def run_plan(args: argparse.Namespace) -> int:
    from cargo_prm.cli_args import progress_of
    from cargo_prm.outputs import OutputFiles
    from urban.collision import AltitudeBand
    from urban.world import UrbanWorld

    if args.out is not None and args.out.suffix.lower() not in MISSION_SUFFIXES:
        raise InputError(f"mission output {args.out} must end in {', '.join(MISSION_SUFFIXES)}")
    if args.plot is not None and args.plot.suffix.lower() != ".png":
        raise InputError(f"plot output {args.plot} must end in .png")
    band = AltitudeBand(*args.alt_band) if args.alt_band is not None else AltitudeBand()
    if args.roadmap is not None and args.roadmap.suffix.lower() != ".npz":
        raise InputError(f"roadmap file {args.roadmap} must end in .npz")
    writes_roadmap = args.roadmap is not None and (args.rebuild or not args.roadmap.exists())
    # every output is checked before the work; none is written unless all are
    outputs = OutputFiles(out=args.out, plot=args.plot,
                          roadmap=args.roadmap if writes_roadmap else None)
    progress = progress_of(args)
    t0 = time.perf_counter()
    world = UrbanWorld.load(args.scene, band)
    t_scene = time.perf_counter() - t0
    print(f"scene     {world.scene.name}: {len(world.scene.faces)} triangles, origin "
          f"{world.scene.origin[0]:.5f}, {world.scene.origin[1]:.5f}, band "
          f"{band.min_height:g}-{band.max_height:g} m", flush=True)
    if args.out is not None:
        world.scene.geo_frame()  # a mission needs a geo-referenced scene: refuse before work
    start, goal = _endpoints(args, world)
    _check_endpoint(world, start, "start")
    _check_endpoint(world, goal, "goal")
    land_z = _check_flown_ends(world, start, goal, args)
    print(f"task      start ({_enu(start)}), goal ({_enu(goal)}) ENU m", flush=True)
    from urban.prm_rl_cli import check_rl_scale_arguments

    check_rl_scale_arguments(args)
    rl = rl_planner(args, world)
    planner, release = world.planner, (lambda: None)
    if rl is not None:
        from urban.end_room import check_end_room

        check_end_room(world.checker, start, "start")
        check_end_room(world.checker, goal, "goal")
        from cargo_prm.sharding import sharded

        print(f"planner   PRM-RL: {rl.n_rollouts} rollouts per edge, kept at >= "
              f"{rl.threshold:g} success, edges up to {rl.max_distance:g} m, agent {rl.agent.name}",
              flush=True)
        # configured for this query first: a sharded planner ships a copy to its workers
        planner, release = sharded(rl.for_query(start, goal), args.workers, args.ray_address)
    try:
        return _plan_with(args, world, rl, planner, start, goal, land_z, outputs, progress,
                          t_scene)
    finally:
        release()


def _plan_with(args, world, rl, planner, start, goal, land_z, outputs, progress,
               t_scene: float) -> int:
    """``run_plan`` once the planner is chosen: roadmap, query, mission, picture."""
    from cargo_prm.missions import write_mission
    from cargo_prm.query import query
    from cargo_prm.roadmap import Roadmap
    from cargo_prm.roadmap_reuse import reuse_or_build

    with outputs:
        def build() -> Roadmap:
            default = DEFAULT_CONNECTION_DISTANCE if rl is None else rl.max_distance
            distance = None if args.k else (args.connection_distance or default)
            nodes, seed = args.nodes or DEFAULT_NODES, args.seed or 0
            print(f"settings  {nodes} nodes, {_rule(distance, args.k)}, seed {seed}; "
                  "building ...", flush=True)
            return Roadmap.build(world.space, planner, nodes, connection_distance=distance,
                                 k=args.k, seed=seed, meta=world.meta(), progress=progress)

        lazy = None
        if rl is None:
            roadmap, origin, t_build = reuse_or_build(args.roadmap, planner, _asked(args),
                                                      args.rebuild, build)
        else:  # PRM-RL: verdicts per candidate edge, lazy or eager (urban.prm_rl_cli)
            from urban.prm_rl_cli import rl_roadmap, validation_of

            nodes = args.nodes or DEFAULT_NODES
            lazy, origin, t_build = rl_roadmap(world, planner, {
                "nodes": nodes, "connection_distance": None if args.k else
                (args.connection_distance or rl.max_distance), "k": args.k,
                "seed": args.seed or 0, "asked": _asked(args)},
                validation_of(args, nodes), args.roadmap, args.rebuild, progress)
            roadmap = lazy.validated_roadmap()
        info = roadmap.summary()
        rule = _rule(info["connection_distance"], info["k"])
        print(f"roadmap   {info['nodes']} nodes, {info['edges']} edges, {info['components']} "
              f"components, {rule} ({origin})", flush=True)
        t2 = time.perf_counter()
        try:
            smooth = (rl is None) if args.smooth is None else args.smooth
            if lazy is None:
                path = query(roadmap, planner, start, goal, smooth=smooth,
                             objective=args.objective)
            else:
                from urban.prm_rl_cli import rl_query

                path = rl_query(lazy, planner, start, goal, objective=args.objective,
                                min_reliability=args.min_reliability, smooth=smooth,
                                roadmap_file=args.roadmap, progress=progress)
                roadmap = lazy.validated_roadmap()
        finally:
            t_query = time.perf_counter() - t2
            print(f"timing    scene {t_scene * 1e3:.0f} ms, build {t_build * 1e3:.0f} ms, query "
                  f"{t_query * 1e3:.1f} ms")
        print(f"path      {path.n_waypoints} waypoints, length {path.length:.1f} m"
              + ("" if rl is None else f", expected flight time {path.cost:.1f} s, success "
                 f"probability {path.success_probability:.3f} (product over its legs)"))
        if "out" in outputs:
            from urban.delivery import delivery_mission

            mission = delivery_mission(world, path.waypoints, hold_s=args.hold,
                                       finish=args.finish, land_z=land_z)
            write_mission(outputs.staged("out"), mission)
        if "plot" in outputs:
            from urban.plot import plot_urban_plan

            kind = "PRM-SL" if rl is None else "PRM-RL"
            plot_urban_plan(outputs.staged("plot"), world.checker, roadmap, path,
                            title=f"{world.scene.name} {kind}: {info['nodes']} nodes, {rule}, "
                                  f"path {path.length:.0f} m", finish=args.finish,
                            local_planner=args.local_planner)
        outputs.commit()
    if "out" in outputs:
        print(f"wrote     {args.out} ({len(mission.items)} items)")
    if "plot" in outputs:
        print(f"wrote     {args.plot}")
    return 0


def _check_flown_ends(world, start: np.ndarray, goal: np.ndarray,
                      args: argparse.Namespace) -> float | None:
    """Take-off column at the start and (when landing at the goal) the final descent, for the
    whole vehicle; returns the landing surface's scene z (None for a return to launch)."""
    from urban.flight_checks import check_landing, check_takeoff

    if args.finish == "rtl" and args.land_on == "roof":
        raise InputError("--land-on roof needs --finish land (a return to launch lands at home)")
    check_takeoff(world.checker, start)
    if args.finish == "rtl":
        return None
    return check_landing(world.checker, goal, args.land_on)


def _asked(args: argparse.Namespace) -> dict:
    """The roadmap settings given explicitly (checked against a reused --roadmap file)."""
    return {"nodes": args.nodes, "k": args.k, "seed": args.seed,
            "connection_distance": args.connection_distance}


def _enu(point: np.ndarray) -> str:
    return ", ".join(f"{v:.1f}" for v in point)


def _rule(distance: float | None, k: int | None) -> str:
    """The connection rule in words: ``k=10`` or ``connection distance 100 m``."""
    if k is not None:
        bounded = distance is not None and np.isfinite(distance)
        return f"k={k}" + (f" within {distance:g} m" if bounded else "")
    return f"connection distance {distance:g} m"


def _endpoints(args: argparse.Namespace, world) -> tuple[np.ndarray, np.ndarray]:
    given = [args.start, args.start_geo, args.goal, args.goal_geo]
    if any(v is not None for v in given) and (
            (args.start is None and args.start_geo is None)
            or (args.goal is None and args.goal_geo is None)):
        raise InputError("give both a start (--start or --start-geo) and a goal (--goal or "
                         "--goal-geo)")
    if all(v is None for v in given):
        return world.default_endpoints()
    start = args.start if args.start is not None else _geo_point(world, args.start_geo, "start")
    goal = args.goal if args.goal is not None else _geo_point(world, args.goal_geo, "goal")
    return np.asarray(start, float), np.asarray(goal, float)


def _geo_point(world, lat_lon_alt: np.ndarray, name: str) -> np.ndarray:
    """``--start-geo``/``--goal-geo`` in scene ENU, refusing points outside the scene's extent
    and explaining altitudes outside the altitude band (the altitude is AMSL, not above
    ground), under the floor or over the ceiling alike."""
    enu = world.geo_to_enu(lat_lon_alt)
    lat, lon, alt = lat_lon_alt
    low, high = world.space.low, world.space.high
    if not (low[0] <= enu[0] <= high[0] and low[1] <= enu[1] <= high[1]):
        raise InputError(
            f"--{name}-geo {lat:.6f}, {lon:.6f} is outside the scene: {enu[0]:.0f} m east and "
            f"{enu[1]:.0f} m north of its origin ({world.scene.origin[0]:.5f}, "
            f"{world.scene.origin[1]:.5f}), which spans {low[0]:.0f} to {high[0]:.0f} m east and "
            f"{low[1]:.0f} to {high[1]:.0f} m north")
    ground_amsl = world.scene.origin[2] + world.scene.ground_z
    band = world.checker.band
    height = enu[2] - world.scene.ground_z
    if not band.min_height <= height <= band.max_height:
        where = (f"under the floor of {band.min_height:g} m" if height < band.min_height
                 else f"over the ceiling of {band.max_height:g} m")
        raise InputError(
            f"--{name}-geo altitude {alt:g} m is above mean sea level (AMSL), and the ground "
            f"here is at {ground_amsl:.1f} m AMSL, so the point is {height:.1f} m above ground, "
            f"{where}; for {band.min_height:g}-{band.max_height:g} m above ground give an "
            f"altitude of {ground_amsl + band.min_height:.0f}-"
            f"{ground_amsl + band.max_height:.0f} m")
    return enu


def _check_endpoint(world, point: np.ndarray, name: str) -> None:
    """Explain why a start or goal is invalid (band, outside the scene, inside a building)."""
    checker, space = world.checker, world.space
    coords = ", ".join(f"{v:.1f}" for v in point)
    height = point[2] - world.scene.ground_z
    band = checker.band
    if height > band.max_height:
        raise InputError(f"{name} ({coords}) is {height:.1f} m above ground, over the ceiling of "
                         f"{band.max_height:g} m; lower it or raise --alt-band")
    if height < band.min_height:
        raise InputError(f"{name} ({coords}) is {height:.1f} m above ground, under the floor of "
                         f"{band.min_height:g} m; raise it or lower --alt-band")
    if not space.contains(point[None])[0]:
        raise InputError(f"{name} ({coords}) is outside the scene's extent")
    if checker.inside(np.stack([point, point - checker.vehicle.cable_length * np.eye(3)[2]])).any():
        raise InputError(f"{name} ({coords}) is inside a building; choose a point in the open")
    if not checker.points_free(point[None])[0]:
        raise InputError(f"{name} ({coords}) is too close to a building for the vehicle and its "
                         "load; move it away")


def _controllers(text: str) -> list[str]:
    names = list(CONTROLLERS) if text == "all" else [n.strip() for n in text.split(",")]
    bad = [n for n in names if n not in CONTROLLERS]
    if bad or not names:
        which = ", ".join(map(repr, bad)) or repr(text)
        raise argparse.ArgumentTypeError(f"unknown controller {which}; choose from "
                                         f"{', '.join(CONTROLLERS)} or all")
    return names


def run_eval(args: argparse.Namespace) -> int:
    import json
    from dataclasses import asdict, replace

    from cargo_prm.atomic import write_text_atomic
    from cargo_prm.cli_args import progress_of
    from cargo_prm.outputs import OutputFiles
    from urban.conditions import CONDITIONS as DECLARED
    from urban.conditions import condition_task
    from urban.dynamics import QuadLoadParams
    from urban.evaluation import check_batch_fits, condition_tasks, plot_flights
    from urban.seeds import condition_seed, seed_kind

    assert DECLARED == CONDITIONS, "urban.cli.CONDITIONS must list urban.conditions'"
    if args.plot.suffix.lower() != ".png":
        raise InputError(f"plot output {args.plot} must end in .png")
    outputs = OutputFiles(plot=args.plot, json=args.json)  # checked before minutes of flying
    check_batch_fits(args.tasks)  # before the tasks are drawn
    conditions = list(CONDITIONS) if args.condition == "all" else [args.condition]
    names = args.controller
    if args.policy is not None and any(n in ("rl", "rl-net") for n in names):
        from urban.policy import TorchPolicy

        TorchPolicy.load(args.policy)  # a bad policy file is refused before any flying
    params = QuadLoadParams()
    progress = progress_of(args)
    report, last = {}, None
    for condition in conditions:
        task = condition_task(condition, args.wind)
        if args.no_noise:
            task = replace(task, noisy=False)
        seed = (args.seed if args.seed is not None
                else condition_seed(CONDITIONS.index(condition), args.seeds))
        print(f"condition {condition}: {args.tasks} tasks, seed {seed} ({seed_kind(seed)} "
              f"set), noise seed {seed + 1}", flush=True)
        tasks = condition_tasks(args.tasks, task, params, seed)
        reference = np.full(args.tasks, np.nan)
        k = min(args.reference_tasks, args.tasks)
        if k:
            from urban.mpc import reference_times

            reference[:k] = reference_times(tasks.subset(slice(0, k)), task, params,
                                            progress=progress)
            print(f"reference {int(np.isfinite(reference).sum())} of the first {k} tasks "
                  "planned (CasADi, full swing bound)", flush=True)
        results = _fly_controllers(names, tasks, seed, task, params, args, progress)
        rows = [r.row(reference) for r in results]
        _print_table(condition, rows)
        report[condition] = {"seed": seed, "seed_set": seed_kind(seed), "tasks": args.tasks,
                             "reference_tasks": int(np.isfinite(reference).sum()),
                             "task": {k: v for k, v in asdict(task).items()
                                      if not k.startswith("w_")},
                             "rows": rows}
        last = (results, task, tasks)
    with outputs:
        if "json" in outputs:
            write_text_atomic(outputs.staged("json"),
                              json.dumps(report, indent=2, default=_json_default) + "\n")
        results, task, tasks = last
        plot_flights(outputs.staged("plot"), results, task.control_dt, tasks.goals[0],
                     task.swing_bound)
        outputs.commit()
    for name in ("json", "plot"):
        if name in outputs:
            print(f"wrote     {outputs.targets[name]}")
    return 0


def _fly_controllers(names, tasks, seed, task, params, args, progress):
    """Fly ``tasks`` with every controller of ``names``; their results."""
    from urban.controllers import PDController
    from urban.evaluation import fly

    results = []
    for name in names:
        if name in ("rl", "rl-net"):
            from urban.policy import DEFAULT_POLICY, TorchPolicy

            controller = TorchPolicy.load(args.policy or DEFAULT_POLICY)
            controller.name = name
        elif name in ("pd", "pd+shield"):
            controller = PDController(a_max=task.action_scale)
        elif name == "mpc":
            from urban.linear_mpc import LinearMPC

            controller = LinearMPC(params, task)
        else:
            from urban.trajopt import TrajectoryTracker

            if not _rest_to_rest(tasks):
                print(f"skipping  {name}: it plans rest-to-rest flights from rest only",
                      flush=True)
                continue
            controller = TrajectoryTracker(len(tasks), params, task)
            controller.name = name
        if name in ("rl", "pd+shield"):  # these fly behind the swing shield
            from urban.shield import SwingShield

            controller = SwingShield(controller, params, task, name=name)
        print(f"flying {len(tasks)} tasks with {name} ...", flush=True)
        results.append(fly(controller, tasks, seed + 1, task, params, progress=progress))
    return results


def _rest_to_rest(tasks) -> bool:
    from urban.dynamics import hover_state

    return bool(np.allclose(tasks.states, hover_state(len(tasks)))
                and not tasks.pass_through.any() and np.isinf(tasks.ceiling).all()
                and np.isinf(tasks.floor).all())


def _json_default(value):
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, float) and not np.isfinite(value):
        return str(value)
    raise TypeError(f"{type(value).__name__} is not JSON serialisable")


def _print_table(condition: str, rows: list[dict]) -> None:
    def fmt(value, spec):
        return format(value, spec) if value is not None else "-"

    print(f"{condition}:")
    print(f"  {'controller':<10} {'success':>8} {'violations':>10} {'timeouts':>8} "
          f"{'max swing':>10} {'residual':>9} {'time':>7} {'vs ref':>7} {'step':>9} "
          f"{'solve':>9}")
    for row in rows:
        print(f"  {row['controller']:<10} {row['success']:>8.1%} {row['violations']:>10d} "
              f"{row['timeouts']:>8d} {fmt(row['max_swing_deg'], '>8.2f')}deg "
              f"{fmt(row['residual_swing_deg'], '>7.2f')}deg "
              f"{fmt(row['time_to_goal_s'], '>6.2f')}s {fmt(row['time_vs_optimum'], '>7.2f')}"
              f" {row['step_ms']:>7.3f}ms {fmt(row['solve_ms'], '>7.1f')}ms")
    for row in rows:
        if "shield_interventions" in row:
            shield = row.get("shield", {})
            print(f"  {row['controller']}: the shield replaced the controller's command in "
                  f"{row['shield_interventions']:.2%} of the control steps; in "
                  f"{shield.get('fallback_share', 0.0):.0%} of those no candidate was "
                  f"forecast under its threshold ({shield.get('unverified_share', 0.0):.0%}"
                  " not even the recovery command): the margin kept the bound there")
        if "mpc" in row:
            mpc = row["mpc"]
            statuses = ", ".join(f"{k} {v}" for k, v in sorted(mpc["statuses"].items()))
            print(f"  {row['controller']}: {mpc['solves']} QP solves, one per flight and "
                  f"control step: mean {mpc['mean_solve_ms']:.2f} ms, 99th percentile "
                  f"{mpc['p99_solve_ms']:.2f} ms, worst {mpc['max_solve_ms']:.2f} ms, "
                  f"{mpc['over_control_period']} slower than the control period "
                  f"({statuses}); the softened constraints needed slack in "
                  f"{mpc['slack_steps']} solves")
