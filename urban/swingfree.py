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

Extended observation (``TaskConfig.obs_extras``, 18 entries: the 15 above, then the arrival
kind (1 pass-through, 0 at rest), the headroom from the quadrotor to the ceiling and the height
of the load above the floor, each clipped to [0, 10] m and divided by 10 m; an unbounded side
reads 1). Those three are exact (the executive knows the waypoint's kind and the band); the
noise of the first 15 is drawn as before, so the baseline's random streams are unchanged.

The task distribution (:class:`TaskConfig`, one preset per evaluation condition in
:mod:`urban.conditions`; the defaults are the ``baseline`` the shipped policy was trained on):

* goals: a random direction (vertical component scaled by ``vertical_fraction``) at a distance
  uniform in [``min_distance``, ``max_distance``] (2-15 m baseline, up to 60 m long hops);
* starts (:func:`draw_start_states`): with probability ``moving_fraction`` the vehicle moves:
  velocity uniform in direction (vertical share ``vertical_fraction``) with speed uniform in
  [0, ``start_speed_max``] (up to the cruise speed); the load swings as a small pendulum in a
  random vertical plane with amplitude uniform in [0, ``start_swing_max``] (under the bound)
  and a uniform phase (angle A cos(phase), rate -A w0 sin(phase), w0 the coupled pendulum's
  frequency); the achieved acceleration uniform in the ball of radius ``start_acc_max``.
  The evaluation adds states as an executive leaves them at a waypoint switch
  (:func:`urban.evaluation.switch_states`). Otherwise the vehicle starts at rest;
* arrival: with probability ``pass_fraction`` a goal is a pass-through waypoint (success as soon
  as the quadrotor is within ``pass_radius`` with the swing under the bound and the speed at
  most ``cruise_speed``), else a delivery at rest (within ``goal_radius``, speed under
  ``success_speed``, swing under ``success_swing``, held for ``dwell`` seconds in a row;
  the arrival time is when that held stay began);
* wind: a steady wind uniform in speed up to ``wind_max`` (mostly horizontal) plus, where
  ``gust_std`` > 0, an Ornstein-Uhlenbeck gust per axis (stationary standard deviation
  ``gust_std``, half that vertically, correlation time ``gust_tau``; sampled exactly at the
  control period: w <- w e^(-dt/tau) + std sqrt(1 - e^(-2 dt/tau)) N(0, 1)), held over the
  physics steps of a control period;
* load and cable: uniform in ``load_range`` (kg) and ``cable_range`` (m) per flight where set;
  the policy does not observe them (it must be robust to them), the simulator flies them;
* altitude band: with probability ``near_limit_fraction`` the goal lies just under a ceiling
  (the quadrotor's height limit ``limit_gap`` above the goal) or just over a floor (the load's
  lowest height the same gap under the load's rest position at the goal), half each;
  crossing it is a violation (``band_violation``).

Success: within ``goal_radius`` of the goal with speed under ``success_speed`` and swing under
``success_swing`` (or the pass-through and dwell rules above); it ends the episode unless
``terminate_on_success`` is off (training: the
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
    E3,
    OMEGA,
    POS,
    VEL,
    QuadLoadParams,
    hover_state,
    swing_angle,
)
from urban.dynamics_jit import control_period

OBS_DIM = 15
OBS_EXTRA_DIM = 18  # with TaskConfig.obs_extras: arrival kind, ceiling headroom, floor clearance
ACT_DIM = 3
LIMIT_SCALE = 10.0  # m: headroom and clearance observed up to this, divided by it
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
    # the chained-flight task (defaults: the baseline, rest to rest from rest)
    cruise_speed: float = 3.0  # m/s, the executive's cruise speed
    moving_fraction: float = 0.0  # share of flights that start in motion
    start_speed_max: float = 0.0  # m/s
    start_swing_max: float = 0.0  # rad, swing amplitude of a moving start (under swing_bound)
    start_acc_max: float = 0.0  # m/s^2, achieved acceleration of a moving start
    pass_fraction: float = 0.0  # share of pass-through goals
    pass_radius: float = 1.0  # m, a pass-through waypoint's radius (the SITL's acceptance)
    dwell: float = 0.0  # s, an at-rest arrival must hold its success conditions this long
    gust_std: float = 0.0  # m/s, stationary std of the Ornstein-Uhlenbeck gusts (horizontal)
    gust_tau: float = 2.0  # s, their correlation time
    load_range: tuple[float, float] | None = None  # kg, per flight (None: the params' load)
    cable_range: tuple[float, float] | None = None  # m, per flight
    near_limit_fraction: float = 0.0  # share of goals next to a ceiling or a floor
    limit_gap: tuple[float, float] = (0.5, 2.0)  # m, the goal's distance to that limit
    obs_extras: bool = False  # observe arrival kind and band limits (OBS_EXTRA_DIM entries)

    @property
    def obs_dim(self) -> int:
        return OBS_EXTRA_DIM if self.obs_extras else OBS_DIM


@dataclass
class Tasks:
    """Per-flight task draws for n flights (ENU, metres, seconds): goal offsets from the start
    position (n, 3), start states relative to the start position (n, 15), pass-through flags
    (n,), ceiling for the quadrotor and floor for the load (n,) relative to the start height
    (+inf / -inf: none), load masses and cable lengths (n,) (NaN: the params' values)."""

    goals: np.ndarray
    states: np.ndarray
    pass_through: np.ndarray
    ceiling: np.ndarray
    floor: np.ndarray
    load: np.ndarray
    cable: np.ndarray

    def __len__(self) -> int:
        return len(self.goals)

    def subset(self, index) -> Tasks:
        return Tasks(*(getattr(self, f)[index] for f in
                       ("goals", "states", "pass_through", "ceiling", "floor", "load", "cable")))

    @classmethod
    def at_rest(cls, goals: np.ndarray) -> Tasks:
        """Rest-to-rest deliveries to ``goals`` (n, 3), no band, nominal load."""
        goals = np.atleast_2d(np.asarray(goals, dtype=float))
        n = len(goals)
        return cls(goals, hover_state(n), np.zeros(n, dtype=bool), np.full(n, np.inf),
                   np.full(n, -np.inf), np.full(n, np.nan), np.full(n, np.nan))


def draw_start_states(n: int, task: TaskConfig, params: QuadLoadParams,
                      rng: np.random.Generator, cable: np.ndarray | None = None) -> np.ndarray:
    """(n, 15) start states relative to the start position, as the module docstring states:
    at rest, or (probability ``moving_fraction``) moving with a swinging load. ``cable`` (n,)
    gives per-flight cable lengths (m) for the pendulum frequency."""
    states = hover_state(n)
    if task.moving_fraction <= 0.0:
        return states
    moving = rng.random(n) < task.moving_fraction
    d = rng.normal(size=(n, 3))
    d[:, 2] *= task.vertical_fraction
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
    speed = rng.uniform(0.0, task.start_speed_max, n)
    amplitude = rng.uniform(0.0, task.start_swing_max, n)
    phase = rng.uniform(0.0, 2 * np.pi, n)
    azimuth = rng.uniform(0.0, 2 * np.pi, n)
    acc = rng.normal(size=(n, 3))
    acc /= np.maximum(np.linalg.norm(acc, axis=1, keepdims=True), 1e-9)
    acc *= task.start_acc_max * rng.random((n, 1)) ** (1 / 3)  # uniform in the ball
    length = params.cable_length if cable is None else np.where(np.isnan(cable),
                                                                params.cable_length, cable)
    w0 = np.sqrt(params.m_total * params.g / (params.m_quad * length))
    angle = amplitude * np.cos(phase)
    rate = -amplitude * w0 * np.sin(phase)
    plane = np.c_[np.cos(azimuth), np.sin(azimuth), np.zeros(n)]  # swing direction
    q = np.sin(angle)[:, None] * plane - np.cos(angle)[:, None] * E3
    axis = np.c_[-plane[:, 1], plane[:, 0], np.zeros(n)]  # dq/dt = w x q along the plane
    omega = -rate[:, None] * axis  # (w x q) = rate * d q / d angle for this axis
    states[moving, VEL] = (d * speed[:, None])[moving]
    states[moving, CABLE] = q[moving]
    states[moving, OMEGA] = omega[moving]
    states[moving, ACC] = acc[moving]
    return states


@dataclass
class SwingFreeSim:
    """Batched simulator of B swing-free flights."""

    batch: int
    params: QuadLoadParams = field(default_factory=QuadLoadParams)
    task: TaskConfig = field(default_factory=TaskConfig)
    record_substeps: bool = False  # keep every physics step's state of the last step()

    def __post_init__(self) -> None:
        if self.task.noisy:
            self.params = replace(self.params, drag_quad=self.task.drag_quad,
                                  drag_load=self.task.drag_load)
        b = self.batch
        self.state = hover_state(b)
        self.goal = np.zeros((b, 3))
        self.wind = np.zeros((b, 3))
        self.gust = np.zeros((b, 3))
        self.bias = np.zeros((b, 3))
        self.t = np.zeros(b)
        self.prev_dist = np.zeros(b)
        self.min_tension = np.full(b, np.inf)
        self.max_swing = np.zeros(b)
        self.pass_through = np.zeros(b, dtype=bool)
        self.ceiling = np.full(b, np.inf)  # absolute z of the quadrotor's ceiling
        self.floor = np.full(b, -np.inf)  # absolute z under which the load must not go
        self.m_load = np.full(b, float(self.params.m_load))
        self.cable = np.full(b, float(self.params.cable_length))
        self.since = np.full(b, np.nan)  # when the current stay inside the success box began
        self.entry_swing = np.full(b, np.nan)  # swing when it began (rad)
        self.band_violation = np.zeros(b, dtype=bool)  # in the last step
        self.swing_violation = np.zeros(b, dtype=bool)  # in the last step
        self._per_flight = (self.task.load_range is not None
                            or self.task.cable_range is not None)
        self.rng = np.random.default_rng(0)
        # with record_substeps: (substeps + 1, B, 15) states of the last step(), first the
        # state it started from (the PRM-RL validator checks the motion between them)
        self.substeps = np.empty((0, b, 15))

    # ------------------------------------------------------------------ tasks
    def random_goals(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """(n, 3) goal offsets: random directions, mostly horizontal, ``min_distance`` to
        ``max_distance`` away."""
        d = rng.normal(size=(n, 3))
        d[:, 2] *= self.task.vertical_fraction
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        r = rng.uniform(self.task.min_distance, self.task.max_distance, size=(n, 1))
        return d * r

    def draw_tasks(self, n: int, rng: np.random.Generator) -> Tasks:
        """n flights of this task's distribution (module docstring). The goals are drawn first
        and exactly as :meth:`random_goals` does; the rest only where the task asks for it,
        so the baseline's random stream is that of the rest-to-rest task."""
        c = self.task
        tasks = Tasks.at_rest(self.random_goals(n, rng))
        if c.load_range is not None:
            tasks.load = rng.uniform(*c.load_range, n)
        if c.cable_range is not None:
            tasks.cable = rng.uniform(*c.cable_range, n)
        if c.moving_fraction > 0:
            tasks.states = draw_start_states(n, c, self.params, rng, tasks.cable)
        if c.pass_fraction > 0:
            tasks.pass_through = rng.random(n) < c.pass_fraction
        if c.near_limit_fraction > 0:
            near = rng.random(n) < c.near_limit_fraction
            ceiling = rng.random(n) < 0.5
            gap = rng.uniform(*c.limit_gap, n)
            cable = np.where(np.isnan(tasks.cable), self.params.cable_length, tasks.cable)
            goal_z = tasks.goals[:, 2]
            tasks.ceiling = np.where(near & ceiling, goal_z + gap, np.inf)
            tasks.floor = np.where(near & ~ceiling, goal_z - cable - gap, -np.inf)
            # a start above the ceiling or with its load under the floor is no task: the start
            # then lies on the limit's far side of the goal, and the band is moved past it
            start_z = tasks.states[:, 2]
            tasks.ceiling = np.maximum(tasks.ceiling, start_z + gap)
            tasks.floor = np.minimum(tasks.floor, start_z - cable - gap)
        return tasks

    def reset(self, starts: np.ndarray, goals: np.ndarray, rng: np.random.Generator,
              index: np.ndarray | None = None, tasks: Tasks | None = None) -> np.ndarray:
        """Start robots ``index`` (default all) at ``starts`` (ENU, m) with targets ``goals``:
        at rest with the nominal load, or as ``tasks`` (drawn by :meth:`draw_tasks`, one row
        per robot of ``index``) says: start state relative to ``starts``, arrival kind, band
        limits relative to the start height, load and cable."""
        idx = np.arange(self.batch) if index is None else np.asarray(index)
        self.rng = rng
        n = len(idx)
        starts = np.broadcast_to(np.asarray(starts, dtype=float), (n, 3))
        if tasks is None:
            tasks = Tasks.at_rest(np.asarray(goals, dtype=float) - starts)
        state = tasks.states.copy()
        state[:, POS] += starts
        self.state[idx] = state
        self.goal[idx] = goals
        self.pass_through[idx] = tasks.pass_through
        self.ceiling[idx] = starts[:, 2] + tasks.ceiling
        self.floor[idx] = starts[:, 2] + tasks.floor
        self.m_load[idx] = np.where(np.isnan(tasks.load), self.params.m_load, tasks.load)
        self.cable[idx] = np.where(np.isnan(tasks.cable), self.params.cable_length,
                                   tasks.cable)
        if self.task.noisy:
            w = rng.normal(size=(n, 3))
            w[:, 2] *= 0.1
            w /= np.maximum(np.linalg.norm(w, axis=1, keepdims=True), 1e-9)
            self.wind[idx] = w * rng.uniform(0, self.task.wind_max, (n, 1))
            self.bias[idx] = rng.uniform(-self.task.act_bias, self.task.act_bias, (n, 3))
            if self.task.gust_std > 0:  # from the gusts' stationary distribution
                self.gust[idx] = rng.normal(size=(n, 3)) * self._gust_sigma()
        self.t[idx] = 0.0
        self.prev_dist[idx] = np.linalg.norm(goals - state[:, POS], axis=1)
        self.min_tension[idx] = np.inf
        self.max_swing[idx] = swing_angle(state)
        self.since[idx] = np.nan
        self.entry_swing[idx] = np.nan
        return self.observe()[idx]

    def _gust_sigma(self) -> np.ndarray:
        return self.task.gust_std * np.array([1.0, 1.0, 0.5])

    def flown_params(self) -> QuadLoadParams:
        """The parameters the physics flies: per-robot load and cable where the task varies
        them (the controllers are not told)."""
        if not self._per_flight:
            return self.params
        return replace(self.params, m_load=self.m_load, cable_length=self.cable)

    # ------------------------------------------------------------------ observation
    def observe(self) -> np.ndarray:
        obs = build_observation(self.state, self.goal)
        if self.task.noisy:
            c = self.task
            sigma = np.r_[[c.pos_noise / POS_SCALE] * 3, [c.vel_noise / VEL_SCALE] * 3,
                          [c.cable_noise] * 3, [c.rate_noise / RATE_SCALE] * 3,
                          [c.acc_noise / ACC_SCALE] * 3]
            obs = obs + self.rng.normal(size=obs.shape) * sigma
        if self.task.obs_extras:
            s = self.state
            load_z = s[:, 2] + self.cable * s[:, 8]
            headroom = np.clip(self.ceiling - s[:, 2], 0.0, LIMIT_SCALE) / LIMIT_SCALE
            clearance = np.clip(load_z - self.floor, 0.0, LIMIT_SCALE) / LIMIT_SCALE
            obs = np.concatenate([obs, self.pass_through[:, None].astype(float),
                                  headroom[:, None], clearance[:, None]], axis=1)
        return obs.astype(np.float32)

    # ------------------------------------------------------------------ stepping
    def step(self, actions: np.ndarray):
        """Advance all robots one control period.

        Returns ``obs (B, obs_dim), reward (B,), success (B,), violation (B,), truncated
        (B,)``. With ``record_substeps``, ``substeps`` then holds the (substeps + 1, B, 15)
        states of this step's physics steps, the starting state first. ``violation`` covers
        swings past the bound at any physics step, slack cables
        and (with band limits) the quadrotor over its ceiling or the load under its floor.
        """
        c = self.task
        p = self.flown_params()
        a = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0) * c.action_scale
        if c.noisy:
            a = a * (1.0 + c.act_noise * self.rng.normal(size=a.shape)) + self.bias
        wind = None
        if c.noisy:
            wind = self.wind
            if c.gust_std > 0:
                decay = np.exp(-c.control_dt / c.gust_tau)
                self.gust = (self.gust * decay + self._gust_sigma() * np.sqrt(1 - decay ** 2)
                             * self.rng.normal(size=self.gust.shape))
                wind = self.wind + self.gust
        substeps = int(round(c.control_dt / c.physics_dt))
        limited = bool(np.isfinite(self.ceiling).any() or np.isfinite(self.floor).any())
        track = np.empty((substeps + 1, self.batch, 15)) if self.record_substeps else None
        # the compiled twin of ``substeps`` calls of urban.dynamics.step (bit-identical, tested)
        self.state, seen = control_period(self.state, a, p, c.physics_dt, substeps, wind,
                                          self.cable, *((self.ceiling, self.floor) if limited
                                                        else (None, None)), track=track)
        slack, band, swing = seen.slack, seen.band, seen.swing
        self.min_tension = np.minimum(self.min_tension, seen.min_tension)
        if track is not None:
            self.substeps = track
        self.max_swing = np.maximum(self.max_swing, swing)
        self.t += c.control_dt
        s = self.state
        dist = np.linalg.norm(self.goal - s[:, POS], axis=1)
        speed = np.linalg.norm(s[:, VEL], axis=1)
        now_swing = swing_angle(s)
        rate = np.linalg.norm(np.cross(s[:, OMEGA], s[:, CABLE]), axis=1)
        at_rest = (dist < c.goal_radius) & (speed < c.success_speed) & (now_swing < c.success_swing)
        passing = (dist < c.pass_radius) & (speed <= c.cruise_speed) & (now_swing < c.swing_bound)
        inside = np.where(self.pass_through, passing, at_rest)
        entered = inside & np.isnan(self.since)
        self.since[entered] = self.t[entered]
        self.entry_swing[entered] = now_swing[entered]
        self.since[~inside] = np.nan
        self.entry_swing[~inside] = np.nan
        held = self.t - np.nan_to_num(self.since, nan=np.inf) >= c.dwell - 1e-9
        success = inside & (self.pass_through | held)
        self.swing_violation = swing > c.swing_bound
        self.band_violation = band
        violation = self.swing_violation | slack | band
        success &= ~violation
        inside &= ~violation
        truncated = (self.t >= c.time_limit - 1e-9) & ~violation
        if c.terminate_on_success:
            truncated &= ~success
        reward = (c.w_progress * (self.prev_dist - dist)
                  - c.w_swing * (now_swing / c.swing_bound) ** 2
                  - c.w_rate * rate ** 2
                  - c.w_action * np.sum((a / c.action_scale) ** 2, axis=1)
                  - c.w_time
                  - 0.05 * np.where(dist < 2.0, speed, 0.0)
                  + c.w_goal * inside)
        if c.terminate_on_violation:
            reward = reward - c.penalty * violation
        else:  # training: keep flying, pay for every bit of swing past the bound
            soft = c.swing_bound if c.soft_bound is None else c.soft_bound
            excess = np.maximum(swing - soft, 0.0) / c.swing_bound
            reward = reward - c.w_excess * (excess + (excess > 0)) - c.penalty * band
            violation = slack | band
        self.prev_dist = dist
        return self.observe(), reward.astype(np.float32), success, violation, truncated

    def arrival_time(self) -> np.ndarray:
        """(B,) time (s) the current stay inside the success box began (NaN: outside)."""
        return self.since.copy()

    def residual_swing(self) -> np.ndarray:
        return swing_angle(self.state)

    def acc_state(self) -> np.ndarray:
        return self.state[:, ACC]
