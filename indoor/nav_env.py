"""Gymnasium env ``cargo_prm/DiffDriveNav-v0`` and a natively batched SB3 ``VecEnv``, both thin
wrappers over :class:`indoor.nav_sim.DiffDriveSim` on seeded training maps.

An episode: a start and a goal up to ``max_distance`` (10 m) apart in the same free region of a
training map, a uniformly random initial heading; it ends on success (inside the goal radius),
collision (terminated) or time-out (truncated).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from cargo_prm.vec_env import BatchedVecEnvMixin
from indoor.diffdrive import DiffDriveParams, LidarConfig
from indoor.nav_sim import DiffDriveSim, Handover, NavTask
from indoor.occupancy import OccupancyMap
from indoor.training_maps import TaskSampler, training_map

ENV_ID = "cargo_prm/DiffDriveNav-v0"
ACT_SPACE = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
TRAIN_MAP_SEEDS = range(0, 64)  # the maps training episodes are drawn on


def obs_space(n_beams: int) -> spaces.Box:
    """Observation box: 5 goal/speed entries in [-1, 1] and the beams' ranges in [0, 1]."""
    low = np.r_[[0.0, -1.0, -1.0, -1.5, -1.5], np.zeros(n_beams)].astype(np.float32)
    high = np.r_[[1.0, 1.0, 1.0, 1.5, 1.5], np.ones(n_beams)].astype(np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def default_training_maps(seeds=TRAIN_MAP_SEEDS) -> list[OccupancyMap]:
    return [training_map(int(s)) for s in seeds]


class DiffDriveNavEnv(gym.Env):
    """One diff-drive robot driving to a goal on a training map.

    ``reset(options=...)`` may fix ``start``, ``goal`` (m), ``heading`` (rad), ``map`` (index)
    and a noise ``key`` (uint64: the robot's noise then comes from the key, exactly as in a
    batched PRM-RL rollout with that key; with ``handover`` set, a keyed reset also starts the
    robot in that key's handover state of the edge start -> goal, as the rollout does).
    """

    metadata = {"render_modes": []}

    def __init__(self, maps: list[OccupancyMap] | None = None,
                 robot: DiffDriveParams | None = None, lidar: LidarConfig | None = None,
                 task: NavTask | None = None, max_distance: float = 10.0,
                 handover: Handover | None = None) -> None:
        maps = maps if maps is not None else default_training_maps(range(8))
        self.render_mode = None
        robot = robot or DiffDriveParams()
        self.sim = DiffDriveSim(maps, 1, robot, lidar or LidarConfig(), task or NavTask(),
                                handover)
        self.sampler = TaskSampler(maps, clearance=robot.radius + 0.15,
                                   max_distance=max_distance)
        self.observation_space = obs_space(self.sim.lidar.n_beams)
        self.action_space = ACT_SPACE

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        opts = options or {}
        if "start" in opts and "goal" in opts:
            starts = np.asarray(opts["start"], float)[None]
            goals = np.asarray(opts["goal"], float)[None]
            midx = np.array([int(opts.get("map", 0))])
        else:
            starts, goals, midx = self.sampler.sample(1, self.np_random)
        heading = opts.get("heading")
        keys = None if opts.get("key") is None else np.array([opts["key"]], dtype=np.uint64)
        obs = self.sim.reset(starts, goals, self.np_random, map_idx=midx, keys=keys,
                             headings=None if heading is None else np.array([float(heading)]))
        return np.clip(obs[0], self.observation_space.low, self.observation_space.high), {}

    def step(self, action):
        r = self.sim.advance(np.asarray(action, dtype=float).reshape(1, 2))
        info = {"is_success": bool(r.success[0]), "collision": bool(r.collision[0]),
                "time": float(self.sim.t[0]), "path_length": float(self.sim.path_length[0])}
        obs = np.clip(r.obs[0], self.observation_space.low, self.observation_space.high)
        terminated = bool(r.success[0] or r.collision[0])
        return obs, float(r.reward[0]), terminated, bool(r.timeout[0]), info


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point="indoor.nav_env:DiffDriveNavEnv")


class DiffDriveVecEnv(BatchedVecEnvMixin, VecEnv):
    """``num_envs`` robots stepped as one batch over the training maps; finished ones reset
    automatically (SB3 semantics: the terminal observation is in
    ``infos[i]["terminal_observation"]``, time-outs flagged ``TimeLimit.truncated``).

    Tasks: start and goal ``min_distance``-``max_distance`` m apart with discs ``margin`` m
    clear of obstacles; with ``handover`` each episode starts in a handover state of the edge
    start -> goal (PRM-RL's edge task) instead of at rest on the start."""

    def __init__(self, num_envs: int, seed: int = 0, maps: list[OccupancyMap] | None = None,
                 robot: DiffDriveParams | None = None, lidar: LidarConfig | None = None,
                 task: NavTask | None = None, max_distance: float = 10.0,
                 handover: Handover | None = None, margin: float = 0.15,
                 min_distance: float = 1.0) -> None:
        maps = maps if maps is not None else default_training_maps()
        robot = robot or DiffDriveParams()
        lidar = lidar or LidarConfig()
        self.render_mode = None
        super().__init__(num_envs, obs_space(lidar.n_beams), ACT_SPACE)
        self.sim = DiffDriveSim(maps, num_envs, robot, lidar, task or NavTask(), handover)
        self.sampler = TaskSampler(maps, clearance=robot.radius + margin,
                                   min_distance=min_distance, max_distance=max_distance)
        self._rng = np.random.default_rng(seed)
        self._actions = np.zeros((num_envs, 2))
        self.episodes: list[dict[str, float]] = []  # finished episodes (for learning curves)

    def reset(self):
        starts, goals, midx = self.sampler.sample(self.num_envs, self._rng)
        self._returns = np.zeros(self.num_envs)
        return self.sim.reset(starts, goals, self._rng, map_idx=midx)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float)

    def step_wait(self):
        r = self.sim.advance(self._actions)
        obs, done = r.obs, r.done
        self._returns += r.reward
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        idx = np.flatnonzero(done)
        for i in idx:
            infos[i] = {"terminal_observation": obs[i].copy(),
                        "is_success": bool(r.success[i]),
                        "TimeLimit.truncated": bool(r.timeout[i])}
            self.episodes.append({"return": float(self._returns[i]),
                                  "success": float(r.success[i]),
                                  "collision": float(r.collision[i])})
        if idx.size:
            starts, goals, midx = self.sampler.sample(idx.size, self._rng)
            fresh = self.sim.reset(starts, goals, self._rng, index=idx, map_idx=midx)
            obs = obs.copy()
            obs[idx] = fresh[idx]
            self._returns[idx] = 0.0
        return obs, r.reward, done, infos
