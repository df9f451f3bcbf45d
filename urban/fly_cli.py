"""``cargo-prm fly``: upload a mission to a MAVLink vehicle (ours, ArduPilot or PX4 SITL, a real
vehicle) and fly it, or plan through a scene first and fly the plan."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cargo_prm.cli_args import add_quiet_argument, positive_float, progress_of, vector

# The same words as the README's "Exit codes" paragraph (tests/test_fly_cli.py checks both).
EXIT_CODES = ("exit codes: 0 the mission was flown to completion; 1 no path, or the vehicle or "
              "link failed: connection refused, no heartbeat, the link fell silent, the vehicle "
              "refused the mission, arming or take-off, or the flight did not complete in "
              "--timeout; 2 bad input (a malformed link URL, a missing or malformed mission or "
              "key file, an output folder that is missing); 130 Ctrl-C; 143 SIGTERM")


def register(parser: argparse.ArgumentParser) -> None:
    parser.epilog = EXIT_CODES
    parser.add_argument("--link", required=True,
                        help="MAVLink URL, e.g. tcp:127.0.0.1:5760 (ArduPilot SITL) or "
                        "udpin:0.0.0.0:14550")
    parser.add_argument("--mission", type=Path, help="mission file (.plan/.waypoints/.kml/"
                        ".geojson)")
    parser.add_argument("--scene", type=Path,
                        help="scene NAME|FILE: plan through it first (with --goal), and draw "
                        "its buildings under the flown track (default: none)")
    parser.add_argument("--goal", type=vector(3, "E,N,U"), help="goal in scene ENU metres")
    parser.add_argument("--start", type=vector(3, "E,N,U"), help="start in scene ENU metres")
    parser.add_argument("--land-on", choices=("ground", "roof"), help="when planning: the final "
                        "descent ends on the ground or the roof below the goal (default ground)")
    parser.add_argument("--log", type=Path, default=Path("telemetry.csv"),
                        help="telemetry CSV, written row by row as it flies (default "
                        "telemetry.csv)")
    parser.add_argument("--plot", type=Path, default=Path("flight.png"),
                        help="picture of the flown path and the swing (.png, default flight.png)")
    parser.add_argument("--timeout", type=positive_float, default=900.0,
                        help="give up if the mission has not finished this many wall-clock "
                        "seconds after its start (default 900)")
    parser.add_argument("--connect-timeout", type=positive_float, default=10.0,
                        help="wall-clock seconds to wait for the connection and the vehicle's "
                        "first heartbeat (default 10)")
    parser.add_argument("--on-interrupt", choices=("leave", "rtl", "land"), default="leave",
                        help="on Ctrl-C: leave the vehicle flying its mission, or command "
                        "RTL or LAND (default leave)")
    parser.add_argument("--signing-key", type=Path,
                        help="MAVLink 2 signing key file (64 hex digits): sign everything sent "
                        "and accept only signed messages")
    parser.add_argument("--send-key", action="store_true",
                        help="with --signing-key: first give the key to the vehicle "
                        "(SETUP_SIGNING), as a ground station does once over a trusted link")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_quiet_argument(parser)
    parser.set_defaults(handler=run_fly)


def run_fly(args: argparse.Namespace) -> int:
    from cargo_prm.errors import InputError
    from cargo_prm.flight import FlightOptions, check_mission, fly_mission, format_summary
    from cargo_prm.link import check_url, read_signing_key
    from cargo_prm.missions import read_mission
    from cargo_prm.outputs import check_writable
    from cargo_prm.plotting import check_png_target

    check_url(args.link)
    if args.log.suffix.lower() != ".csv":
        raise InputError(f"telemetry log {args.log} must end in .csv")
    check_writable(args.log, "--log")
    check_writable(check_png_target(args.plot), "--plot")
    if (args.mission is None) == (args.goal is None):
        raise InputError("give either --mission FILE or --goal E,N,U (with --scene) to plan")
    if args.send_key and args.signing_key is None:
        raise InputError("--send-key needs --signing-key FILE")
    key = read_signing_key(args.signing_key) if args.signing_key is not None else None
    if args.mission is not None:
        if args.land_on:
            raise InputError("--land-on is for planning with --scene; a mission file lands "
                             "where it says")
        mission = read_mission(args.mission)
    else:
        if args.scene is None:
            raise InputError("--goal plans through a scene: give --scene NAME|FILE")
        mission = plan_mission(args.scene, args.start, args.goal,
                               land_on=args.land_on or "ground")
    check_mission(mission)
    options = FlightOptions(timeout=args.timeout, on_interrupt=args.on_interrupt,
                            signing_key=key, setup_signing=args.send_key,
                            connect_timeout=args.connect_timeout, progress=progress_of(args))
    buildings = None
    if args.scene is not None:  # drawn under the flown track in the picture
        from urban.plot import scene_buildings

        home = (mission.home.lat, mission.home.lon, mission.home.alt_amsl)
        buildings = scene_buildings(args.scene, home)
    summary = fly_mission(args.link, mission, args.log, args.plot, options=options,
                          buildings=buildings)
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    print(f"wrote     {args.log}, {args.plot}")
    return 0


def plan_mission(scene, start, goal, hold: float = 0.0, land_on: str = "ground"):
    """Plan through ``scene`` (default downtown) from ``start`` to ``goal`` (scene ENU metres;
    the scene's default endpoints where not given) and return the mission."""
    import numpy as np

    from cargo_prm.query import query
    from cargo_prm.roadmap import Roadmap
    from urban.delivery import delivery_mission
    from urban.flight_checks import check_flown_ends
    from urban.world import UrbanWorld

    world = UrbanWorld.load(scene)
    world.scene.geo_frame()  # a mission needs the scene's origin: refused before any work
    if start is None or goal is None:
        default_start, default_goal = world.default_endpoints()
        start = default_start if start is None else start
        goal = default_goal if goal is None else goal
    s, g = np.asarray(start, float), np.asarray(goal, float)
    ends = check_flown_ends(world.checker, s, g, land_on)  # take-off, descent: before work
    roadmap = Roadmap.build(world.space, world.planner, 5000, connection_distance=100.0, seed=0)
    path = query(roadmap, world.planner, s, g, smooth=True)
    return delivery_mission(world, path.waypoints, hold_s=hold, land_z=ends.land_z)
