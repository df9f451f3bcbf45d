"""PRM-RL's local planner: an edge a -> b is kept when the learned agent, started at a, reaches
b in at least ``threshold`` of ``n_rollouts`` noisy rollouts without collision or constraint
violation (Faust et al., 2018). All rollouts of all candidate edges step together: one loop
over time, never over rollouts.
"""

from __future__ import annotations

import hashlib
from typing import Protocol

import numpy as np

from cargo_prm.collision import CollisionChecker
from cargo_prm.local_planner import EdgeBatch
from cargo_prm.space import Space


class BatchSimulator(Protocol):
    """B robots simulated together (robot side of PRM-RL)."""

    def reset(self, starts: np.ndarray, goals: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Place B robots at ``starts`` (B, d) with targets ``goals`` (B, d); returns obs."""
        ...

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Advance all robots: ``obs, done, success, violation`` (done covers time-outs)."""
        ...

    def positions(self) -> np.ndarray:
        """(B, d) configurations now, in the space's frame (for collision checks)."""
        ...

    def elapsed(self) -> np.ndarray:
        """(B,) seconds since reset."""
        ...


class BatchPolicy(Protocol):
    def act(self, obs: np.ndarray) -> np.ndarray:
        """(B, k) observations -> (B, m) actions."""
        ...


class PolicyRollout:
    """Local planner that validates edges by rolling out a policy.

    Args:
        space, checker: configuration space and collision checker (every rollout state is
            checked; node sampling and smoothing use the checker too).
        make_simulator: ``batch -> BatchSimulator`` for that many robots.
        policy: the agent.
        n_rollouts: rollouts per edge.
        threshold: minimum success rate to keep an edge.
        max_distance: longest edge offered to the agent (its training range).
        seed: seed of the rollouts' noise; the same seed gives the same verdicts.
        max_batch: robots simulated at once (edges are chunked to respect it).

    Cost of an edge: mean flight time (s) of its successful rollouts.
    """

    symmetric = False

    def __init__(self, space: Space, checker: CollisionChecker, make_simulator, policy,
                 n_rollouts: int = 20, threshold: float = 0.9, max_distance: float = 15.0,
                 seed: int = 0, max_batch: int = 4096, name: str = "policy") -> None:
        self.space, self.checker = space, checker
        self.make_simulator, self.policy = make_simulator, policy
        self.n_rollouts, self.threshold = int(n_rollouts), float(threshold)
        self.max_distance, self.seed, self.max_batch = float(max_distance), int(seed), max_batch
        self.name = name

    def fingerprint(self) -> str:
        text = (f"PolicyRollout({self.name},{self.n_rollouts},{self.threshold},"
                f"{self.max_distance},{self.seed})|{self.checker.fingerprint()}")
        return hashlib.sha256(text.encode()).hexdigest()[:32]

    def connect(self, a: np.ndarray, b: np.ndarray) -> EdgeBatch:
        a = np.atleast_2d(np.asarray(a, dtype=float))
        b = np.atleast_2d(np.asarray(b, dtype=float))
        m = len(a)
        rate = np.zeros(m)
        cost = np.full(m, np.inf)
        reach = self.space.distance(a, b) <= self.max_distance
        edges = np.flatnonzero(reach)
        per_chunk = max(1, self.max_batch // self.n_rollouts)
        for lo in range(0, edges.size, per_chunk):
            chunk = edges[lo:lo + per_chunk]
            rate[chunk], cost[chunk] = self._roll(a[chunk], b[chunk], lo)
        ok = reach & (rate >= self.threshold)
        return EdgeBatch(ok=ok, cost=np.where(ok, cost, np.inf), success_rate=rate)

    def _roll(self, a: np.ndarray, b: np.ndarray, salt: int) -> tuple[np.ndarray, np.ndarray]:
        n = self.n_rollouts
        starts, goals = np.repeat(a, n, axis=0), np.repeat(b, n, axis=0)
        rng = np.random.default_rng([self.seed, salt, len(a)])
        sim = self.make_simulator(len(starts))
        obs = sim.reset(starts, goals, rng)
        finished = np.zeros(len(starts), dtype=bool)
        success = np.zeros(len(starts), dtype=bool)
        t_end = np.zeros(len(starts))
        while not finished.all():
            obs, done, ok, bad = sim.step(self.policy.act(obs))
            hit = ~self.checker.points_free(sim.positions())
            live = ~finished
            success |= live & ok & ~hit
            t_end[live & ok] = sim.elapsed()[live & ok]
            finished |= live & (done | ok | bad | hit)
        per_edge = success.reshape(len(a), n)
        rate = per_edge.mean(axis=1)
        wins = per_edge.sum(axis=1)
        total = np.where(per_edge, t_end.reshape(len(a), n), 0.0).sum(axis=1)
        cost = np.where(wins > 0, total / np.maximum(wins, 1), np.inf)
        return rate, cost
