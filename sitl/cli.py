"""``cargo-prm sitl``: run the simulated autopilot on a loopback MAVLink link."""

from __future__ import annotations

import argparse
from pathlib import Path

from cargo_prm.cli_args import positive_float, vector
from cargo_prm.errors import InputError

DEFAULT_LISTEN = "tcpin:127.0.0.1:5760"  # as ArduPilot SITL; or udpout:127.0.0.1:14550


def register(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scene", type=Path, help="scene mesh for collision detection "
                        "(default: the shipped downtown; its origin becomes home)")
    parser.add_argument("--home", type=vector(3, "LAT,LON,ALT"),
                        help="home latitude, longitude (deg), altitude (m AMSL); default: the "
                        "scene's origin")
    parser.add_argument("--listen", default=DEFAULT_LISTEN,
                        help=f"MAVLink URL to serve (default {DEFAULT_LISTEN}; e.g. "
                        "udpout:127.0.0.1:14550)")
    parser.add_argument("--speedup", type=positive_float, default=1.0)
    parser.add_argument("--controller", choices=("pd", "rl"), default="pd",
                        help="flight controller between items (default pd guidance)")
    parser.add_argument("--duration", type=positive_float, help="stop after N s (wall clock)")
    parser.add_argument("--failsafe", choices=("rtl", "hold"), default="rtl")
    parser.add_argument("--gcs-timeout", type=positive_float, default=5.0)
    parser.set_defaults(handler=run_sitl)


def make_autopilot(listen: str, scene: Path | None, home, speedup: float, controller: str,
                   failsafe: str = "rtl", gcs_timeout: float = 5.0):
    import sitl  # noqa: F401
    from cargo_prm.link import check_url
    from sitl.autopilot import Autopilot, SitlConfig
    from sitl.vehicle import Vehicle
    from urban.world import UrbanWorld

    check_url(listen)
    host = listen.split(":")[1] if listen.count(":") >= 2 else ""
    if host not in ("127.0.0.1", "localhost", "0.0.0.0", "::1") and not host.startswith("127."):
        raise InputError(f"--listen {listen}: only loopback addresses are served (127.0.0.1)")
    world = UrbanWorld.load(scene)
    home = tuple(world.scene.origin) if home is None else tuple(float(v) for v in home)
    if not (-90 <= home[0] <= 90 and -180 <= home[1] <= 180):
        raise InputError(f"--home {home} is not a valid latitude, longitude, altitude")
    vehicle = Vehicle()
    if controller == "rl":  # the learned policy, behind its swing shield
        from urban.policy import TorchPolicy
        from urban.shield import SwingShield
        from urban.swingfree import TaskConfig

        vehicle.policy = SwingShield(TorchPolicy.load(), vehicle.params,
                                     TaskConfig(action_scale=vehicle.action_scale,
                                                control_dt=vehicle.guidance_dt))
    config = SitlConfig(home=home, speedup=speedup, failsafe=failsafe,
                        gcs_timeout_s=gcs_timeout)
    try:
        return Autopilot(listen, config, vehicle, checker=world.checker)
    except OSError as exc:
        raise InputError(f"cannot serve {listen}: {exc.strerror or exc}") from None


def run_sitl(args: argparse.Namespace) -> int:
    ap = make_autopilot(args.listen, args.scene, args.home, args.speedup, args.controller,
                        args.failsafe, args.gcs_timeout)
    print(f"sitl      serving MAVLink 2 on {args.listen}, home {ap.config.home}, speed-up "
          f"{args.speedup:g}x, controller {args.controller}", flush=True)
    ap.run(args.duration)
    return 0
