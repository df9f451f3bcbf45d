"""The per-edge peer of batched edge validation: PRM-RL's local planner written the usual way,
one rollout at a time through a gymnasium env and a stable-baselines3 model's ``predict``.

The speed benchmarks (``tools/bench_prm_rl.py`` indoors, ``tools/bench_urban_rollouts.py`` in
the city) measure :class:`cargo_prm.rollout.PolicyRollout` against this loop on the same edges
with the same N, and tests check that both give the same verdicts. The env must take
``reset(options={"start": a, "goal": b, "key": k})`` (start and goal in the space's frame; ``k``
the rollout's noise key, :func:`cargo_prm.keyed_noise.edge_keys`, so that a rollout here meets
the noise it meets in the batch) and report ``info["is_success"]`` and ``info["time"]`` (s
since reset) on each step; an episode ends when ``terminated`` or ``truncated``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from cargo_prm.keyed_noise import edge_keys


@dataclass
class LoopResult:
    """What the loop measured, per edge: successes, summed flight time (s) of the successful
    rollouts, rollouts run; and the env steps taken in all."""

    wins: np.ndarray
    total_time: np.ndarray
    rollouts: np.ndarray
    steps: int

    def cost(self) -> np.ndarray:
        """(m,) mean flight time (s) of the successful rollouts (inf: none), as
        :class:`cargo_prm.rollout.PolicyRollout` prices an edge."""
        return np.where(self.wins > 0, self.total_time / np.maximum(self.wins, 1), np.inf)


def per_edge_loop(env, model, a: np.ndarray, b: np.ndarray, seed: int, n_rollouts: int,
                  need: int) -> LoopResult:
    """For each edge a[i] -> b[i] (m, d), up to ``n_rollouts`` rollouts one after the other,
    each stepped with ``model.predict(obs, deterministic=True)`` until it ends; an edge stops
    once it has more failures than ``need`` successes (the acceptance rule's fewest, e.g.
    :meth:`PolicyRollout.min_successes`) allow, as the batched validator stops it."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.ndim == 1 and a.size:  # one edge
        a, b = a[None], b[None]
    m = len(a)
    wins, rollouts = np.zeros(m, dtype=np.int64), np.zeros(m, dtype=np.int64)
    total_time = np.zeros(m)
    steps = 0
    for i in range(m):
        keys = edge_keys(seed, a[i:i + 1], b[i:i + 1], n_rollouts)
        fails = 0
        for r in range(n_rollouts):
            if fails > n_rollouts - need:
                break
            obs, _ = env.reset(options={"start": a[i], "goal": b[i], "key": int(keys[r])})
            rollouts[i] += 1
            while True:
                action, _ = model.predict(obs, deterministic=True)
                obs, _, terminated, truncated, info = env.step(action)
                steps += 1
                if terminated or truncated:
                    break
            if info["is_success"]:
                wins[i] += 1
                total_time[i] += float(info["time"])
            else:
                fails += 1
    return LoopResult(wins, total_time, rollouts, steps)
