"""The swing-free agent as the simulated autopilot's AUTO-mode guidance (``cargo-prm sitl
--controller rl``), flying whole waypoint legs as the core executive
(:class:`cargo_prm.executive.Executive`) walks the agent along a route.

Frame: the vehicle's, ENU metres relative to home (z up). Per AUTO waypoint leg
``leg_start -> target`` (the leg starts where the previous item was switched):

* **the goal shown**: on a leg of at most ``exact_leg`` metres (60, :data:`urban.prm_rl.MAX_EDGE`,
  the longest edge the PRM-RL rollouts validate the agent on, so every leg of a PRM-RL route)
  the waypoint itself, so that the leg is flown exactly as the executive and the PRM-RL edge
  rollouts fly it; on a longer (PRM-SL) leg the point of the leg
  ``lookahead`` metres (6) beyond the vehicle's projection on it, the waypoint once it is
  nearer, so that the straight segment the roadmap checked is tracked (as ArduCopter's
  waypoint navigation tracks it) instead of cut across;
* **pass-through or at rest**: the observation's arrival entry tells the agent's wrapper
  (:mod:`urban.chained`) which one the item is (:func:`ends_at_rest`): intermediate
  waypoints are pass-through (the autopilot switches inside the item's acceptance radius,
  whatever the state, as ArduPilot's WPNAV does); the delivery point (an item with a hold
  time, the last waypoint before a LAND, an RTL or the mission's end) is an at-rest arrival
  (:meth:`RLGuidanceConfig.at_rest`: 0.5 m, 0.3 m/s, 3 degrees held 1 s, the agent's
  evaluation rules), after which the hold time runs;
* **the altitude band**: the observation's ceiling headroom (quadrotor) and floor clearance
  (load) come from the scene's band, so the wrapper's band guard works as in the rollouts;
* **the corridor of a long leg**: on a leg longer than ``exact_leg`` the ceiling shown is at
  most ``corridor`` metres (2) above the leg (its higher end between the vehicle's projection
  and the goal shown), so that the band guard holds the vehicle near the checked segment.
  In a city of extruded buildings a point above a free point is free, so only the ceiling is
  drawn in; the floor stays the band's. Why (measured on a 1.4 km level downtown leg, no wind):
  chasing a goal 15 m ahead at cruise speed the agent settles 19 m above the leg (where it hit
  a tower), 10 m ahead 13 m above; it was trained on hops of 2-15 m, which end before such a
  climb builds up. With the ceiling 2 m above the leg and the goal 15 m ahead it drifts up to
  5 m sideways at 2.2 m/s; with the goal 6 m ahead it stays within 0.15 m sideways and 1.9 m
  above at 3.4 m/s (these settings were chosen on that leg, of the seed-0 missions of
  ``tools/make_sitl_missions.py``; the README's figures are on other missions);
* **the control period**: the agent is asked every ``control_dt`` (0.05 s, its training
  period) and its command held in between (the physics runs at 400 Hz).

Take-off, landing, RTL and GUIDED targets are not legs: the autopilot's own PD position loop
flies them (:class:`sitl.vehicle.Vehicle`). The agent is the one PRM-RL uses
(:func:`urban.prm_rl.load_agent`): the policy behind its swing shield.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from urban.prm_rl import MAX_EDGE
from urban.swingfree import LIMIT_SCALE, build_observation


@dataclass(frozen=True)
class RLGuidanceConfig:
    """Settings (metres, seconds, radians; ``action_scale`` m/s^2 per unit action)."""

    exact_leg: float = MAX_EDGE  # m, legs up to this long are shown their waypoint itself
    lookahead: float = 6.0  # m, how far ahead on a longer leg the goal shown lies
    control_dt: float = 0.05  # s, the agent's control period
    action_scale: float = 2.0
    rest_radius: float = 0.5  # at-rest arrival: within this of the item ...
    rest_speed: float = 0.3  # ... slower than this (m/s) ...
    rest_swing: float = float(np.deg2rad(3.0))  # ... the load swinging less than this ...
    dwell: float = 1.0  # ... for this long (s)
    corridor: float | None = 2.0  # m, ceiling above a long leg (None: the band's only)

    def at_rest(self, offset: np.ndarray, speed: float, swing: float) -> bool:
        """Inside the at-rest box: ``offset`` (3,) from the item (m), ``speed`` (m/s),
        ``swing`` (rad)."""
        return bool(np.linalg.norm(offset) < self.rest_radius and speed < self.rest_speed
                    and swing < self.rest_swing)


@dataclass
class RLGuidance:
    """The agent (``act(obs (B, k)) -> actions (B, 3)`` in [-1, 1], with ``reset()``) flying
    legs. ``ceiling`` (quadrotor) and ``floor`` (load) are heights in the vehicle's frame
    (m; +inf / -inf: none); ``cable_length`` (m) places the load."""

    agent: object
    config: RLGuidanceConfig = field(default_factory=RLGuidanceConfig)
    ceiling: float = np.inf
    floor: float = -np.inf
    cable_length: float = 1.0

    def reset(self) -> None:
        """A new flight: the agent's per-flight state (its wrapper's integral) is forgotten."""
        if hasattr(self.agent, "reset"):
            self.agent.reset()

    def shown_goal(self, position: np.ndarray, leg_start: np.ndarray,
                   target: np.ndarray) -> np.ndarray:
        """(3,) the goal shown to the agent on the leg ``leg_start -> target`` from
        ``position`` (module docstring)."""
        d = target - leg_start
        length = float(np.linalg.norm(d))
        if length <= self.config.exact_leg:
            return target.copy()
        u = d / length
        s = min(max(float(np.dot(position - leg_start, u)), 0.0), length)
        if length - s <= self.config.lookahead:
            return target.copy()
        return leg_start + (s + self.config.lookahead) * u

    def ceiling_on(self, position: np.ndarray, leg_start: np.ndarray, target: np.ndarray,
                   goal: np.ndarray) -> float:
        """The quadrotor's ceiling (m, vehicle frame) shown on the leg ``leg_start -> target``
        at ``position`` with ``goal`` shown: the band's, lowered to ``corridor`` above a leg
        longer than ``exact_leg`` (module docstring)."""
        c = self.config
        if c.corridor is None or np.linalg.norm(target - leg_start) <= c.exact_leg:
            return self.ceiling
        d = target - leg_start
        u = d / np.linalg.norm(d)
        s = min(max(float(np.dot(position - leg_start, u)), 0.0), float(np.linalg.norm(d)))
        here = leg_start[2] + s * u[2]
        return min(self.ceiling, max(here, float(goal[2])) + c.corridor)

    def observation(self, state: np.ndarray, goal: np.ndarray, at_rest: bool,
                    ceiling: float | None = None) -> np.ndarray:
        """(1, 18) the agent's observation of the (15,) dynamics state with ``goal`` (3,)
        shown: :func:`urban.swingfree.build_observation` plus the arrival kind (1:
        pass-through), the ceiling headroom (``ceiling``, default the band's) and the load's
        floor clearance (/10 m, capped)."""
        obs = build_observation(state[None], goal[None])[0]
        load_z = state[2] + self.cable_length * state[8]
        top = self.ceiling if ceiling is None else ceiling
        head = np.clip(top - state[2], 0.0, LIMIT_SCALE) / LIMIT_SCALE
        clear = np.clip(load_z - self.floor, 0.0, LIMIT_SCALE) / LIMIT_SCALE
        extras = [0.0 if at_rest else 1.0, float(head), float(clear)]
        return np.concatenate([obs, extras]).astype(np.float32)[None]

    def command(self, state: np.ndarray, leg_start: np.ndarray, target: np.ndarray,
                at_rest: bool) -> np.ndarray:
        """(3,) acceleration command (m/s^2, ENU) for the (15,) state on the leg."""
        goal = self.shown_goal(state[0:3], leg_start, target)
        obs = self.observation(state, goal, at_rest,
                               self.ceiling_on(state[0:3], leg_start, target, goal))
        action = np.asarray(self.agent.act(obs), dtype=float).reshape(-1)[:3]
        return np.clip(action, -1.0, 1.0) * self.config.action_scale


NAV_COMMANDS_BELOW = 100  # MAV_CMD_NAV_* numbers lie under this; DO_ and CONDITION_ above


def next_nav(commands: list[int], i: int) -> int | None:
    """Index of the first navigation item after item ``i`` (DO_ and CONDITION_ commands are
    skipped), or None."""
    for j in range(i + 1, len(commands)):
        if commands[j] < NAV_COMMANDS_BELOW:
            return j
    return None


def ends_at_rest(commands: list[int], holds: list[float], seq: int, same,
                 legs: tuple[int, ...] = (16, 19)) -> bool:
    """Is mission item ``seq`` (a leg) an at-rest arrival (module docstring)? ``commands`` are
    the items' MAV_CMD numbers, ``holds`` their hold times (s; NaN: none), ``same(i, j)`` says
    whether item ``j``'s target lies within item ``i``'s acceptance radius (a waypoint followed
    by a hold over it). Only ``legs`` items (NAV_WAYPOINT 16, NAV_LOITER_TIME 19) are flown by
    the agent; one is at rest when it holds, when the next navigation item (:func:`next_nav`)
    is no leg (LAND, RTL) or there is none, or when that item lies on it and is at rest
    itself. Looks only as far ahead as that chain goes."""
    i = seq
    while True:
        hold = holds[i] if holds[i] == holds[i] else 0.0
        j = next_nav(commands, i)
        if hold > 0 or j is None or commands[j] not in legs:
            return True
        if not same(i, j):
            return False
        i = j
