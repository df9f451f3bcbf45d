"""``cargo-prm sitl``: run the simulated autopilot on a loopback MAVLink link."""

from __future__ import annotations

import argparse
from pathlib import Path

from cargo_prm.cli_args import positive_float, vector
from cargo_prm.errors import InputError

DEFAULT_LISTEN = "tcpin:127.0.0.1:5760"  # as ArduPilot SITL; or udpout:127.0.0.1:14550


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", type=Path, help="scene mesh for collision detection "
                        "(default: the shipped downtown)")
    parser.add_argument("--home", type=vector(3, "LAT,LON,ALT"),
                        help="home latitude, longitude (deg), altitude (m AMSL); default: the "
                        "ground below the scene's default start (a free spot), else its origin")
    parser.add_argument("--listen", default=DEFAULT_LISTEN,
                        help=f"MAVLink URL to serve (default {DEFAULT_LISTEN}; e.g. "
                        "udpout:127.0.0.1:14550)")
    parser.add_argument("--speedup", type=positive_float, default=1.0,
                        help="simulated seconds per wall-clock second (default 1)")
    parser.add_argument("--controller", choices=("pd", "rl"), default="pd",
                        help="AUTO-mode guidance of waypoint legs: pd (the autopilot's "
                        "position loop, default) or rl (the swing-free agent behind its shield, "
                        "pass-through at waypoints, at rest at the delivery point; take-off "
                        "and landing stay pd)")
    parser.add_argument("--alt-band", type=vector(2, "MIN,MAX"), default=None,
                        help="with --controller rl: the altitude band (m above the scene's "
                        "ground) whose ceiling and floor the agent is shown (default 10,120, "
                        "the planning default; give the band the mission was planned in)")
    parser.add_argument("--duration", type=positive_float,
                        help="stop after this many wall-clock seconds (default: run until "
                        "Ctrl-C)")
    parser.add_argument("--failsafe", choices=("rtl", "hold"), default="rtl",
                        help="what the vehicle does when the ground station falls silent: "
                        "return to launch or hold position (default rtl)")
    parser.add_argument("--gcs-timeout", type=positive_float, default=5.0,
                        help="wall-clock seconds without a ground-station heartbeat before the "
                        "failsafe (default 5)")
    parser.add_argument("--default-streams", action="store_true",
                        help="stream telemetry without being asked (ArduCopter streams nothing "
                        "until a ground station asks; default off, as ArduCopter)")
    parser.add_argument("--signing-key", type=Path,
                        help="MAVLink 2 signing key file (64 hex digits): sign what the vehicle "
                        "sends and ignore unsigned, wrongly signed and replayed messages")
    parser.add_argument("--quiet", action="store_true",
                        help="do not print the vehicle's events (mode changes, arming, "
                        "failsafe, crash, landing)")
    parser.set_defaults(handler=run_sitl)


def default_home(world) -> tuple[float, float, float]:
    """The ground below the scene's default start (a free spot of the shipped scenes), else the
    scene's origin: latitude, longitude (deg), altitude (m AMSL)."""
    from cargo_prm.missions.geo import enu_to_geodetic

    try:
        start, _ = world.default_endpoints()
    except InputError:
        return tuple(float(v) for v in world.scene.origin)
    lat, lon, alt = enu_to_geodetic(start[0], start[1], world.scene.ground_z,
                                    *world.scene.origin)
    return float(lat), float(lon), float(alt)


HOME_ABOVE_SURFACE_M = 2.0  # a home higher than this above the ground or roof below is refused


def check_home(world, home) -> None:
    """Refuse a home where the vehicle, standing at the given altitude with its load resting
    below it, would be inside or touch a building; a home on a free roof is allowed. Also
    refused: a home below the ground, or more than ``HOME_ABOVE_SURFACE_M`` metres above the
    ground or roof below it (the vehicle starts standing at home's altitude)."""
    import numpy as np

    from cargo_prm.missions.geo import geodetic_to_enu
    from urban.flight_checks import rest_height

    e, n, u = np.asarray(geodetic_to_enu(home[0], home[1], home[2], *world.scene.origin),
                         float).reshape(-1)[:3]
    ground = world.scene.ground_z
    given = f"--home {home[0]:.6f},{home[1]:.6f},{home[2]:g}"
    free = default_home(world)
    hint = f"choose a free spot, e.g. --home {free[0]:.6f},{free[1]:.6f},{free[2]:.2f}"
    if u < ground - 0.5:
        raise InputError(f"{given} is {ground - u:.1f} m below the scene's ground "
                         f"({world.scene.origin[2] + ground:.2f} m AMSL); {hint}")
    at = np.array([[e, n, max(u, ground) + rest_height(world.checker)]])  # its centre at rest
    if world.checker.hits_scene(at)[0]:
        raise InputError(f"{given} lies inside a building of the scene ({e:.0f} m east, "
                         f"{n:.0f} m north of its origin, {u - ground:.1f} m above its ground) "
                         f"or touches one; {hint}")
    roof = world.checker.roof_below(at)[0]
    surface = float(roof) if np.isfinite(roof) else ground
    if u - surface > HOME_ABOVE_SURFACE_M:
        what = "roof" if np.isfinite(roof) else "ground"
        raise InputError(f"{given} is {u - surface:.1f} m above the {what} below it; the "
                         f"vehicle starts standing at home: give the {what}'s altitude, "
                         f"{world.scene.origin[2] + surface:.2f} m AMSL")


