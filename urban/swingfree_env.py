"""Gymnasium env ``cargo_prm/SwingFreeCargo-v0`` and a natively batched SB3 ``VecEnv``, both
thin wrappers over :class:`urban.swingfree.SwingFreeSim`."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv

from urban import ENV_ID as ENV_ID  # re-exported: the id the package registers
from urban.dynamics import QuadLoadParams
from urban.swingfree import ACT_DIM, OBS_DIM, SwingFreeSim, TaskConfig, Tasks

OBS_SPACE = spaces.Box(-np.inf, np.inf, shape=(OBS_DIM,), dtype=np.float32)
ACT_SPACE = spaces.Box(-1.0, 1.0, shape=(ACT_DIM,), dtype=np.float32)


def observation_space(task: TaskConfig) -> spaces.Box:
    """The observation space of ``task`` (15 entries, or 18 with ``obs_extras``)."""
    return spaces.Box(-np.inf, np.inf, shape=(task.obs_dim,), dtype=np.float32)


class SwingFreeCargoEnv(gym.Env):
    """One swing-free flight of ``task``'s distribution (default: the baseline, rest to rest,
    goals up to 15 m away); see :mod:`urban.swingfree`. ``reset(options={"goal": ...})``
    flies from rest to that offset (m, ENU)."""

    metadata = {"render_modes": []}

    def __init__(self, params: QuadLoadParams | None = None, task: TaskConfig | None = None):
        self.sim = SwingFreeSim(1, params or QuadLoadParams(), task or TaskConfig())
        self.observation_space = observation_space(self.sim.task)
        self.action_space = ACT_SPACE

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        goal = (options or {}).get("goal")
        tasks = (Tasks.at_rest(np.asarray(goal, float)[None]) if goal is not None
                 else self.sim.draw_tasks(1, self.np_random))
        obs = self.sim.reset(np.zeros((1, 3)), tasks.goals, self.np_random, tasks=tasks)
        return obs[0], {}

    def step(self, action):
        obs, reward, success, violation, truncated = self.sim.step(np.asarray(action)[None])
        info = {"is_success": bool(success[0]), "violation": bool(violation[0]),
                "max_swing": float(self.sim.max_swing[0]), "time": float(self.sim.t[0])}
        ended = bool(success[0]) and self.sim.task.terminate_on_success
        return obs[0], float(reward[0]), ended or bool(violation[0]), bool(truncated[0]), info


class SwingFreeVecEnv(VecEnv):
    """``num_envs`` flights stepped as one batch; finished ones reset automatically (SB3
    semantics: the terminal observation goes into ``infos[i]["terminal_observation"]``)."""

    def __init__(self, num_envs: int, seed: int = 0, params: QuadLoadParams | None = None,
                 task: TaskConfig | None = None):
        task = task or TaskConfig()
        super().__init__(num_envs, observation_space(task), ACT_SPACE)
        self.sim = SwingFreeSim(num_envs, params or QuadLoadParams(), task)
        self._rng = np.random.default_rng(seed)
        self._actions = np.zeros((num_envs, ACT_DIM))
        self._obs = np.zeros((num_envs, task.obs_dim), dtype=np.float32)
        self._reached = np.zeros(num_envs, dtype=bool)

    def reset(self):
        tasks = self.sim.draw_tasks(self.num_envs, self._rng)
        self._obs = self.sim.reset(np.zeros((self.num_envs, 3)), tasks.goals, self._rng,
                                   tasks=tasks)
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=float)

    def step_wait(self):
        obs, reward, success, violation, truncated = self.sim.step(self._actions)
        self._reached |= success
        ended = success if self.sim.task.terminate_on_success else np.zeros_like(success)
        done = ended | violation | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for i in np.flatnonzero(done):
            infos[i] = {"terminal_observation": obs[i].copy(),
                        "is_success": bool(success[i] or self._reached[i]),
                        "violation": bool(violation[i]),
                        "TimeLimit.truncated": bool(truncated[i] and not violation[i])}
        if done.any():
            idx = np.flatnonzero(done)
            tasks = self.sim.draw_tasks(idx.size, self._rng)
            fresh = self.sim.reset(np.zeros((idx.size, 3)), tasks.goals, self._rng, idx,
                                   tasks=tasks)
            obs[idx] = fresh
            self._reached[idx] = False
        self._obs = obs
        return obs.copy(), reward, done, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name, indices=None):
        return [getattr(self, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name, value, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [getattr(self, method_name)(*args, **kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False for _ in self._indices(indices)]

    def _indices(self, indices):
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices
