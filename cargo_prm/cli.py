"""The ``cargo-prm`` command line: a thin front that loads robot subcommands lazily.

Each top-level command lives in its own module with a ``register(parser)`` function; only the
module of the command being run is imported. User errors (:class:`CargoPrmError`) print one
line and exit with their code (2 bad input, 1 no path); they never show a traceback.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import signal
import sys
import threading

from cargo_prm.cli_args import OneLineParser
from cargo_prm.errors import CargoPrmError

COMMANDS = {
    "indoor": ("indoor.cli", "plan on 2-D occupancy maps (PRM-SL)"),
    "roadmap": ("indoor.roadmap_cli", "build and inspect roadmap files"),
    "urban": ("urban.cli", "plan through city meshes and write waypoint missions"),
    "scene": ("urban.scene_cli", "make city scenes (from OpenStreetMap extracts)"),
    "mission": ("cargo_prm.mission_cli", "convert and inspect waypoint mission files"),
    "sitl": ("sitl.cli", "run the simulated MAVLink autopilot"),
    "fly": ("urban.fly_cli", "upload a mission to a MAVLink vehicle and fly it"),
    "demo": ("sitl.demo_cli", "plan downtown, fly it on the simulated autopilot"),
}


def build_parser(argv: list[str]) -> OneLineParser:
    parser = OneLineParser(
        prog="cargo-prm",
        description="PRM-RL style roadmap planning for drone cargo delivery and indoor robots.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    sub.required = True
    chosen = argv[0] if argv else None
    for name, (module_name, help_text) in COMMANDS.items():
        command_parser = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            importlib.import_module(module_name).register(command_parser)
    return parser


class Terminated(BaseException):
    """SIGTERM arrived: unwinds like Ctrl-C, so temporary and staged files are removed."""


def _raise_terminated(signum, frame) -> None:
    raise Terminated()


@contextlib.contextmanager
def sigterm_unwinds():
    """While inside, SIGTERM raises :class:`Terminated` in the main thread (instead of killing
    the process outright), so ``finally`` blocks and atomic writes clean up; the previous
    handler is restored afterwards. Does nothing outside the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.parse_args([*argv, "--help"])
        return 2
    try:
        with sigterm_unwinds():
            return int(handler(args) or 0)
    except CargoPrmError as exc:
        print(f"cargo-prm: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("cargo-prm: interrupted", file=sys.stderr)
        return 130
    except Terminated:
        print("cargo-prm: terminated (SIGTERM); no output was left half-written",
              file=sys.stderr)
        return 143
    except Exception as exc:  # a bug, not bad input: one line unless debugging
        if os.environ.get("CARGO_PRM_DEBUG"):
            raise
        print(f"cargo-prm: internal error: {type(exc).__name__}: {exc} "
              "(set CARGO_PRM_DEBUG=1 for the traceback)", file=sys.stderr)
        return 3


if __name__ == "__main__":
    raise SystemExit(main())