def make_autopilot(listen: str, scene: Path | None, home, speedup: float, controller: str,
                   failsafe: str = "rtl", gcs_timeout: float = 5.0, *,
                   default_streams: bool = False, echo: bool = False,
                   signing_key: bytes | None = None, alt_band=None):
    import sitl  # noqa: F401
    from cargo_prm.link import NET_PREFIXES, parse_url
    from sitl.autopilot import Autopilot, SitlConfig
    from sitl.vehicle import Vehicle
    from urban.collision import AltitudeBand
    from urban.world import UrbanWorld

    parse_url(listen)
    host = listen.split(":", 1)[1].rpartition(":")[0] if listen.startswith(NET_PREFIXES) else ""
    if host not in ("127.0.0.1", "localhost", "0.0.0.0", "::1") and not host.startswith("127."):
        raise InputError(f"--listen {listen}: only loopback addresses are served (127.0.0.1)")
    world = UrbanWorld.load(scene, None if alt_band is None else AltitudeBand(*alt_band))
    home = default_home(world) if home is None else tuple(float(v) for v in home)
    if not (-90 <= home[0] <= 90 and -180 <= home[1] <= 180):
        raise InputError(f"--home {home} is not a valid latitude, longitude, altitude")
    check_home(world, home)
    vehicle = Vehicle()
    if controller == "rl":
        vehicle.rl = rl_guidance(world, home, vehicle)
    config = SitlConfig(home=home, speedup=speedup, failsafe=failsafe,
                        gcs_timeout_s=gcs_timeout, default_streams=default_streams, echo=echo,
                        signing_key=signing_key)
    try:
        return Autopilot(listen, config, vehicle, checker=world.checker)
    except (OSError, ValueError, OverflowError) as exc:  # pymavlink's parsing as a backstop
        raise InputError(f"cannot serve {listen}: {getattr(exc, 'strerror', None) or exc}") \
            from None


def rl_guidance(world, home, vehicle):
    """The swing-free agent (the policy behind its shield, as PRM-RL flies it) as the
    vehicle's AUTO-leg guidance, shown the altitude band of ``world`` in the frame of a vehicle
    whose home is ``home`` (lat, lon deg, alt m AMSL)."""
    from sitl.rl_guidance import RLGuidance, RLGuidanceConfig
    from urban.prm_rl import load_agent

    agent = load_agent()
    task = agent.task  # the shield's task: the agent's control period and action scale
    ground = world.scene.ground_z - world.scene.geo_frame().from_geodetic(*home)[0][2]
    band = world.checker.band
    cable = vehicle.params.cable_length
    return RLGuidance(agent, RLGuidanceConfig(control_dt=task.control_dt,
                                              action_scale=task.action_scale,
                                              rest_radius=task.goal_radius,
                                              rest_speed=task.success_speed,
                                              rest_swing=task.success_swing, dwell=task.dwell),
                      ceiling=ground + band.max_height,
                      floor=ground + band.min_height - cable, cable_length=cable)


def run_sitl(args: argparse.Namespace) -> int:
    from cargo_prm.link import read_signing_key

    key = read_signing_key(args.signing_key) if args.signing_key is not None else None
    if args.alt_band is not None and args.controller != "rl":
        raise InputError("--alt-band is the rl guidance's band; give it with --controller rl")
    if args.controller == "rl":
        from cargo_prm.torch_policy import single_thread_torch

        single_thread_torch()  # the agent's batch-of-one forward passes (README, torch threads)
    ap = make_autopilot(args.listen, args.scene, args.home, args.speedup, args.controller,
                        args.failsafe, args.gcs_timeout, default_streams=args.default_streams,
                        echo=not args.quiet, signing_key=key, alt_band=args.alt_band)
    h = ap.config.home
    print(f"sitl      serving MAVLink 2 on {args.listen}, home {h[0]:.6f}, {h[1]:.6f}, "
          f"{h[2]:.2f} m AMSL, speed-up {args.speedup:g}x, controller {args.controller}"
          f"{', signed' if key else ''}", flush=True)
    ap.run(args.duration)
    counts = ap.signing_counts()
    if any(counts.values()):
        print(f"sitl      ignored {counts['unsigned']} unsigned, {counts['bad_signature']} "
              f"wrongly signed and {counts['replayed']} replayed messages", flush=True)
    return 0
