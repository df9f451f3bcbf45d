"""``cargo-prm fly``: upload a mission to a MAVLink vehicle (ours or ArduPilot/PX4 SITL) and fly
it, or plan through a scene and fly the plan."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cargo_prm.cli_args import positive_float, vector


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--link", required=True, help="MAVLink URL, e.g. tcp:127.0.0.1:5760")
    parser.add_argument("--mission", type=Path, help="mission file (.plan/.waypoints/.kml/"
                        ".geojson)")
    parser.add_argument("--scene", type=Path, help="plan through this scene first (with --goal)")
    parser.add_argument("--goal", type=vector(3, "E,N,U"), help="goal in scene ENU metres")
    parser.add_argument("--start", type=vector(3, "E,N,U"), help="start in scene ENU metres")
    parser.add_argument("--land-on", choices=("ground", "roof"), help="when planning: the final "
                        "descent ends on the ground or the roof below the goal (default ground)")
    parser.add_argument("--log", type=Path, default=Path("telemetry.csv"))
    parser.add_argument("--plot", type=Path, default=Path("flight.png"))
    parser.add_argument("--timeout", type=positive_float, default=900.0)
    parser.set_defaults(handler=run_fly)


def run_fly(args: argparse.Namespace) -> int:
    from cargo_prm.errors import InputError
    from cargo_prm.flight import fly_mission
    from cargo_prm.link import check_url
    from cargo_prm.missions import read_mission

    check_url(args.link)
    if args.log.suffix.lower() != ".csv":
        raise InputError(f"telemetry log {args.log} must end in .csv")
    if (args.mission is None) == (args.goal is None):
        raise InputError("give either --mission FILE or --goal E,N,U (with --scene) to plan")
    if args.mission is not None:
        if args.land_on:
            raise InputError("--land-on is for planning with --scene; a mission file lands "
                             "where it says")
        mission = read_mission(args.mission)
    else:
        mission = plan_mission(args.scene, args.start, args.goal, land_on=args.land_on or "ground")
    summary = fly_mission(args.link, mission, args.log, args.plot, args.timeout)
    print(json.dumps(summary, indent=2))
    print(f"wrote     {args.log}, {args.plot}")
    return 0


def plan_mission(scene, start, goal, hold: float = 0.0, land_on: str = "ground"):
    import numpy as np

    from cargo_prm.errors import InputError
    from cargo_prm.query import query
    from cargo_prm.roadmap import Roadmap
    from urban.delivery import delivery_mission
    from urban.flight_checks import check_flown_ends
    from urban.world import UrbanWorld

    if scene is None:
        raise InputError("--goal plans through a scene: give --scene NAME|FILE")
    world = UrbanWorld.load(scene)
    world.scene.geo_frame()  # a mission needs the scene's origin: refused before any work
    s, g = world.default_endpoints() if start is None and goal is None else (None, None)
    s = np.asarray(start, float) if start is not None else (s if s is not None else
                                                             world.default_endpoints()[0])
    g = np.asarray(goal, float) if goal is not None else g
    ends = check_flown_ends(world.checker, s, g, land_on)  # take-off and descent, before work
    roadmap = Roadmap.build(world.space, world.planner, 5000, connection_distance=100.0, seed=0)
    path = query(roadmap, world.planner, s, g, smooth=True)
    return delivery_mission(world, path.waypoints, hold_s=hold, land_z=ends.land_z)
