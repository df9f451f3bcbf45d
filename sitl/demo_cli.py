"""``cargo-prm demo``: plan on the downtown scene, write the mission files, start the simulated
autopilot on a loopback port, fly the mission sped up, print a summary and write the plots."""

from __future__ import annotations

import argparse
import math
import socket
import threading
import time
from pathlib import Path

from cargo_prm.cli_args import add_quiet_argument, positive_float, progress_of


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("out"),
                        help="output folder (default out; created if missing)")
    parser.add_argument("--speedup", type=positive_float, default=40.0,
                        help="simulated seconds per wall-clock second (default 40)")
    parser.add_argument("--controller", choices=("pd", "rl"), default="pd",
                        help="the simulated autopilot's AUTO guidance, as cargo-prm sitl "
                        "--controller (default pd)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_quiet_argument(parser)
    parser.set_defaults(handler=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    import json

    from cargo_prm.errors import InputError
    from cargo_prm.flight import fly_mission, format_summary
    from cargo_prm.missions import write_mission
    from cargo_prm.outputs import check_writable
    from sitl.cli import make_autopilot
    from urban.fly_cli import plan_mission
    from urban.plot import scene_buildings

    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"--out {args.out} is a file; give a folder")
    args.out.mkdir(parents=True, exist_ok=True)
    check_writable(args.out / "telemetry.csv", "--out")
    t0 = time.monotonic()
    mission = plan_mission(None, None, None, hold=5.0)
    for suffix in (".plan", ".waypoints", ".kml", ".geojson"):
        write_mission(args.out / f"mission{suffix}", mission)
    print(f"planned   {len(mission.items)} items in {time.monotonic() - t0:.1f} s; wrote "
          f"{args.out}/mission.plan/.waypoints/.kml/.geojson", flush=True)
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    home = (mission.home.lat, mission.home.lon, mission.home.alt_amsl)
    if args.controller == "rl":
        from cargo_prm.torch_policy import single_thread_torch

        single_thread_torch()
    ap = make_autopilot(f"tcpin:127.0.0.1:{port}", None, home, args.speedup, args.controller)
    stop = threading.Event()
    thread = threading.Thread(target=ap.run, kwargs={"tick": 0.001, "stop": stop}, daemon=True)
    thread.start()
    try:
        summary = fly_mission(f"tcp:127.0.0.1:{port}", mission, args.out / "telemetry.csv",
                              args.out / "flight.png", buildings=scene_buildings(None, home),
                              progress=progress_of(args))
    finally:
        stop.set()
        thread.join(timeout=5)
        ap.conn.close()
    summary["swing_violations"] = ap.vehicle.swing_violations
    summary["controller"] = args.controller
    summary["max_swing_physics_deg"] = math.degrees(ap.vehicle.max_swing)
    print(json.dumps(summary, indent=2) if args.json else format_summary(summary))
    if not args.json:
        print(f"guidance  {args.controller}; largest swing in the vehicle's 400 Hz physics "
              f"{summary['max_swing_physics_deg']:.2f} deg")
    print(f"wrote     {args.out}/telemetry.csv, {args.out}/flight.png "
          f"(total {time.monotonic() - t0:.0f} s)")
    return 0
