"""Short-range evaluation of a diff-drive agent: many seeded tasks flown as one batch.

Used by the training script (selection, on training-generator maps with selection seeds) and
by ``cargo-prm indoor eval-agent`` (report, on the held-out shipped maps with report seeds).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from indoor.nav_sim import DiffDriveSim
from indoor.training_maps import TaskSampler

SELECTION_SEED = 12_345  # tasks the training script selects checkpoints and algorithms on
SELECTION_MAP_SEEDS = range(1000, 1016)  # training-generator maps never trained on
REPORT_SEED = 0  # eval-agent's default: figures in the README come from this seed


@dataclass(frozen=True)
class TaskResults:
    """Per task: outcome and figures. ``outcome``: 1 success, 2 collision, 3 time-out."""

    outcome: np.ndarray
    time: np.ndarray
    path_length: np.ndarray
    straight: np.ndarray

    def summary(self) -> dict:
        ok = self.outcome == 1
        n = int(len(self.outcome))
        return {
            "tasks": n,
            "success": float(ok.mean()) if n else 0.0,
            "collisions": int(np.sum(self.outcome == 2)),
            "timeouts": int(np.sum(self.outcome == 3)),
            "mean_path_length_m": float(self.path_length[ok].mean()) if ok.any() else None,
            "mean_straight_m": float(self.straight[ok].mean()) if ok.any() else None,
            "mean_time_s": float(self.time[ok].mean()) if ok.any() else None,
        }


def fly(sim: DiffDriveSim, act, starts: np.ndarray, goals: np.ndarray,
        rng: np.random.Generator, map_idx: np.ndarray | None = None,
        on_ended: Callable[[int], None] | None = None) -> TaskResults:
    """Fly ``len(starts)`` tasks (sim.batch of them) until each ends; finished robots leave
    the batch. ``act``: (B, k) observations -> (B, 2) actions. ``on_ended(n)`` is told how
    many tasks ended after each step where some did (progress)."""
    n = len(starts)
    obs = sim.reset(starts, goals, rng, map_idx=map_idx)
    alive = np.arange(n)
    outcome = np.zeros(n, dtype=np.int64)
    t_end, length = np.zeros(n), np.zeros(n)
    while alive.size:
        r = sim.advance(act(obs))
        code = np.where(r.success, 1, np.where(r.collision, 2, np.where(r.timeout, 3, 0)))
        ended = code > 0
        if ended.any():
            if on_ended is not None:
                on_ended(int(ended.sum()))
            outcome[alive[ended]] = code[ended]
            t_end[alive[ended]] = sim.t[ended]
            length[alive[ended]] = sim.path_length[ended]
            keep = ~ended
            sim.select(keep)
            alive = alive[keep]
            obs = r.obs[keep]
        else:
            obs = r.obs
    return TaskResults(outcome, t_end, length, np.linalg.norm(goals - starts, axis=1))


def evaluate_on(maps, act, n_tasks: int, seed: int, make_sim, max_distance: float = 10.0,
                clearance: float = 0.35, min_distance: float = 1.0) -> TaskResults:
    """Draw ``n_tasks`` tasks on ``maps`` (seeded) and fly them with ``act``."""
    rng = np.random.default_rng(seed)
    sampler = TaskSampler(list(maps), clearance=clearance, min_distance=min_distance,
                          max_distance=max_distance)
    starts, goals, midx = sampler.sample(n_tasks, rng)
    sim = make_sim(list(maps), n_tasks)
    return fly(sim, act, starts, goals, rng, map_idx=midx)
