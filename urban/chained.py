"""The chained-flight wrapper around the swing-free network: what the network is shown and what
is done with its command, so that a network trained on 2-15 m hops flies the chained-flight
task (:mod:`urban.conditions`).

Observations and actions are :mod:`urban.swingfree`'s (ENU, scaled; goal minus position in the
first three entries, /10 m; velocity next, /5 m/s; with the extended observation, entry 15 is
the arrival kind, 16 the ceiling headroom and 17 the load's floor clearance, /10 m). Per flight
and in this order:

* **integral action** (the network has none, and a steady wind of 2-3 m/s holds it 0.6-1 m off
  an at-rest goal): while an at-rest goal is within ``integral_radius`` and the speed under
  ``integral_speed``, the goal shown to the network is moved by ``b``, and ``b`` grows by
  ``integral_gain`` times the remaining offset per second (|b| at most ``integral_max``).
  ``b`` is forgotten when the goal jumps (a new waypoint: the offset changes by more than
  ``new_goal_jump`` in one step) and on :meth:`ChainedFlight.reset`;
* **carrot**: the goal shown is at most ``carrot`` metres away, along the direction to the
  real goal (a carrot that moves with the vehicle; it comes ``carrot_speed_gain`` metres
  closer per m/s flown towards it, down to ``carrot_min``), so that 15-60 m hops look like the
  hops the network was trained on; a pass-through waypoint is shown ``pass_lead`` times its
  hop's length (the distance when the goal appeared) farther, so that the vehicle crosses it
  in mid-hop, cruising, instead of braking for it (off in the shipped policy: measured worse);
  and it is shown ``pass_short`` metres nearer, but at least ``pass_keep`` times its distance
  away, so that the vehicle enters the waypoint's radius near the end of its braking, with
  the load settled, instead of in mid-braking with the load swung forward (the residual swing
  the pass-through rule measures; the price is a slower crossing);
* **band guard** (extended observation only): the vertical command is clamped so that the
  quadrotor can still stop ``band_margin`` under its ceiling, and the load ``band_margin`` over
  its floor, braking at ``band_brake`` (m/s^2) within ``band_time`` seconds
  (a_z <= (sqrt(2 a_b max(h - m, 0)) + min(h - m, 0) / T_r - v_z) / T, and the mirror rule for
  the floor: inside the margin it flies back out at (h - m) / T_r, ``band_return``).

The wrapper knows no more than the observation says; it is not a safety argument (the swing
shield of :mod:`urban.shield` stays outside it). Its settings were chosen on selection seeds
(see the model card, ``urban/policies/README.md``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from urban.swingfree import LIMIT_SCALE, OBS_EXTRA_DIM, POS_SCALE, VEL_SCALE


@dataclass(frozen=True)
class ChainedConfig:
    """Wrapper settings (metres, seconds, m/s^2; 0 or None switches a part off)."""

    carrot: float | None = 15.0  # m, farthest goal shown to the network
    pass_lead: float = 0.0  # a pass-through goal is shown this share of its hop farther
    pass_short: float = 0.0  # m: a pass-through goal is shown this much nearer ...
    pass_keep: float = 0.0  # ... but at least this share of its distance away
    carrot_speed_gain: float = 0.0  # s: the carrot comes this much closer per m/s towards it
    carrot_min: float = 6.0  # m, the carrot's nearest
    integral_gain: float = 0.15  # 1/s
    integral_radius: float = 2.0  # m
    integral_speed: float = 1.0  # m/s
    integral_max: float = 1.5  # m
    new_goal_jump: float = 1.0  # m
    band_margin: float = 0.25  # m
    band_brake: float = 1.0  # m/s^2
    band_time: float = 0.3  # s
    band_return: float = 1.0  # s
    action_scale: float = 2.0  # m/s^2 per unit action (the task's)
    control_dt: float = 0.05  # s

    @classmethod
    def from_dict(cls, data: dict) -> ChainedConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown chained-flight settings {sorted(unknown)}")
        return cls(**data)

    def to_dict(self) -> dict:
        return asdict(self)


class ChainedFlight:
    """Per-flight state of the wrapper for a batch (sized on the first observation)."""

    def __init__(self, config: ChainedConfig | None = None):
        self.config = config or ChainedConfig()
        self._bias = np.zeros((0, 3))
        self._last = np.zeros((0, 3))
        self._hop = np.zeros(0)

    def reset(self, index=None) -> None:
        """Forget the integral (of the robots in ``index``; all by default)."""
        if index is None:
            self._bias = np.zeros((0, 3))
            self._last = np.zeros((0, 3))
            self._hop = np.zeros(0)
        else:
            self._bias[index] = 0.0
            self._last[index] = np.nan

    def select(self, keep: np.ndarray) -> None:
        """Keep the state of robots ``keep`` (indices or a bool mask into the batch) only, in
        that order, when the others leave the batch; before the first observation there is
        nothing to keep."""
        if len(self._bias) == 0:
            return
        keep = np.asarray(keep)
        self._bias, self._last, self._hop = self._bias[keep], self._last[keep], self._hop[keep]

    def observe(self, obs: np.ndarray) -> np.ndarray:
        """(B, k) observations -> what the network is shown (a copy, same layout), advancing
        the integral by one control period."""
        c = self.config
        obs = np.array(obs, dtype=np.float32, copy=True)
        rel = obs[:, 0:3].astype(float) * POS_SCALE
        if len(self._bias) != len(obs):
            self._bias = np.zeros((len(obs), 3))
            self._last = np.full((len(obs), 3), np.nan)
            self._hop = np.zeros(len(obs))
        jumped = ~(np.linalg.norm(rel - self._last, axis=1) <= c.new_goal_jump)  # NaN: new
        self._bias[jumped] = 0.0
        self._hop[jumped] = np.linalg.norm(rel[jumped], axis=1)
        self._last = rel.copy()
        passing = (obs[:, 15] > 0.5 if obs.shape[1] >= OBS_EXTRA_DIM
                   else np.zeros(len(obs), dtype=bool))
        if c.integral_gain > 0:
            dist = np.linalg.norm(rel, axis=1)
            speed = np.linalg.norm(obs[:, 3:6].astype(float) * VEL_SCALE, axis=1)
            near = (dist < c.integral_radius) & (speed < c.integral_speed) & ~passing
            self._bias[near] += c.integral_gain * c.control_dt * rel[near]
            size = np.linalg.norm(self._bias, axis=1, keepdims=True)
            self._bias *= np.minimum(1.0, c.integral_max / np.maximum(size, 1e-9))
            self._bias[passing] = 0.0
            rel = rel + self._bias
        if c.carrot:
            dist = np.linalg.norm(rel, axis=1, keepdims=True)
            toward = np.sum(obs[:, 3:6].astype(float) * VEL_SCALE * rel, axis=1,
                            keepdims=True) / np.maximum(dist, 1e-9)
            carrot = np.clip(c.carrot - c.carrot_speed_gain * np.maximum(toward, 0.0),
                             min(c.carrot_min, c.carrot), c.carrot)
            lead = c.pass_lead * self._hop[:, None]
            ahead = np.maximum(dist + lead - c.pass_short, c.pass_keep * (dist + lead))
            shown = np.minimum(np.where(passing[:, None], ahead, dist), carrot)
            rel = rel * (shown / np.maximum(dist, 1e-9))
        obs[:, 0:3] = rel / POS_SCALE
        return obs

    def guard(self, obs: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Clamp the vertical command of (B, 3) ``actions`` (in [-1, 1]) for the altitude band
        the extended observation reports; unchanged for 15-entry observations."""
        c = self.config
        if obs.shape[1] < OBS_EXTRA_DIM or not c.band_brake:
            return actions
        actions = np.array(actions, dtype=float, copy=True)
        vz = obs[:, 5].astype(float) * VEL_SCALE
        head = obs[:, 16].astype(float) * LIMIT_SCALE - c.band_margin
        clear = obs[:, 17].astype(float) * LIMIT_SCALE - c.band_margin
        # 10 m (the observed range's end) means no limit in sight
        up = np.where(obs[:, 16] < 1.0, (self._allowed(head) - vz) / c.band_time, np.inf)
        down = np.where(obs[:, 17] < 1.0, -(self._allowed(clear) + vz) / c.band_time, -np.inf)
        az = np.clip(actions[:, 2] * c.action_scale, down, np.maximum(up, down))
        actions[:, 2] = np.clip(az / c.action_scale, -1.0, 1.0)
        return actions

    def _allowed(self, room: np.ndarray) -> np.ndarray:
        """Speed (m/s) allowed towards a limit ``room`` metres past the margin away: the
        braking speed sqrt(2 a_b room), and inside the margin a speed away from the limit of
        room / ``band_return`` (so that an actuation bias cannot creep the vehicle on)."""
        c = self.config
        return (np.sqrt(2 * c.band_brake * np.maximum(room, 0.0))
                + np.minimum(room, 0.0) / c.band_return)
