"""Swing-free point-to-point flights of the quadrotor with a slung load.

:class:`SwingFreeSim` is the batched simulator (B robots stepped together over the dynamics
kernel of :mod:`urban.dynamics`); the gymnasium env ``cargo_prm/SwingFreeCargo-v0`` and the SB3
``VecEnv`` in :mod:`urban.swingfree_env` are thin wrappers over it, and so is the PRM-RL edge
validator, so training and roadmap building simulate the same physics.

Observation (15, scaled to about unit size, ENU): goal minus quadrotor position / 10 m,
velocity / 5 m/s, cable direction q, cable rate dq/dt / 3 s^-1, and the quadrotor's achieved
acceleration a_f / 2 m/s^2 (what an IMU measures once gravity is removed; without it the
first-order lag of the acceleration loop makes the state hidden from the policy). Policies
trained on the first 12 entries only read those. Action (3, in [-1, 1]):
commanded acceleration / ``action_scale`` (2 m/s^2: swing-free flight never needs more, and a
smaller range keeps exploration from slinging the load). Control period 0.05 s (10 physics
steps of 5 ms).

Success: within ``goal_radius`` of the goal with speed under ``success_speed`` and swing under
``success_swing``; it ends the episode unless ``terminate_on_success`` is off (training: the
agent then collects ``w_goal`` per step while it stays there, so arriving early pays and no
reward term tempts it to end or to avoid ending the episode). The episode ends (a violation)
when the swing exceeds ``swing_bound`` (default 10 degrees) or the cable goes slack; it is
truncated after ``time_limit`` seconds. With ``terminate_on_violation`` off (training), a swing
past the bound costs ``w_excess`` per step instead and the flight goes on, so that exploration
is not cut short at the first mistake; a slack cable still ends it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from urban.dynamics import (
    ACC,
    CABLE,
    DEFAULT_DT,
    OMEGA,
    POS,
    VEL,
    QuadLoadParams,
    hover_state,
    step,
    swing_angle,
)

OBS_DIM = 15
ACT_DIM = 3
POS_SCALE, VEL_SCALE, RATE_SCALE, ACC_SCALE = 10.0, 5.0, 3.0, 2.0


def build_observation(state: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(B, 15) dynamics states and (B, 3) goals (ENU, m) -> (B, OBS_DIM) noise-free
    observations, scaled as the module docstring states."""
    state = np.atleast_2d(state)
    rate = np.cross(state[:, OMEGA], state[:, CABLE])
    return np.concatenate([(goal - state[:, POS]) / POS_SCALE, state[:, VEL] / VEL_SCALE,
                           state[:, CABLE], rate / RATE_SCALE, state[:, ACC] / ACC_SCALE],
                          axis=1)


def state_from_observation(obs: np.ndarray) -> np.ndarray:
    """(B, 15) observations -> (B, 15) dynamics states with the goal at the origin: the inverse
    of :func:`build_observation` (the cable direction renormalised, the cable's angular
    velocity recovered from its rate as q x dq/dt, which is exact for a taut cable)."""
    obs = np.atleast_2d(np.asarray(obs, dtype=float))
    state = np.empty((len(obs), 15))
    q = obs[:, 6:9] / np.maximum(np.linalg.norm(obs[:, 6:9], axis=1, keepdims=True), 1e-9)
    state[:, POS] = -obs[:, 0:3] * POS_SCALE
    state[:, VEL] = obs[:, 3:6] * VEL_SCALE
    state[:, CABLE] = q
    state[:, OMEGA] = np.cross(q, obs[:, 9:12] * RATE_SCALE)
    state[:, ACC] = obs[:, 12:15] * ACC_SCALE if obs.shape[1] >= 15 else 0.0
    return state


@dataclass(frozen=True)
class TaskConfig:
    """Task, noise and reward settings (SI units, angles in radians)."""

    max_distance: float = 15.0  # goals up to this far (m)
    min_distance: float = 2.0
    vertical_fraction: float = 0.2  # vertical share of the goal offset
    goal_radius: float = 0.5
    success_speed: float = 0.3
    success_swing: float = np.deg2rad(3.0)
    swing_bound: float = np.deg2rad(10.0)
    control_dt: float = 0.05
    action_scale: float = 2.0  # m/s^2 per unit action
    physics_dt: float = DEFAULT_DT
    time_limit: float = 25.0
    # noise and wind
    pos_noise: float = 0.02  # m, per axis
    vel_noise: float = 0.05  # m/s
    cable_noise: float = 0.01  # per component of q
    rate_noise: float = 0.05  # 1/s
    acc_noise: float = 0.05  # m/s^2
    act_noise: float = 0.05  # multiplicative
    act_bias: float = 0.1  # m/s^2, additive per axis
    wind_max: float = 1.5  # m/s, steady wind speed drawn per episode
    drag_quad: float = 0.15  # kg/s with wind
    drag_load: float = 0.03
    noisy: bool = True
    # reward weights
    w_progress: float = 5.0
    w_swing: float = 0.05
    w_rate: float = 0.05
    w_action: float = 0.02
    w_time: float = 0.01
    w_goal: float = 1.0  # per step inside the success conditions
    penalty: float = 10.0  # on a violation (which ends the episode)
    w_excess: float = 0.5  # per step, per bound of swing beyond the bound (training)
    soft_bound: float | None = None  # training: the excess cost starts here (a safety margin)
    terminate_on_success: bool = True
    terminate_on_violation: bool = True


