"""A simulated MAVLink 2 autopilot flying the quadrotor-with-load model (ArduPilot Copter
conventions on the wire)."""

import os

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink is imported anywhere
