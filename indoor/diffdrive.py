"""The differential-drive (unicycle) robot: limits, batched kinematics and its LIDAR.

Frame: the map frame (x right, y up, metres); heading ``theta`` in radians, counter-clockwise
from +x. A pose is ``(x, y, theta)``. Commands are the linear speed ``v`` (m/s, forward only, as
the DDPG+PRM paper's robot) and the angular speed ``omega`` (rad/s, positive = left turn).

Kinematics: ``x' = v cos theta, y' = v sin theta, theta' = omega``, integrated exactly over a
control step with the commands held (the robot drives an arc of radius v / omega).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cargo_prm.errors import InputError


@dataclass(frozen=True)
class DiffDriveParams:
    """Robot limits and actuation noise.

    Attributes:
        v_max: top linear speed, m/s (commands span 0 .. v_max; the seed's 0.3 m/s).
        omega_max: top angular speed, rad/s (commands span -omega_max .. omega_max; 0.5).
        dt: control step, s (the seed uses 0.05-0.1 s).
        radius: robot disc radius, m (the map is inflated by the same radius for planning).
        v_noise: relative standard deviation of the linear speed actually driven.
        omega_noise: standard deviation of the angular speed actually driven, rad/s.
    """

    v_max: float = 0.3
    omega_max: float = 0.5
    dt: float = 0.1
    radius: float = 0.2
    v_noise: float = 0.05
    omega_noise: float = 0.03

    def __post_init__(self) -> None:
        for name in ("v_max", "omega_max", "dt", "radius"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"robot {name} must be a positive number, got {value}")
        for name in ("v_noise", "omega_noise"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"robot {name} must be a non-negative number, got {value}")


@dataclass(frozen=True)
class LidarConfig:
    """A planar range finder mounted at the robot's centre.

    Attributes:
        angles: beam directions relative to the heading, radians.
        max_range: metres; beams that hit nothing read this.
        noise: standard deviation of the range noise, metres (readings clipped to 0..max).
    """

    angles: tuple[float, ...] = tuple(np.linspace(-3 * np.pi / 8, 3 * np.pi / 8, 7).tolist())
    max_range: float = 9.0
    noise: float = 0.02

    @property
    def n_beams(self) -> int:
        return len(self.angles)

    @classmethod
    def preset(cls, name: str) -> LidarConfig:
        """``seed7``: the DDPG+PRM paper's 7 beams, -3pi/8..3pi/8, 9 m. ``prm_rl64``: PRM-RL's
        64 beams over 220 degrees (range 9 m here too)."""
        if name == "seed7":
            return cls()
        if name == "prm_rl64":
            half = math.radians(110.0)
            return cls(angles=tuple(np.linspace(-half, half, 64).tolist()))
        raise InputError(f"unknown LIDAR preset {name!r}; choose seed7 or prm_rl64")


def command_from_action(action: np.ndarray, params: DiffDriveParams) -> tuple[np.ndarray,
                                                                              np.ndarray]:
    """(B, 2) normalised actions in [-1, 1] -> ``v`` (B,) in 0..v_max m/s and ``omega`` (B,)
    in -omega_max..omega_max rad/s."""
    a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
    return 0.5 * (a[:, 0] + 1.0) * params.v_max, a[:, 1] * params.omega_max


def unicycle_step(pose: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Exact unicycle motion over ``dt`` seconds with (v, omega) held: (B, 3) -> (B, 3).

    Heading is wrapped to [-pi, pi)."""
    x, y, th = pose[:, 0], pose[:, 1], pose[:, 2]
    dth = omega * dt
    small = np.abs(dth) < 1e-9
    safe = np.where(small, 1.0, omega)
    # arc: x += v/w (sin(th + w dt) - sin th); the straight limit where w -> 0
    sx = np.where(small, v * dt * np.cos(th + 0.5 * dth),
                  v / safe * (np.sin(th + dth) - np.sin(th)))
    sy = np.where(small, v * dt * np.sin(th + 0.5 * dth),
                  -v / safe * (np.cos(th + dth) - np.cos(th)))
    new_th = np.mod(th + dth + np.pi, 2 * np.pi) - np.pi
    return np.stack([x + sx, y + sy, new_th], axis=1)


def arc_sagitta(v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Largest distance (m) between the arc driven in one step and its chord: R (1 - cos(dth/2))
    with R = v / |omega| (0 for straight motion). Grows the swept disc so the chord's capsule
    covers the arc."""
    dth = np.abs(omega) * dt
    radius = np.where(dth > 1e-12, np.abs(v) / np.maximum(np.abs(omega), 1e-300), 0.0)
    return radius * (1.0 - np.cos(0.5 * dth))
