"""Batched point-to-point navigation of B diff-drive robots on occupancy grids.

One simulator serves training (the gymnasium env and the SB3 ``VecEnv`` wrap it), evaluation
and PRM-RL edge validation (it implements :class:`cargo_prm.rollout.BatchSimulator`), so all
three simulate the same physics, sensing and noise model.

Observation (float32, PRM-RL's goal in polar coordinates + LIDAR), per robot:
``[min(d, 10) / 10, cos(beta), sin(beta), v_prev / v_max, omega_prev / omega_max,
ranges / max_range ...]`` where ``d`` (m) and ``beta`` (rad, relative to the heading) locate the
goal and ``*_prev`` are the speeds driven in the last step.

A collision is any overlap of the robot's disc with an occupied cell of the *raw* map (exact,
not sampled: the disc swept along each step's chord, grown by the arc's sagitta, against every
closed cell square). Leaving the map is a collision too.

Noise: actuation (relative on v, absolute on omega) and LIDAR range noise. Drawn from a
``np.random.Generator`` (training), or from per-robot keys (:mod:`cargo_prm.keyed_noise`) so that
a robot's noise depends on its key and step only, never on its batch (PRM-RL edge validation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from cargo_prm.errors import InputError
from cargo_prm.keyed_noise import keyed_normal, keyed_uniform
from indoor.diffdrive import (
    DiffDriveParams,
    LidarConfig,
    arc_sagitta,
    command_from_action,
    unicycle_step,
)
from indoor.occupancy import OccupancyMap
from indoor.sensing_kernels import capsules_hit, lidar

GOAL_SCALE = 10.0  # m, distance normalisation of the observation
HEADING_COUNTER = 1 << 40  # keyed-noise counter reserved for the initial heading
HANDOVER_COUNTER = HEADING_COUNTER + 1  # ... and for the handover state's draws


@dataclass(frozen=True)
class Handover:
    """The state in which the executive hands a robot the edge a -> b of a path, as a
    distribution (PRM-RL edge rollouts start from it instead of exactly at a).

    The executive switches to the next waypoint once the robot is within ``switch_radius`` of
    the current one, so the robot starts the edge a -> b while still approaching a: it comes
    from a direction within ``max_turn`` of the edge's own bearing (the path turns by at most
    that much at a), short of a by a distance uniform in [0, ``switch_radius``) along that
    direction, heading along it up to a normal error of ``heading_sigma``, and driving at a
    speed uniform in [0, v_max] with a turn rate uniform in +-omega_max (what the
    observation's last-command entries show). A start whose disc would overlap an occupied
    cell on the way from it to a is moved onto a itself.

    Conditions: a path that turns by more than ``max_turn`` at a waypoint hands over states the
    rollouts did not cover (the README reports how often the evaluated paths do), and the
    first leg of a path starts from the robot's own pose, not from this distribution.

    Attributes:
        switch_radius: the executive's switching distance, m.
        max_turn: largest turn of the path at a waypoint covered, rad.
        heading_sigma: standard deviation of the heading about the approach direction, rad.
    """

    switch_radius: float = 0.5
    max_turn: float = 2 * math.pi / 3
    heading_sigma: float = 0.25


@dataclass(frozen=True)
class NavTask:
    """Episode rules and reward.

    Attributes:
        goal_radius: success when the centre is this close to the goal, m.
        time_factor, time_slack: time limit of an episode = time_factor * d0 / v_max +
            time_slack seconds for a start-goal distance d0 (m).
        w_progress: reward per metre of progress towards the goal.
        w_time: cost per step.
        w_turn: cost per step of |omega| / omega_max (discourages circling, as the seed's reward).
        w_near: cost per step of (1 - min range / near) where the closest reading is under
            ``near`` metres (the seed rewards keeping away from the nearest obstacle).
        near: metres.
        r_goal: reward on success; r_collision: cost of a collision (the episode ends).
        noisy: actuation and LIDAR noise on.
    """

    goal_radius: float = 0.3
    time_factor: float = 2.0
    time_slack: float = 20.0
    w_progress: float = 1.0
    w_time: float = 0.005
    w_turn: float = 0.005
    w_near: float = 0.02
    near: float = 0.5
    r_goal: float = 2.0
    r_collision: float = 2.0
    noisy: bool = True


@dataclass(frozen=True)
class StepResult:
    """What one step gives: ``obs (B, k)``, ``reward (B,)``, ``success``, ``collision`` and
    ``timeout`` (bool (B,)); ``done`` = any of the three."""

    obs: np.ndarray
    reward: np.ndarray
    success: np.ndarray
    collision: np.ndarray
    timeout: np.ndarray

    @property
    def done(self) -> np.ndarray:
        return self.success | self.collision | self.timeout


def stack_maps(maps: list[OccupancyMap]) -> tuple[np.ndarray, float, tuple[float, float]]:
    """Maps of one shape, resolution and origin -> (M, rows, cols) grid, resolution, origin."""
    first = maps[0]
    for m in maps[1:]:
        if m.occupied.shape != first.occupied.shape or m.resolution != first.resolution \
                or m.origin != first.origin:
            raise InputError("maps simulated together need one shape, resolution and origin")
    return np.stack([m.occupied for m in maps]), first.resolution, first.origin


@dataclass
class DiffDriveSim:
    """B robots on the maps ``maps`` (one map, or several of one shape for training).

    Args:
        maps: raw occupancy maps (not inflated: the robot's disc is tested exactly).
        batch: number of robots B.
        robot, lidar, task: robot limits and noise, sensor, episode rules.
    """

    maps: list[OccupancyMap]
    batch: int
    robot: DiffDriveParams = field(default_factory=DiffDriveParams)
    lidar: LidarConfig = field(default_factory=LidarConfig)
    task: NavTask = field(default_factory=NavTask)
    handover: Handover | None = None
    keyed_noise: ClassVar[bool] = True  # reset(..., keys=) draws noise per robot key

    def __post_init__(self) -> None:
        self.occ, self.resolution, self.origin_xy = stack_maps(list(self.maps))
        self._origin = np.asarray(self.origin_xy, dtype=float)
        self._angles = np.asarray(self.lidar.angles, dtype=float)
        self.keys: np.ndarray | None = None
        self.rng = np.random.default_rng(0)
        self.counter = 0
        self._allocate(self.batch)

    def _allocate(self, b: int) -> None:
        self.batch = b
        self.pose = np.zeros((b, 3))
        self.goal = np.zeros((b, 2))
        self.map_idx = np.zeros(b, dtype=np.int64)
        self.t = np.zeros(b)
        self.limit = np.zeros(b)
        self.prev_dist = np.zeros(b)
        self.prev_cmd = np.zeros((b, 2))
        self.path_length = np.zeros(b)

    @property
    def obs_dim(self) -> int:
        return 5 + self.lidar.n_beams

    # ------------------------------------------------------------------ noise
    def _normal(self, k: int, stream: int) -> np.ndarray:
        """(B, k) standard normals; ``stream`` 0 = actuation, 1 = LIDAR (keyed mode keeps the
        two apart by counter)."""
        if self.keys is None:
            return self.rng.normal(size=(self.batch, k))
        return keyed_normal(self.keys, 2 * self.counter + stream, k)

    # ------------------------------------------------------------------ reset
    def reset(self, starts: np.ndarray, goals: np.ndarray, rng: np.random.Generator | None = None,
              *, keys: np.ndarray | None = None, headings: np.ndarray | None = None,
              index: np.ndarray | None = None, map_idx: np.ndarray | None = None) -> np.ndarray:
        """Place robots ``index`` (default all) at ``starts`` (n, 2) m with goals ``goals``.

        Args:
            rng: noise source (training, evaluation); ignored when ``keys`` are given.
            keys: (B,) uint64 per-robot noise keys (resets the whole batch; PRM-RL rollouts).
                With ``handover`` set, resets without ``headings`` start each robot in a
                :class:`Handover` state of the edge ``starts -> goals`` (positions, headings,
                last commands), drawn from the keys or the noise source.
            headings: (n,) initial headings, rad; default uniform in [-pi, pi) from the noise
                source.
            map_idx: (n,) map of each robot (default 0).
        Returns the observations of all B robots.
        """
        if index is None and len(starts) != self.batch:
            self._allocate(len(starts))  # a full reset may change the batch size
        idx = np.arange(self.batch) if index is None else np.asarray(index, dtype=np.int64)
        starts = np.asarray(starts, dtype=float).reshape(len(idx), -1)[:, :2]
        goals = np.asarray(goals, dtype=float).reshape(len(idx), -1)[:, :2]
        if keys is not None:
            if index is not None:
                raise ValueError("keyed noise resets the whole batch")
            self.keys = np.asarray(keys, dtype=np.uint64).copy()
            self.counter = 0
        else:
            self.keys = None
            if rng is not None:
                self.rng = rng
        prev_cmd = np.zeros((len(idx), 2))
        if self.handover is not None and headings is None:
            midx = np.zeros(len(idx), np.int64) if map_idx is None else np.asarray(map_idx)
            starts, headings, prev_cmd = self._handover_states(starts, goals, midx)
        if headings is None:
            if self.keys is not None:
                u = keyed_uniform(self.keys, HEADING_COUNTER, 1)[:, 0]
            else:
                u = self.rng.random(len(idx))
            headings = -np.pi + 2 * np.pi * u
        self.pose[idx] = np.column_stack([starts, headings])
        self.goal[idx] = goals
        self.map_idx[idx] = 0 if map_idx is None else map_idx
        d0 = np.linalg.norm(goals - starts, axis=1)
        self.t[idx] = 0.0
        self.limit[idx] = self.task.time_factor * d0 / self.robot.v_max + self.task.time_slack
        self.prev_dist[idx] = d0
        self.prev_cmd[idx] = prev_cmd
        self.path_length[idx] = 0.0
        self._last_obs = self._observe()
        return self._last_obs

    def _handover_states(self, a: np.ndarray, b: np.ndarray, map_idx: np.ndarray
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Keyed :class:`Handover` states of the edges a -> b (B, 2): starts (B, 2) m,
        headings (B,) rad, last commands (B, 2) (m/s, rad/s)."""
        h, p = self.handover, self.robot
        if self.keys is not None:
            u = keyed_uniform(self.keys, HANDOVER_COUNTER, 4)
            z = keyed_normal(self.keys, HANDOVER_COUNTER + 1, 1)[:, 0]
        else:  # training: from the generator
            u, z = self.rng.random((len(a), 4)), self.rng.normal(size=len(a))
        rel = b - a
        approach = np.arctan2(rel[:, 1], rel[:, 0]) + h.max_turn * (2.0 * u[:, 0] - 1.0)
        back = h.switch_radius * u[:, 1]
        starts = a - back[:, None] * np.column_stack([np.cos(approach), np.sin(approach)])
        blocked = self.collides(starts, a, map_idx=map_idx)
        starts[blocked] = a[blocked]
        headings = approach + h.heading_sigma * z
        cmd = np.column_stack([p.v_max * u[:, 2], p.omega_max * (2.0 * u[:, 3] - 1.0)])
        return starts, headings, cmd

    # ------------------------------------------------------------------ sensing
    def _cells(self, xy: np.ndarray) -> np.ndarray:
        return (xy - self._origin) / self.resolution

    def scan(self, pose: np.ndarray | None = None, map_idx: np.ndarray | None = None
             ) -> np.ndarray:
        """Noise-free LIDAR ranges (B, K), metres, at ``pose`` (default: the robots' poses)."""
        pose = self.pose if pose is None else np.asarray(pose, dtype=float)
        midx = self.map_idx if map_idx is None else np.asarray(map_idx, dtype=np.int64)
        uvh = np.column_stack([self._cells(pose[:, :2]), pose[:, 2]])
        return lidar(self.occ, midx, uvh, self._angles,
                     self.lidar.max_range / self.resolution) * self.resolution

    def collides(self, p0: np.ndarray, p1: np.ndarray, extra: np.ndarray | float = 0.0,
                 map_idx: np.ndarray | None = None) -> np.ndarray:
        """bool (B,): the disc (radius + ``extra`` m, scalar or (B,)) swept from p0 to p1
        (B, 2) touches an occupied cell or leaves the map."""
        midx = self.map_idx if map_idx is None else np.asarray(map_idx, dtype=np.int64)
        radii = (self.robot.radius + np.asarray(extra, dtype=float)) / self.resolution
        return capsules_hit(self.occ, midx, self._cells(np.asarray(p0, dtype=float)),
                            self._cells(np.asarray(p1, dtype=float)), radii)

    def _observe(self) -> np.ndarray:
        ranges = self.scan()
        if self.task.noisy and self.lidar.noise > 0:
            ranges = ranges + self.lidar.noise * self._normal(self.lidar.n_beams, 1)
        ranges = np.clip(ranges, 0.0, self.lidar.max_range)
        rel = self.goal - self.pose[:, :2]
        dist = np.linalg.norm(rel, axis=1)
        beta = np.arctan2(rel[:, 1], rel[:, 0]) - self.pose[:, 2]
        obs = np.column_stack([
            np.minimum(dist, GOAL_SCALE) / GOAL_SCALE, np.cos(beta), np.sin(beta),
            self.prev_cmd[:, 0] / self.robot.v_max, self.prev_cmd[:, 1] / self.robot.omega_max,
            ranges / self.lidar.max_range,
        ])
        self._min_range = ranges.min(axis=1) if ranges.shape[1] else np.full(len(obs), np.inf)
        return obs.astype(np.float32)

    # ------------------------------------------------------------------ stepping
    def advance(self, actions: np.ndarray) -> StepResult:
        """Drive every robot one control step with normalised actions (B, 2) in [-1, 1]."""
        p, task = self.robot, self.task
        v, omega = command_from_action(actions, p)
        self.counter += 1
        if task.noisy:
            n = self._normal(2, 0)
            v = np.clip(v * (1.0 + p.v_noise * n[:, 0]), 0.0, None)
            omega = omega + p.omega_noise * n[:, 1]
        new_pose = unicycle_step(self.pose, v, omega, p.dt)
        collision = self.collides(self.pose[:, :2], new_pose[:, :2], arc_sagitta(v, omega, p.dt))
        self.path_length += v * p.dt
        self.pose = new_pose
        self.prev_cmd = np.column_stack([v, omega])
        self.t += p.dt
        dist = np.linalg.norm(self.goal - self.pose[:, :2], axis=1)
        success = (dist < task.goal_radius) & ~collision
        timeout = (self.t >= self.limit - 1e-9) & ~success & ~collision
        obs = self._observe()
        near = np.clip(1.0 - self._min_range / task.near, 0.0, 1.0)
        reward = (task.w_progress * (self.prev_dist - dist) - task.w_time
                  - task.w_turn * np.abs(omega) / p.omega_max - task.w_near * near
                  + task.r_goal * success - task.r_collision * collision)
        self.prev_dist = dist
        self._last_obs = obs
        return StepResult(obs, reward.astype(np.float32), success, collision, timeout)

    # ------------------------------------------------------------------ BatchSimulator protocol
    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``obs, done, success, violation (collision)`` as :class:`BatchSimulator` asks."""
        r = self.advance(actions)
        return r.obs, r.done, r.success, r.collision

    def positions(self) -> np.ndarray:
        """(B, 2) robot positions, m."""
        return self.pose[:, :2]

    def elapsed(self) -> np.ndarray:
        """(B,) seconds since reset."""
        return self.t.copy()

    def select(self, keep: np.ndarray) -> None:
        """Keep only robots ``keep`` (indices or a mask), in that order: finished robots leave
        the batch so later steps cost nothing for them."""
        keep = np.flatnonzero(keep) if np.asarray(keep).dtype == bool else np.asarray(keep)
        for name in ("pose", "goal", "map_idx", "t", "limit", "prev_dist", "prev_cmd",
                     "path_length", "_last_obs", "_min_range"):
            setattr(self, name, getattr(self, name)[keep])
        if self.keys is not None:
            self.keys = self.keys[keep]
        self.batch = len(keep)

    def observation(self) -> np.ndarray:
        return self._last_obs

    def set_goals(self, index: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Give robots ``index`` new goals (n, 2) m where they stand (the executive's switch);
        their leg time-out restarts. Returns the observations of all robots."""
        idx = np.asarray(index, dtype=np.int64)
        goals = np.asarray(goals, dtype=float).reshape(len(idx), -1)[:, :2]
        self.goal[idx] = goals
        d0 = np.linalg.norm(goals - self.pose[idx, :2], axis=1)
        self.limit[idx] = self.t[idx] + self.task.time_factor * d0 / self.robot.v_max \
            + self.task.time_slack
        self.prev_dist[idx] = d0
        self._last_obs = self._observe()
        return self._last_obs


ROBOT_FIELDS = (("radius", "m", "--robot-radius"), ("v_max", "m/s", None),
                ("omega_max", "rad/s", None), ("dt", "s", None))


def check_policy_fits(meta: dict, sim: DiffDriveSim) -> None:
    """Raise :class:`InputError` unless a policy's JSON describes this robot and sensor.

    The robot's disc radius (m), speed limits (m/s, rad/s) and control step (s) must equal the
    ``robot_params`` the policy was trained with (when its JSON records them)."""
    if meta.get("robot") is None:
        raise InputError("policy is not an indoor diff-drive policy (robot field missing); "
                         "pass an indoor policy (indoor/policies/)")
    if meta.get("robot") != "indoor-diffdrive":
        raise InputError(f"policy is for robot {meta.get('robot')!r}, not the indoor diff-drive "
                         "robot; pass an indoor policy (indoor/policies/)")
    trained = meta.get("robot_params") or {}
    for name, unit, flag in ROBOT_FIELDS:
        if name not in trained:
            continue
        want, have = float(trained[name]), float(getattr(sim.robot, name))
        if not math.isclose(want, have, rel_tol=1e-9, abs_tol=1e-12):
            how = f"pass {flag} {want:g}" if flag else "use a policy trained for this robot"
            raise InputError(f"policy was trained for robot {name} {want:g} {unit}, this robot "
                             f"has {have:g} {unit}; {how} or train one for it")
    if int(meta.get("obs_dim", -1)) != sim.obs_dim or int(meta.get("act_dim", -1)) != 2:
        raise InputError(f"policy expects {meta.get('obs_dim')} observations and "
                         f"{meta.get('act_dim')} actions; this robot gives {sim.obs_dim} "
                         f"({sim.lidar.n_beams} beams) and takes 2")
    beams = meta.get("lidar", {}).get("angles")
    if beams is not None and not np.allclose(beams, sim.lidar.angles, atol=1e-9):
        raise InputError("policy was trained with other LIDAR beam angles than this robot's")
    if not math.isclose(float(meta.get("lidar", {}).get("max_range", sim.lidar.max_range)),
                        sim.lidar.max_range):
        raise InputError("policy was trained with another LIDAR range than this robot's")
