"""The executive: walks an agent along a path's waypoints, as PRM-RL executes a roadmap path.

Robot-agnostic. For B robots at once (B paths, each its own waypoints) it gives the agent the
next waypoint as its goal, switches to the following one as soon as the robot is inside
``switch_radius`` of the current one, and stops a robot when it is inside ``goal_radius`` of
its last waypoint (success), on a collision or constraint violation reported by the simulator,
when a leg takes longer than the simulator's own leg time-out, or after ``time_limit`` seconds.
PRM-SL paths and PRM-RL paths are flown the same way; "RL only" is a path of one waypoint.

The simulator is a :class:`cargo_prm.rollout.BatchSimulator` that can also re-target robots
without moving them: ``set_goals(index, goals) -> obs (B, k)`` (observations of all robots with
the new goals; the leg's time-out restarts). Robots that finished leave the batch when the
simulator has ``select(keep)``.

Pass-through and at-rest arrivals: the executive switches at ``switch_radius`` whatever the
robot's state (a pass-through waypoint). With ``arrive_on_success`` the last waypoint counts only
once the simulator also reports success there (e.g. an arrival at rest: speed, swing and dwell
rules of the simulator), not on distance alone; the simulator learns which goal is final from
its own ``reset`` arguments (``reset_kwargs``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REACHED, COLLISION, TIMEOUT = 1, 2, 3
OUTCOMES = {REACHED: "reached", COLLISION: "collision", TIMEOUT: "timeout"}


@dataclass(frozen=True)
class ExecutionResult:
    """Per robot: ``outcome`` (1 reached, 2 collision, 3 time-out), ``time`` (s), driven
    ``path_length`` (sum of position changes between steps, space units), ``legs_done`` (waypoints
    reached) and, when recorded, ``traces[i]`` (T_i, d) positions."""

    outcome: np.ndarray
    time: np.ndarray
    path_length: np.ndarray
    legs_done: np.ndarray
    traces: list[np.ndarray] | None = None

    def summary(self) -> dict:
        ok = self.outcome == REACHED
        n = int(len(self.outcome))
        return {
            "runs": n,
            "success": float(ok.mean()) if n else 0.0,
            "collisions": int(np.sum(self.outcome == COLLISION)),
            "timeouts": int(np.sum(self.outcome == TIMEOUT)),
            "mean_path_length": float(self.path_length[ok].mean()) if ok.any() else None,
            "mean_time_s": float(self.time[ok].mean()) if ok.any() else None,
        }


@dataclass(frozen=True)
class Executive:
    """Waypoint follower.

    Attributes:
        switch_radius: distance (space units) at which the next waypoint becomes the goal.
        goal_radius: distance to the last waypoint that counts as arrival.
        time_limit: seconds after which a robot still driving is stopped (time-out).
        arrive_on_success: the last waypoint also needs the simulator's success flag.
    """

    switch_radius: float = 0.5
    goal_radius: float = 0.3
    time_limit: float = 1200.0
    arrive_on_success: bool = False

    def run(self, sim, policy, paths: list[np.ndarray], rng: np.random.Generator | None = None,
            record: bool = False, **reset_kwargs) -> ExecutionResult:
        """Fly ``len(paths)`` robots; ``paths[i]`` is (p_i, d) with the start first.

        ``sim`` must hold ``len(paths)`` robots; ``reset_kwargs`` go to ``sim.reset`` (initial
        headings, which map, ...)."""
        n = len(paths)
        paths = [np.atleast_2d(np.asarray(p, dtype=float)) for p in paths]
        if any(len(p) < 2 for p in paths):
            raise ValueError("every path needs a start and at least one more waypoint")
        starts = np.stack([p[0] for p in paths])
        target = np.ones(n, dtype=np.int64)  # index of the waypoint being driven to
        last = np.array([len(p) - 1 for p in paths])
        goals = np.stack([p[1] for p in paths])
        obs = sim.reset(starts, goals, rng, **reset_kwargs)
        alive = np.arange(n)
        outcome = np.zeros(n, dtype=np.int64)
        t_end, length = np.zeros(n), np.zeros(n)
        prev = np.asarray(sim.positions(), dtype=float).copy()
        traces = [[s.copy()] for s in starts] if record else None
        can_drop = hasattr(sim, "select")
        while alive.size:
            obs, done, ok, bad = sim.step(policy.act(obs))
            pos = np.asarray(sim.positions(), dtype=float)
            length[alive] += np.linalg.norm(pos - prev, axis=1)
            prev = pos.copy()
            if record:
                for row, i in enumerate(alive):
                    traces[i].append(pos[row].copy())
            cur = np.stack([paths[i][target[i]] for i in alive])
            dist = np.linalg.norm(pos - cur, axis=1)
            final = target[alive] == last[alive]
            arrived = final & (dist < self.goal_radius) & ~bad
            if self.arrive_on_success:
                arrived &= ok
            switch = ~final & (dist < self.switch_radius) & ~bad
            elapsed = np.asarray(sim.elapsed(), dtype=float)
            code = np.where(bad, COLLISION, np.where(arrived, REACHED, 0))
            leg_timeout = done & ~bad & ~ok  # the simulator's own leg time-out
            code = np.where((code == 0) & (leg_timeout | (elapsed >= self.time_limit)),
                            TIMEOUT, code)
            if switch.any():
                rows = np.flatnonzero(switch & (code == 0))
                target[alive[rows]] += 1
                new_goals = np.stack([paths[i][target[i]] for i in alive[rows]])
                obs = sim.set_goals(rows, new_goals)
            ended = code > 0
            if ended.any():
                outcome[alive[ended]] = code[ended]
                t_end[alive[ended]] = elapsed[ended]
                keep = ~ended
                if can_drop:
                    sim.select(np.flatnonzero(keep))
                    alive, obs, prev = alive[keep], obs[keep], prev[keep]
                else:  # pragma: no cover - simulators without select keep stepping everyone
                    raise TypeError("the executive needs a simulator with select(keep)")
        legs = target - 1 + (outcome == REACHED)
        return ExecutionResult(outcome, t_end, length, legs,
                               [np.asarray(t) for t in traces] if record else None)
