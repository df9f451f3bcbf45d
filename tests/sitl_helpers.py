"""Serving the simulated autopilot from a test thread, on a free loopback port."""

import socket


def free_port(kind=socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def serve(ap, stop) -> None:
    """Run ``ap`` in wall-clock time (times its speed-up) until ``stop`` is set."""
    ap.run(stop=stop)