@dataclass
class SwingFreeSim:
    """Batched simulator of B swing-free flights."""

    batch: int
    params: QuadLoadParams = field(default_factory=QuadLoadParams)
    task: TaskConfig = field(default_factory=TaskConfig)

    def __post_init__(self) -> None:
        if self.task.noisy:
            self.params = replace(self.params, drag_quad=self.task.drag_quad,
                                  drag_load=self.task.drag_load)
        self.state = hover_state(self.batch)
        self.goal = np.zeros((self.batch, 3))
        self.wind = np.zeros((self.batch, 3))
        self.bias = np.zeros((self.batch, 3))
        self.t = np.zeros(self.batch)
        self.prev_dist = np.zeros(self.batch)
        self.min_tension = np.full(self.batch, np.inf)
        self.max_swing = np.zeros(self.batch)
        self.rng = np.random.default_rng(0)

    # ------------------------------------------------------------------ tasks
    def random_goals(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) goal offsets: random directions, mostly horizontal, 2-15 m away."""
        d = rng.normal(size=(n, 3))
        d[:, 2] *= self.task.vertical_fraction
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        r = rng.uniform(self.task.min_distance, self.task.max_distance, size=(n, 1))
        return d * r

    def reset(self, starts: np.ndarray, goals: np.ndarray, rng: np.random.Generator,
              index: np.ndarray | None = None) -> np.ndarray:
        """Start robots ``index`` (default all) at rest at ``starts`` with targets ``goals``."""
        idx = np.arange(self.batch) if index is None else np.asarray(index)
        self.rng = rng
        self.state[idx] = hover_state(len(idx), starts)
        self.goal[idx] = goals
        if self.task.noisy:
            w = rng.normal(size=(len(idx), 3))
            w[:, 2] *= 0.1
            w /= np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-9)
            self.wind[idx] = w * rng.uniform(0, self.task.wind_max, (len(idx), 1))
            self.bias[idx] = rng.uniform(-self.task.act_bias, self.task.act_bias, (len(idx), 3))
        self.t[idx] = 0.0
        self.prev_dist[idx] = np.linalg.norm(goals - starts, axis=1)
        self.min_tension[idx] = np.inf
        self.max_swing[idx] = 0.0
        return self.observe()[idx]

    # ------------------------------------------------------------------ observation
    def observe(self) -> np.ndarray:
        obs = build_observation(self.state, self.goal)
        if self.task.noisy:
            c = self.task
            sigma = np.r_[[c.pos_noise / POS_SCALE] * 3, [c.vel_noise / VEL_SCALE] * 3,
                          [c.cable_noise] * 3, [c.rate_noise / RATE_SCALE] * 3,
                          [c.acc_noise / ACC_SCALE] * 3]
            obs = obs + self.rng.normal(size=obs.shape) * sigma
        return obs.astype(np.float32)

    # ------------------------------------------------------------------ stepping
    def step(self, actions: np.ndarray):
        """Advance all robots one control period.

        Returns ``obs (B, 12), reward (B,), success (B,), violation (B,), truncated (B,)``.
        ``violation`` covers swings past the bound and slack cables.
        """
        c, p = self.task, self.params
        a = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0) * c.action_scale
        if c.noisy:
            a = a * (1.0 + c.act_noise * self.rng.normal(size=a.shape)) + self.bias
        substeps = int(round(c.control_dt / c.physics_dt))
        slack = np.zeros(self.batch, dtype=bool)
        swing = np.zeros(self.batch)
        for _ in range(substeps):
            self.state, tension = step(self.state, a, p, c.physics_dt,
                                       self.wind if c.noisy else None)
            slack |= tension <= 0
            self.min_tension = np.minimum(self.min_tension, tension)
            swing = np.maximum(swing, swing_angle(self.state))
        self.max_swing = np.maximum(self.max_swing, swing)
        self.t += c.control_dt
        s = self.state
        dist = np.linalg.norm(self.goal - s[:, POS], axis=1)
        speed = np.linalg.norm(s[:, VEL], axis=1)
        now_swing = swing_angle(s)
        rate = np.linalg.norm(np.cross(s[:, OMEGA], s[:, CABLE]), axis=1)
        success = (dist < c.goal_radius) & (speed < c.success_speed) & (now_swing < c.success_swing)
        violation = (swing > c.swing_bound) | slack
        success &= ~violation
        truncated = (self.t >= c.time_limit - 1e-9) & ~violation
        if c.terminate_on_success:
            truncated &= ~success
        reward = (c.w_progress * (self.prev_dist - dist)
                  - c.w_swing * (now_swing / c.swing_bound) ** 2
                  - c.w_rate * rate ** 2
                  - c.w_action * np.sum((a / c.action_scale) ** 2, axis=1)
                  - c.w_time
                  - 0.05 * np.where(dist < 2.0, speed, 0.0)
                  + c.w_goal * success)
        if c.terminate_on_violation:
            reward = reward - c.penalty * violation
        else:  # training: keep flying, pay for every bit of swing past the bound
            soft = c.swing_bound if c.soft_bound is None else c.soft_bound
            excess = np.maximum(swing - soft, 0.0) / c.swing_bound
            reward = reward - c.w_excess * (excess + (excess > 0))
            violation = slack
        self.prev_dist = dist
        return self.observe(), reward.astype(np.float32), success, violation, truncated

    def residual_swing(self) -> np.ndarray:
        return swing_angle(self.state)

    def acc_state(self) -> np.ndarray:
        return self.state[:, ACC]
