"""The simulated vehicle: the quadrotor-with-load dynamics at a fixed physics rate, a flight
mode state machine in ArduPilot Copter terms, and guidance between mission items.

Frame: ENU metres relative to home (x east, y north, z up). Modes (ArduPilot Copter custom
mode numbers): STABILIZE 0, AUTO 3, GUIDED 4, LOITER 5, RTL 6, LAND 9.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from urban.dynamics import CABLE, OMEGA, POS, VEL, QuadLoadParams, hover_state, swing_angle
from urban.dynamics_jit import step_one

MODES = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9}
MODE_NAMES = {v: k for k, v in MODES.items()}


@dataclass
class GuidanceGains:
    """Waypoint guidance: velocity towards the target, capped; acceleration with swing damping."""

    kp: float = 0.4  # 1/s, position error -> desired velocity
    v_max: float = 4.0  # m/s horizontal
    v_up: float = 2.5  # m/s vertical
    kv: float = 1.0  # 1/s, velocity error -> acceleration
    a_max: float = 1.0  # m/s^2 horizontal
    k_swing: float = 0.0  # pivot moves towards the load's horizontal offset
    k_rate: float = 1.0  # ... and with its swing rate (damping)
    jerk_max: float = 0.7  # m/s^3: smooth acceleration changes do not excite the swing


@dataclass
class Vehicle:
    """Physics + modes. ``step(dt)`` advances the simulation by ``dt`` seconds of sim time."""

    params: QuadLoadParams = field(default_factory=QuadLoadParams)
    physics_dt: float = 1.0 / 400.0
    gains: GuidanceGains = field(default_factory=GuidanceGains)
    swing_bound: float = np.deg2rad(10.0)
    guidance_dt: float = 1.0 / 50.0  # s, the position loop's period (physics runs faster)
    rl: object = None  # optional learned AUTO-leg guidance (sitl.rl_guidance.RLGuidance)

    def __post_init__(self) -> None:
        self.state = hover_state(1)
        self.state[0, 2] = 0.0
        self.armed = False
        self.mode = MODES["STABILIZE"]
        self.landed = True
        self.crashed = False
        self.floor = 0.0  # touchdown height, m up in the home frame (sitl.touchdown)
        self._target: np.ndarray | None = None
        self.leg_start: np.ndarray | None = None  # AUTO legs: tracks leg_start -> target
        self.leg_at_rest = False  # the leg's end is an at-rest arrival (rl guidance)
        self._period = self.guidance_dt  # s, how long the last command is held
        self.time = 0.0
        self.max_swing = 0.0
        self.swing_violations = 0
        self._over_bound = False
        self._a_prev = np.zeros(3)
        self._a_hold = np.zeros(3)
        self._until_guidance = 0.0
        from urban.dynamics_jit import pack, warm_up

        self._packed = pack(self.params)
        warm_up()  # compile before the link is up, not mid-flight

    # ----------------------------------------------------------------- targets
    @property
    def target(self) -> np.ndarray | None:
        """Where guidance flies to (home-frame ENU metres), or None to hold nothing."""
        return self._target

    @target.setter
    def target(self, value: np.ndarray | None) -> None:
        # a target set directly (take-off, land, RTL, GUIDED) is flown to as a point
        self._target = value
        self.leg_start = None
        self.leg_at_rest = False

    def fly_leg(self, target: np.ndarray, at_rest: bool = False) -> None:
        """Fly the straight line from here to ``target`` (an AUTO waypoint leg), as ArduCopter's
        waypoint navigation tracks the segment between waypoints rather than heading for the
        point: the roadmap checked that segment, not the curve a point-seeking law would fly.
        ``at_rest``: the leg ends in an arrival at rest (told to the ``rl`` guidance; the PD
        guidance flies every leg the same way)."""
        self.target = np.asarray(target, dtype=float)
        self.leg_start = self.position.copy()
        self.leg_at_rest = bool(at_rest)

    # ----------------------------------------------------------------- state
    @property
    def position(self) -> np.ndarray:
        return self.state[0, POS].copy()

    @property
    def velocity(self) -> np.ndarray:
        return self.state[0, VEL].copy()

    @property
    def swing(self) -> float:
        return float(swing_angle(self.state)[0])

    def on_ground(self) -> bool:
        return self.position[2] <= self.floor + 0.05

    # ----------------------------------------------------------------- control
    def _command(self) -> np.ndarray:
        """The acceleration command (m/s^2, ENU) held for the next ``self._period`` seconds:
        the ``rl`` guidance's on AUTO legs where it is set, else the PD position loop's."""
        g = self.gains
        self._period = self.guidance_dt
        if self.target is None or not self.armed or self.landed:
            self._a_prev = np.zeros(3)
            return self._a_prev
        if self.rl is not None and self.leg_start is not None:
            a = self.rl.command(self.state[0], self.leg_start, self.target, self.leg_at_rest)
            self._period = self.rl.config.control_dt
            self._a_prev = a.copy()  # the PD loop, taking over after the leg, starts from it
            return a
        x, v = self.position, self.velocity
        e = self.target - x
        if self.leg_start is not None:  # chase a carrot on the leg, one lookahead ahead
            e = self._carrot(x) - x
        v_des = g.kp * e
        h = np.linalg.norm(v_des[:2])
        if h > g.v_max:
            v_des[:2] *= g.v_max / h
        v_des[2] = np.clip(v_des[2], -g.v_up, g.v_up)
        a = g.kv * (v_des - v)
        q = self.state[0, CABLE]
        rate = np.cross(self.state[0, OMEGA], q)
        a[:2] += self.params.g * g.k_swing * q[:2] + g.k_rate * rate[:2]
        ah = np.linalg.norm(a[:2])
        if ah > g.a_max:
            a[:2] *= g.a_max / ah
        a[2] = np.clip(a[2], -2.0, 2.0)
        step_max = g.jerk_max * self.guidance_dt  # horizontal jerk limit
        a[:2] = self._a_prev[:2] + np.clip(a[:2] - self._a_prev[:2], -step_max, step_max)
        self._a_prev = a
        return a

    def _carrot(self, x: np.ndarray) -> np.ndarray:
        """The point of the leg ``leg_start -> target`` one lookahead (v_max / kp, the distance
        at which the position loop asks for full speed) beyond the vehicle's projection on it."""
        a, b = self.leg_start, self.target
        d = b - a
        length = float(np.linalg.norm(d))
        if length < 1e-6:
            return b
        u = d / length
        s = min(max(float(np.dot(x - a, u)), 0.0), length)
        return a + min(s + self.gains.v_max / self.gains.kp, length) * u

    def step(self, dt: float) -> list[str]:
        """Advance ``dt`` seconds; returns events ("crash", "swing", "landed") for the link."""
        events: list[str] = []
        n = max(1, int(round(dt / self.physics_dt)))
        for _ in range(n):
            if self.crashed or (self.landed and not self.armed):
                self.time += self.physics_dt
                continue
            if self.landed:
                if self.target is None or self.target[2] <= self.floor + 0.05:
                    self.time += self.physics_dt
                    continue
                self.landed = False  # take-off
                self._until_guidance = 0.0
            if self._until_guidance <= 1e-12:
                self._a_hold = self._command()
                self._until_guidance += self._period
            self._until_guidance -= self.physics_dt
            new, tension = step_one(self.state[0], self._a_hold, self._packed, self.physics_dt)
            self.state[0] = new
            self.time += self.physics_dt
            if self.state[0, 2] <= self.floor and self.state[0, 5] <= 0.0:
                speed = np.linalg.norm(self.velocity)
                self.state[0, 2] = self.floor
                self.state[0, VEL] = 0.0
                self.landed = True
                if speed > 3.0:
                    self.crashed = True
                    events.append("crash")
                else:
                    events.append("landed")
            s = self.swing
            self.max_swing = max(self.max_swing, s)
            if s > self.swing_bound and not self._over_bound:
                self.swing_violations += 1
                events.append("swing")
            self._over_bound = s > self.swing_bound
            if tension <= 0:
                events.append("slack")
        return events
