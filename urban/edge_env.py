"""One urban PRM-RL edge rollout as a gymnasium env: the per-edge peer of the batched validator.

:class:`UrbanEdgeEnv` is a batch of one :class:`urban.prm_rl.SlungLoadBatch`, so a rollout here
meets exactly what it meets among thousands in :class:`urban.prm_rl.UrbanRollout`: the
rollout conditions' steady wind, gusts, sensor and actuation noise drawn from the rollout's
key (``reset(options={"key": k})``, :func:`cargo_prm.keyed_noise.edge_keys`), the start drawn
from the planner's hand-over pool (at rest from the query's start), pass-through arrivals
except at a delivery point, the leg time-out by the leg's length, and every control step's
swept whole vehicle (quadrotor, cable, swung load) checked against the scene and the altitude
band by the planner's :class:`urban.rollout_checks.SweptVehicleCheck`. Scene ENU, metres.

:class:`NetworkView` applies the policy's chained-flight wrapper (:mod:`urban.chained`: the
integral, the carrot, the band guard) around the env, as :class:`urban.policy.TorchPolicy`
applies it around its network, and shows the network its observation width; an SB3 model on
that view (:func:`peer`) therefore flies the same agent as ``TorchPolicy.act``: the network
with its wrapper, without the swing shield.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from urban.chained import ChainedConfig, ChainedFlight
from urban.prm_rl import SlungLoadBatch
from urban.swingfree_env import ACT_SPACE, observation_space


class UrbanEdgeEnv(gym.Env):
    """One rollout of one edge (module docstring).

    ``reset(options={"start": a, "goal": b, "key": k, "final": f})``: from ``a`` to ``b``
    (3,) scene ENU m; ``k`` the rollout's uint64 noise key (without it the env's own
    ``np_random`` draws the noise); ``f`` the flight's delivery point (arrival at rest when
    ``b`` is it). ``step`` ends the episode as the batched validator ends the rollout:
    ``terminated`` on arrival or violation (swing, slack cable, band, contact), ``truncated``
    on the leg's time-out. ``info``: ``is_success``, ``violation``, ``collided``,
    ``out_of_band``, ``time`` (s since reset). The reward is the swing-free task's (the
    scene's contacts are not priced in it: validation reads the verdict only).
    """

    metadata = {"render_modes": []}

    def __init__(self, check=None, params=None, conditions=None, pool=None, origins=None,
                 deliveries=None) -> None:
        self.flight = SlungLoadBatch(1, check, params, conditions, pool, origins, deliveries)
        self.observation_space = observation_space(self.flight.task)
        self.action_space = ACT_SPACE

    @classmethod
    def for_planner(cls, planner) -> UrbanEdgeEnv:
        """The env of ``planner``'s (:class:`urban.prm_rl.UrbanRollout`) rollouts: its scene
        check, vehicle, conditions, hand-over pool (flown now if it was not yet), query start
        and delivery point."""
        return cls(planner.check, planner.params, planner.conditions, planner.pool,
                   planner.origins, planner.deliveries)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        opts = options or {}
        if "start" not in opts or "goal" not in opts:
            raise ValueError("an edge rollout needs options 'start' and 'goal' (scene ENU m)")
        start = np.asarray(opts["start"], dtype=float).reshape(1, 3)
        goal = np.asarray(opts["goal"], dtype=float).reshape(1, 3)
        key = opts.get("key")
        keys = None if key is None else np.array([key], dtype=np.uint64)
        final = opts.get("final")
        finals = None if final is None else np.asarray(final, dtype=float).reshape(1, 3)
        obs = self.flight.reset(start, goal, self.np_random, keys=keys, finals=finals)
        return obs[0], {}

    def step(self, action):
        obs, done, success, violation = self.flight.step(
            np.asarray(action, dtype=float).reshape(1, -1))
        terminated = bool(success[0] or violation[0])
        info = {"is_success": bool(success[0]), "violation": bool(violation[0]),
                "collided": bool(self.flight.collided[0]),
                "out_of_band": bool(self.flight.out_of_band[0]),
                "time": float(self.flight.elapsed()[0])}
        return (obs[0], float(self.flight.reward[0]), terminated,
                bool(done[0]) and not terminated, info)


class NetworkView(gym.Wrapper):
    """``env`` as the policy's network sees it (module docstring): each observation passed
    through :meth:`ChainedFlight.observe` and cut to the network's ``width`` entries, each
    action through :meth:`ChainedFlight.guard` against the observation it answers. The
    wrapper's per-flight state restarts on ``reset``. ``config`` None: no wrapper."""

    def __init__(self, env: gym.Env, config: ChainedConfig | None, width: int) -> None:
        super().__init__(env)
        self.chained = None if config is None else ChainedFlight(config)
        self.width = int(width)
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(self.width,),
                                            dtype=np.float32)
        # (1, k) the env's last observation as the env gave it (what the guard answers)
        self.last_raw = np.zeros((1, env.observation_space.shape[0]), dtype=np.float32)

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        raw, info = self.env.reset(seed=seed, options=options)
        if self.chained is not None:
            self.chained.reset()
        return self._shown(raw), info

    def step(self, action):
        act = np.asarray(action, dtype=float).reshape(1, -1)
        if self.chained is not None:
            act = self.chained.guard(self.last_raw, act)
        raw, reward, terminated, truncated, info = self.env.step(act[0])
        return self._shown(raw), reward, terminated, truncated, info

    def _shown(self, raw: np.ndarray) -> np.ndarray:
        self.last_raw = np.atleast_2d(np.asarray(raw, dtype=np.float32))
        obs = self.last_raw if self.chained is None else self.chained.observe(self.last_raw)
        return obs[0, :self.width]


def peer(planner, policy):
    """``(env, model)``: the per-edge gymnasium env of ``planner``'s rollouts seen through
    ``policy``'s chained-flight wrapper, and an SB3 model (the actor of the policy's
    algorithm) carrying ``policy``'s weights, so that ``model.predict(obs,
    deterministic=True)`` on that env flies ``policy`` (:class:`urban.policy.TorchPolicy`, the
    network alone: a shield is not an SB3 model)."""
    from cargo_prm.torch_policy import sb3_model_with

    if not hasattr(policy, "actor") or not hasattr(policy, "meta"):
        raise ValueError("the per-edge peer flies the network alone (a TorchPolicy), not "
                         f"{type(policy).__name__}")
    wrapper = getattr(policy, "wrapper", None)
    env = NetworkView(UrbanEdgeEnv.for_planner(planner),
                      None if wrapper is None else wrapper.config, int(policy.meta["obs_dim"]))
    return env, sb3_model_with(policy.actor, str(policy.meta["algorithm"]), env)
