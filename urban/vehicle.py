"""The collision volume of a quadrotor carrying a cable-suspended load.

At a configuration ``p`` (quadrotor position, ENU metres) with the load hanging straight below,
the vehicle occupies: a sphere of ``quad_radius`` around ``p``, a capsule of ``cable_radius``
along the cable from ``p`` to ``p - cable_length * z``, and a sphere of ``load_radius`` at the
load. Each radius is enlarged by ``safety_margin``.
"""

from __future__ import annotations

from dataclasses import dataclass

from cargo_prm.errors import InputError


@dataclass(frozen=True)
class VehicleVolume:
    """Sizes in metres (defaults: a 1.2 kg quadrotor, 0.8 m cable, 0.3 kg parcel)."""

    quad_radius: float = 0.40
    cable_length: float = 0.80
    cable_radius: float = 0.01
    load_radius: float = 0.15
    safety_margin: float = 0.50

    def __post_init__(self) -> None:
        for name in ("quad_radius", "cable_length", "cable_radius", "load_radius"):
            if not getattr(self, name) > 0:
                raise InputError(f"vehicle {name} must be positive")
        if self.safety_margin < 0:
            raise InputError("vehicle safety_margin must not be negative")

    @property
    def r_quad(self) -> float:
        return self.quad_radius + self.safety_margin

    @property
    def r_cable(self) -> float:
        return self.cable_radius + self.safety_margin

    @property
    def r_load(self) -> float:
        return self.load_radius + self.safety_margin

    @property
    def bounding_radius(self) -> float:
        """Radius of a ball around the cable's midpoint that holds the whole vehicle."""
        return self.cable_length / 2 + max(self.r_quad, self.r_cable, self.r_load)

    @property
    def below(self) -> float:
        """How far the vehicle reaches below the quadrotor's centre (metres)."""
        return self.cable_length + self.r_load
