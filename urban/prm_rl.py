"""PRM-RL in the city: the swing-free agent validates roadmap edges and flies the routes.

:class:`SlungLoadBatch` is the :class:`cargo_prm.rollout.BatchSimulator` over
:class:`urban.swingfree.SwingFreeSim` that :class:`cargo_prm.rollout.PolicyRollout` (edge
validation) and :class:`cargo_prm.executive.Executive` (path following) both drive:

* ``reset(starts, goals, rng, keys=None, finals=None)``; ``step(actions) -> obs, done, success,
  violation`` (``done``: success, violation or the leg's time-out); ``positions()`` (quadrotor,
  scene ENU m); ``elapsed()`` (s since reset, over all legs); ``select(keep)``;
  ``set_goals(index, goals)`` (the executive's switch: new goal where the vehicle is, leg
  time-out restarted, arrival kind set).
* Noise per edge (``keyed_noise = True``): every random draw of a robot - its start state, the
  steady wind, the actuation bias, the gusts, the sensor and actuation noise of each step - is a
  function of its key (:func:`cargo_prm.keyed_noise.edge_keys`) and of the draw's number only
  (:class:`KeyedGenerator`), so an edge's verdict is the same alone or among thousands.
* Conditions (:class:`RolloutConditions`, defaults): the swing-free evaluation's baseline
  noise (sensor, actuation, bias) with a steady wind up to 1.5 m/s plus the ``wind-gusts``
  condition's Ornstein-Uhlenbeck gusts (0.75 m/s, 2 s), the nominal load, the 10-degree
  bound, leg time-outs by the leg's length (20 s + 1 s per 1.5 m).
* Starts: a rollout from the mission's start (``origins``) starts at rest, as the executive
  does there. Any other rollout starts in motion (at rest with probability ``rest_share``,
  default 0: a roadmap node is never a path's first point), in a state drawn from a pool of
  **hand-over states**: the agent itself, in the same noise, flies ``pool_size`` pass-through
  hops of 4 m up to the planner's longest edge (at least 15 m; random directions as the
  training goals) from rest, and each state is taken
  at the control step the waypoint's 1 m radius is entered - what the executive hands over at
  a switch, including where inside the radius that happens (the rollout starts that far from
  the node: with the agent's climbing arcs, a start up to 1 m higher matters next to a
  ceiling). The incoming direction is uniform
  relative to the edge (any turn at a node), the pool is drawn from the seed alone.
* Arrivals: pass-through (within ``pass_radius`` 1 m, speed at most 3 m/s, swing under the
  bound) except where the goal is a delivery point (``deliveries``, or the ``finals`` given to
  ``reset``): there at rest (0.5 m, 0.3 m/s, 3 degrees, held 1 s).
* Margins (validation only, :class:`ValidationMargins`): a rollout counts as a success only
  if, besides the executive's rules, its swept vehicle kept ``clearance`` metres (0.5) from
  every building surface along the leg and it arrived within ``time_fraction`` (0.75) of the
  leg's time-out. Why: an edge is judged on 20 rollouts, and 20 of 20 admits edges that fail
  2% of the time (issue 11's report failures: a first leg whose climbing arc from rest came
  down onto a building 2.0% of the time, one whose climb into the ceiling crawled past its
  time-out 1.4% of the time, both 20 of 20 in validation). A margin turns those tails into
  misses the 20 rollouts do see. The clearance margin is waived within ``end_radius`` (1 m)
  of the query's own start and goal and ramps back beyond it (a query's end may lie closer
  to a wall than the margin). The executive's flights (:func:`flight_simulator`) keep the
  vehicle's own volume and the full time-out.
* Scene: every control step's swept vehicle (quadrotor, cable and load at their simulated,
  swung positions) is checked against the buildings and the altitude band by
  :class:`urban.rollout_checks.SweptVehicleCheck`; a contact or a band crossing is a violation
  (``collided`` / ``out_of_band`` say which). The simulator's own band (what the agent
  observes with ``obs_extras``) is set to the altitude band.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from cargo_prm.errors import InputError
from cargo_prm.keyed_noise import keyed_normal, keyed_uniform, splitmix64
from cargo_prm.rollout import PolicyRollout, check_rule
from cargo_prm.torch_policy import single_thread_torch  # noqa: F401 (the CLIs call it)
from urban.conditions import CRUISE_SPEED, GUST_STD, GUST_TAU, condition_task
from urban.dynamics import QuadLoadParams, hover_state
from urban.rollout_checks import DistanceMemo, SweptVehicleCheck
from urban.swingfree import SwingFreeSim, TaskConfig, Tasks

POOL_HOP = (4.0, 15.0)  # m, hops flown for the hand-over pool of 15 m edges (the least and
# the default most; a planner with longer edges flies hops up to its own max_distance)
MAX_EDGE = 60.0  # m, the longest edge the agent was validated on (issue 10's long-hops)
DEFAULT_RL_CONNECTION = 60.0  # m, PRM-RL's default connection distance (README, issue 11)
ESTIMATE_SPEED = 5.0  # m/s, an edge speed the agent was never seen to reach (the lazy
# estimate; the largest (length - 2 m) / time measured was 4.25 m/s in 2,000 hops of 4-60 m,
# tools/urban_edge_speed.py)
ESTIMATE_RADIUS = 2.0  # m, a leg's length it need not fly: a moving start up to 1 m from its
# node (inside the previous waypoint's radius) plus the 1 m pass-through radius
CLEARANCE_MARGIN = 0.5  # m a validation rollout keeps from the buildings, beyond the vehicle's
# own 0.5 m safety margin; TIME_FRACTION: of its leg's time-out it must arrive within. Both
# chosen on selection seed 10,260 (README "Why PRM-RL routes failed"): on 60 edges from rest
# and 60 in motion passing within 3 m of a building, 0.5 m cut the expected failures of the
# accepted edges from 0.16 to 0.01 and from 0.39 to 0.15 for 3 and 5 more edges refused; on 80
# first legs and 150 route edges, 0.75 cut the time-outs from 0.22 to 0 and from 0.57 to 0.13
# for 2 and 3 more refused
TIME_FRACTION = 0.75
END_RADIUS = 1.0  # m: the clearance margin is waived this close to the query's own start and
# goal and ramps back (1 m per m) beyond (:class:`ValidationMargins`)
VERSION = 4  # of the rollouts' rules, in the planner's fingerprint (a roadmap built by older
# rules is rebuilt, not reused)


class KeyedGenerator:
    """The part of :class:`numpy.random.Generator` the simulator uses (``normal``, ``uniform``,
    ``random``), with row ``i`` of every draw a function of ``keys[i]`` and of the draw's
    number since this object was made (SplitMix64 + Box-Muller,
    :mod:`cargo_prm.keyed_noise`). Every draw's first dimension is the batch."""

    def __init__(self, keys: np.ndarray) -> None:
        self.keys = np.asarray(keys, dtype=np.uint64).copy()
        self.counter = 0

    def _shape(self, size) -> tuple[int, ...]:
        shape = (size,) if np.ndim(size) == 0 else tuple(size)
        if not shape or shape[0] != len(self.keys):
            raise ValueError(f"keyed draws need the batch ({len(self.keys)}) first, got {shape}")
        return shape

    def _next(self) -> int:
        self.counter += 1
        return self.counter

    def random(self, size=None) -> np.ndarray:
        shape = self._shape(size)
        k = int(np.prod(shape[1:], dtype=np.int64))
        return keyed_uniform(self.keys, self._next(), k).reshape(shape)

    def uniform(self, low=0.0, high=1.0, size=None) -> np.ndarray:
        return low + (np.asarray(high) - low) * self.random(size)

    def normal(self, loc=0.0, scale=1.0, size=None) -> np.ndarray:
        shape = self._shape(size)
        k = int(np.prod(shape[1:], dtype=np.int64))
        return loc + scale * keyed_normal(self.keys, self._next(), k).reshape(shape)

    def select(self, keep: np.ndarray) -> None:
        self.keys = self.keys[keep]


@dataclass(frozen=True)
class RolloutConditions:
    """Conditions of edge rollouts and simulated flights (module docstring; SI units).

    Attributes:
        wind_max: steady wind's largest speed, m/s (drawn per flight).
        gust_std: gusts' stationary standard deviation, m/s (0: none).
        rest_share: share of rollouts (not from the mission's start) that start at rest (0: a
            roadmap node is never a path's first point, the query's start is).
        pool_size: hand-over states flown for the moving starts.
        time_limit: leg time-out of a leg of length 0, s.
        limit_speed: the leg time-out grows by one second per ``limit_speed`` metres of the
            leg's length (m/s): ``time_limit + length / limit_speed``, 30 s for 15 m, 60 s for
            60 m (the long-hops condition's limit).
        noisy: sensor and actuation noise and wind (False: none of them).
    """

    wind_max: float = 1.5
    gust_std: float = GUST_STD
    rest_share: float = 0.0
    pool_size: int = 256
    time_limit: float = 20.0
    limit_speed: float = 1.5
    noisy: bool = True

    def __post_init__(self) -> None:
        if not (np.isfinite(self.wind_max) and self.wind_max >= 0 and self.gust_std >= 0):
            raise InputError("wind and gust speeds must be 0 m/s or more")
        if not 0.0 <= self.rest_share <= 1.0:
            raise InputError(f"rest share must lie in [0, 1], got {self.rest_share}")
        if self.pool_size < 1 or not self.time_limit > 0 or not self.limit_speed > 0:
            raise InputError("the hand-over pool needs a state and the legs a time limit")

    def leg_limit(self, length: np.ndarray) -> np.ndarray:
        """Leg time-outs (s) of legs ``length`` (m) long (class docstring)."""
        return self.time_limit + np.asarray(length, dtype=float) / self.limit_speed

    def task(self, base: TaskConfig | None = None) -> TaskConfig:
        """The simulator's task: the evaluation's baseline with these winds, every goal
        pass-through unless told otherwise, the agent's observed band extras on. Its
        ``time_limit`` is that of the longest hop the training task knew (60 m);
        :class:`SlungLoadBatch` times each leg out by its own length instead."""
        task = condition_task("baseline", base=base)
        return replace(task, wind_max=self.wind_max, gust_std=self.gust_std, gust_tau=GUST_TAU,
                       time_limit=float(self.leg_limit(MAX_EDGE)), noisy=self.noisy,
                       cruise_speed=CRUISE_SPEED)


@dataclass(frozen=True)
class ValidationMargins:
    """What an edge's rollout must keep, beyond the executive's own rules, to count as a
    success (module docstring, "Margins"); SI units.

    Attributes:
        clearance: metres the swept vehicle (already grown by its safety margin) keeps from
            every building surface along the whole leg, its ends included (0: none; a node
            closer than that to a wall then has no edge: on the selection edges most failures
            near buildings came within 3 m of a leg's end).
        time_fraction: a rollout must arrive within this fraction of the leg's time-out.
        end_radius: metres around the query's own start (a flight from rest there) and goal
            (an arrival at rest there) inside which the margin is waived; beyond, it ramps
            back at 1 m per metre: a robot ``d`` metres from that end keeps
            ``min(clearance, max(0, d - end_radius))``. Why: a query's end is any free point,
            and one closer than the margin to a wall would otherwise refuse every edge to it
            (issue 11's report run: a goal 0.66 m beyond the vehicle's volume from a wall);
            the distance to the wall grows by up to 1 m per metre flown away from it, so a leg
            leaving such an end square to the wall meets the ramp. Roadmap edges (node to
            node) keep the full margin. 0: no waiver.
    """

    clearance: float = CLEARANCE_MARGIN
    time_fraction: float = TIME_FRACTION
    end_radius: float = END_RADIUS

    def __post_init__(self) -> None:
        if not (np.isfinite(self.clearance) and self.clearance >= 0):
            raise InputError(f"the clearance margin must be 0 m or more, got {self.clearance}")
        if not (np.isfinite(self.end_radius) and self.end_radius >= 0):
            raise InputError(f"the end radius must be 0 m or more, got {self.end_radius}")
        if not 0.0 < self.time_fraction <= 1.0:
            raise InputError(f"the time fraction must lie in (0, 1], got {self.time_fraction}")


NO_MARGINS = ValidationMargins(clearance=0.0, time_fraction=1.0, end_radius=0.0)


def handover_states(policy, conditions: RolloutConditions, params: QuadLoadParams,
                    seed: int, hop: tuple[float, float] = POOL_HOP) -> np.ndarray:
    """(pool_size, 15) states as ``policy`` hands them over at a pass-through waypoint (module
    docstring), the position relative to that waypoint (within its 1 m radius: where the
    executive switches), from seed ``seed`` alone. Hops that fail are
    flown again with fresh waypoints (at most 20 rounds)."""
    task = replace(conditions.task(), pass_fraction=1.0, min_distance=hop[0],
                   max_distance=hop[1], dwell=0.0,
                   time_limit=float(conditions.leg_limit(hop[1])))
    rng = np.random.default_rng([int(seed), 0x48414E44])
    n = conditions.pool_size
    out = np.empty((0, 15))
    for _ in range(20):
        m = n - len(out)
        if m <= 0:
            break
        sim = SwingFreeSim(m, params, task)
        tasks = sim.draw_tasks(m, rng)
        obs = sim.reset(np.zeros((m, 3)), tasks.goals, rng, tasks=tasks)
        done = np.zeros(m, dtype=bool)
        caught = np.full((m, 15), np.nan)
        while not done.all():
            actions = np.asarray(policy.act(obs), dtype=float)
            actions[done] = 0.0
            obs, _, ok, bad, trunc = sim.step(actions)
            new = ok & ~done
            caught[new] = sim.state[new]
            done |= ok | bad | trunc
        found = np.isfinite(caught[:, 0])
        got = caught[found]
        got[:, 0:3] -= tasks.goals[found]  # where the switch happened, from the waypoint
        out = np.concatenate([out, got])
    if len(out) < n:
        raise InputError(f"the agent reached only {len(out)} of {n} pass-through hand-over "
                         "waypoints in 20 rounds; it cannot fly chained legs")
    return out[:n]


def _select_wrapper(agent, keep: np.ndarray) -> None:
    """Keep the per-flight state of ``agent``'s chained-flight wrapper (``urban.chained``; the
    agent itself or behind a shield) for robots ``keep`` only, so that robots leaving the batch
    do not reset the others' (the wrapper re-sizes, forgetting everything, when the batch's
    size changes: a flight's commands would then depend on its batch)."""
    wrapper = getattr(agent, "wrapper", None)
    if wrapper is None:
        wrapper = getattr(getattr(agent, "policy", None), "wrapper", None)
    if wrapper is not None:
        wrapper.select(keep)


def _rows_in(points: np.ndarray, targets: np.ndarray | None) -> np.ndarray:
    """(B,) bool: rows of ``points`` (B, 3) equal (to 1 um) to a row of ``targets``."""
    if targets is None or len(targets) == 0 or len(points) == 0:
        return np.zeros(len(points), dtype=bool)
    d = np.abs(points[:, None, :] - np.asarray(targets, dtype=float)[None]).max(axis=2)
    return (d < 1e-6).any(axis=1)


class SlungLoadBatch:
    """B quadrotor-with-load flights for PRM-RL (module docstring).

    Args:
        batch: robots.
        check: the scene check of flown states (None: no scene, only the simulator's rules).
        params: the flown vehicle.
        conditions: wind, gusts, noise, starts.
        pool: (P, 15) hand-over states for moving starts (None: every start at rest).
        origins: (k, 3) points where flights start at rest (the mission's start).
        deliveries: (k, 3) points where arrivals are at rest (the delivery point).
        agent: the policy whose chained-flight wrapper state follows :meth:`select`.
        margins: the validation margins (:class:`ValidationMargins`) a rollout must keep to
            count as a success; None (the executive's flights): the vehicle's own volume and
            the leg's time-out only.
    """

    keyed_noise = True

    def __init__(self, batch: int, check: SweptVehicleCheck | None = None,
                 params: QuadLoadParams | None = None,
                 conditions: RolloutConditions | None = None, pool: np.ndarray | None = None,
                 origins: np.ndarray | None = None,
                 deliveries: np.ndarray | None = None, agent=None,
                 margins: ValidationMargins | None = None) -> None:
        self.margins = margins
        self.agent = agent  # whose chained-flight state follows select (None: none)
        self.params = params or QuadLoadParams()
        self.conditions = conditions or RolloutConditions()
        self.task = self.conditions.task()
        # legs time out by their length here (``limit``), not at the task's one limit
        self.sim = SwingFreeSim(batch, self.params, replace(self.task, time_limit=np.inf),
                                record_substeps=True)
        self.limit = np.full(batch, self.task.time_limit)
        self.check = check
        self.pool = pool
        self.origins = None if origins is None else np.atleast_2d(origins)
        self.deliveries = None if deliveries is None else np.atleast_2d(deliveries)
        self.clock = np.zeros(batch)
        self.finals: np.ndarray | None = None
        self.collided = np.zeros(batch, dtype=bool)
        self.out_of_band = np.zeros(batch, dtype=bool)
        self.started_free = np.ones(batch, dtype=bool)
        self.reward = np.zeros(batch)  # the swing-free task's reward of the last step
        self.near = np.zeros(batch, dtype=bool)  # inside the clearance margin (validation)
        self.ends = np.full((batch, 2, 3), np.nan)  # the query's start / goal a robot's leg
        # leaves from rest / arrives at rest at (NaN: none), where the margin is waived
        self.memo = DistanceMemo.empty(batch)  # the scene check's distance memo

    @property
    def batch(self) -> int:
        return self.sim.batch

    # ------------------------------------------------------------------ protocol
    def reset(self, starts: np.ndarray, goals: np.ndarray, rng: np.random.Generator | None,
              keys: np.ndarray | None = None, finals: np.ndarray | None = None) -> np.ndarray:
        """Start all B robots at ``starts`` (B, 3) towards ``goals`` (B, 3), scene ENU m.

        ``keys`` (B,) uint64: per-robot noise (else ``rng``, a shared generator). ``finals``
        (B, 3): each robot's delivery point (the executive's last waypoint); arrivals there are
        at rest, as at ``deliveries``."""
        starts = np.asarray(starts, dtype=float).reshape(-1, 3)
        goals = np.asarray(goals, dtype=float).reshape(-1, 3)
        b = len(starts)
        if b != self.sim.batch:
            raise ValueError(f"the simulator holds {self.sim.batch} robots, not {b}")
        if keys is not None:
            rng = KeyedGenerator(keys)
        elif rng is None:
            raise ValueError("reset needs keys or a generator")
        self.finals = None if finals is None else np.asarray(finals, float).reshape(-1, 3)
        states = hover_state(b)
        at_rest = _rows_in(starts, self.origins)
        choice = rng.random((b, 2))  # drawn for every robot: the streams stay aligned
        if self.pool is not None and len(self.pool):
            moving = (choice[:, 0] >= self.conditions.rest_share) & ~at_rest
            pick = np.minimum((choice[:, 1] * len(self.pool)).astype(np.int64),
                              len(self.pool) - 1)
            states[moving] = self.pool[pick[moving]]
        pass_through = ~self._delivery(goals, self.finals)
        self.ends = np.full((b, 2, 3), np.nan)
        self.ends[at_rest, 0] = starts[at_rest]
        self.ends[~pass_through, 1] = goals[~pass_through]
        tasks = Tasks(goals - starts, states, pass_through, *self._band(starts),
                      np.full(b, np.nan), np.full(b, np.nan))
        obs = self.sim.reset(starts, goals, rng, tasks=tasks)
        self.limit = self._leg_limit(np.linalg.norm(goals - starts, axis=1))
        self.clock = np.zeros(b)
        self.near = np.zeros(b, dtype=bool)
        self.collided = np.zeros(b, dtype=bool)
        self.out_of_band = np.zeros(b, dtype=bool)
        self.started_free = np.ones(b, dtype=bool)
        self.memo = DistanceMemo.empty(b)
        if self.check is not None:
            self.started_free = self.check.start_free(self.sim.state, self.sim.cable)
        return obs

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        obs, self.reward, success, violation, _ = self.sim.step(actions)
        truncated = (self.sim.t >= self.limit - 1e-9) & ~violation & ~success
        self.clock += self.task.control_dt
        if self.check is not None:
            free, in_band = self.check.step_free(self.sim.substeps, self.sim.cable,
                                                 self.memo) \
                if self.margins is None or self.margins.clearance <= 0 else self._step_clear()
            self.collided = ~free | ~self.started_free
            self.out_of_band = ~in_band
            self.started_free = np.ones(self.batch, dtype=bool)  # reported once
            bad = self.collided | self.out_of_band | self.near
            violation = violation | bad
            success = success & ~bad
            truncated = truncated & ~bad
        return obs, success | violation | truncated, success, violation

    def _step_clear(self) -> tuple[np.ndarray, np.ndarray]:
        """This step's ``(free, in_band)``; sets :attr:`near` where the swept vehicle came
        within the clearance margin of a surface without touching it."""
        free, clear, in_band = self.check.step_clear(
            self.sim.substeps, self.sim.cable, self.required_clearance(), self.memo)
        self.near = free & ~clear
        return free, in_band

    def required_clearance(self) -> np.ndarray:
        """(B,) metres each robot's swept vehicle keeps from the buildings in this step: the
        margin, ramped down near its leg's query start or goal (:class:`ValidationMargins`,
        ``end_radius``; the quadrotor's nearest sample of the step to that end counts)."""
        m = self.margins
        need = np.full(self.batch, m.clearance)
        has_end = np.isfinite(self.ends[:, :, 0])
        if m.end_radius > 0 and has_end.any():
            rows = np.flatnonzero(has_end.any(axis=1))
            quad = self.sim.substeps[:, rows, 0:3]  # (S, r, 3)
            gap = np.linalg.norm(quad[:, :, None, :] - self.ends[rows][None], axis=3)
            near = np.min(np.where(has_end[rows][None], gap, np.inf), axis=(0, 2))
            need[rows] = np.minimum(m.clearance, np.maximum(0.0, near - m.end_radius))
        return need

    def _leg_limit(self, length: np.ndarray) -> np.ndarray:
        """(n,) leg time-outs (s) of legs ``length`` (m) long: the conditions' limit, times the
        margins' ``time_fraction`` in validation."""
        f = 1.0 if self.margins is None else self.margins.time_fraction
        return f * self.conditions.leg_limit(length)

    def positions(self) -> np.ndarray:
        """(B, 3) quadrotor positions, scene ENU m."""
        return self.sim.state[:, 0:3].copy()

    def load_positions(self) -> np.ndarray:
        """(B, 3) load positions (swung), scene ENU m."""
        s = self.sim.state
        return s[:, 0:3] + self.sim.cable[:, None] * s[:, 6:9]

    def swing(self) -> np.ndarray:
        """(B,) swing angles now, radians."""
        return self.sim.residual_swing()

    def speed(self) -> np.ndarray:
        return np.linalg.norm(self.sim.state[:, 3:6], axis=1)

    def elapsed(self) -> np.ndarray:
        """(B,) seconds since reset (all legs)."""
        return self.clock.copy()

    def select(self, keep: np.ndarray) -> None:
        """Keep robots ``keep`` (indices or mask) in that order; the others leave the batch."""
        keep = np.flatnonzero(keep) if np.asarray(keep).dtype == bool else np.asarray(keep)
        sim = self.sim
        for name in ("state", "goal", "wind", "gust", "bias", "t", "prev_dist", "min_tension",
                     "max_swing", "pass_through", "ceiling", "floor", "m_load", "cable",
                     "since", "entry_swing", "band_violation", "swing_violation"):
            setattr(sim, name, getattr(sim, name)[keep])
        sim.substeps = sim.substeps[:, keep]
        sim.batch = len(keep)
        if isinstance(sim.rng, KeyedGenerator):
            sim.rng.select(keep)
        for name in ("clock", "collided", "out_of_band", "started_free", "limit", "reward",
                     "near", "ends"):
            setattr(self, name, getattr(self, name)[keep])
        if self.finals is not None:
            self.finals = self.finals[keep]
        self.memo.select(keep)
        _select_wrapper(self.agent, keep)

    def set_goals(self, index: np.ndarray, goals: np.ndarray) -> np.ndarray:
        """Robots ``index`` fly on to ``goals`` (n, 3) from where they are (the executive's
        switch): at rest where the goal is a delivery point, else pass-through; their leg
        time-out restarts. Returns the observations of all robots."""
        idx = np.asarray(index, dtype=np.int64)
        goals = np.asarray(goals, dtype=float).reshape(len(idx), 3)
        sim = self.sim
        sim.goal[idx] = goals
        finals = None if self.finals is None else self.finals[idx]
        sim.pass_through[idx] = ~self._delivery(goals, finals)
        self.ends[idx] = np.nan  # a leg from a switch: in motion, not from the query's start
        self.ends[idx[~sim.pass_through[idx]], 1] = goals[~sim.pass_through[idx]]
        sim.t[idx] = 0.0
        self.limit[idx] = self._leg_limit(np.linalg.norm(goals - sim.state[idx, 0:3], axis=1))
        sim.prev_dist[idx] = np.linalg.norm(goals - sim.state[idx, 0:3], axis=1)
        sim.since[idx] = np.nan
        sim.entry_swing[idx] = np.nan
        return sim.observe()

    # ------------------------------------------------------------------ helpers
    def _delivery(self, goals: np.ndarray, finals: np.ndarray | None) -> np.ndarray:
        """(n,) bool: ``goals`` (n, 3) that are delivery points (``deliveries``, or the row's
        own final waypoint in ``finals`` (n, 3))."""
        at = _rows_in(goals, self.deliveries)
        if finals is not None:
            at |= np.abs(goals - finals).max(axis=1) < 1e-6
        return at

    def _band(self, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The simulator's ceiling (quadrotor) and floor (load) relative to each start: the
        altitude band's top, and its bottom less the cable (the load hanging at the bottom)."""
        b = len(starts)
        if self.check is None:
            return np.full(b, np.inf), np.full(b, -np.inf)
        g = self.check.checker.scene.ground_z
        band = self.check.checker.band
        ceiling = g + band.max_height - starts[:, 2]
        floor = g + band.min_height - self.params.cable_length - starts[:, 2]
        return ceiling, floor


@dataclass(frozen=True)
class RLPlannerConfig:
    """Settings of the urban PRM-RL local planner.

    Attributes:
        n_rollouts: rollouts per candidate edge (N).
        threshold: minimum success rate (of its lower confidence bound where ``confidence``).
        confidence: one-sided Clopper-Pearson level; None = bare fraction (PRM-RL's rule).
        max_distance: longest edge offered to the agent, m (at most :data:`MAX_EDGE`, the
            range it was validated on; the hand-over pool flies hops up to it).
        seed: seed of the rollouts' noise and of the hand-over pool.
        max_batch: robots simulated at once.
        margins: what a rollout must keep to count as a success (:class:`ValidationMargins`;
            :data:`NO_MARGINS`: the executive's rules alone).
    """

    n_rollouts: int = 20
    threshold: float = 0.9
    confidence: float | None = None
    max_distance: float = DEFAULT_RL_CONNECTION
    seed: int = 0
    max_batch: int = 8192
    margins: ValidationMargins = ValidationMargins()

    def __post_init__(self) -> None:
        check_rule(self.n_rollouts, self.threshold, self.confidence)
        if not 0 < self.max_distance <= MAX_EDGE:
            raise InputError(f"the longest edge must be positive and at most {MAX_EDGE:g} m "
                             "(the agent's validated range)")


def load_agent(stem: str | Path | None = None, shield: bool = True):
    """The swing-free agent: the policy (``stem``, default the shipped one) behind its swing
    shield (``shield=False``: the network alone); ``name`` carries the digest of its weights and
    its JSON (which holds the wrapper's settings), so a roadmap validated by another agent or
    wrapper is not reused."""
    from urban.policy import DEFAULT_POLICY, TorchPolicy
    from urban.shield import SwingShield

    stem = Path(DEFAULT_POLICY if stem is None else stem)
    stem = stem.with_suffix("") if stem.suffix in (".pt", ".json") else stem
    policy = TorchPolicy.load(stem)
    # the weights and the JSON (the wrapper's settings are in it: they change how it flies)
    digest = hashlib.sha256(stem.with_suffix(".pt").read_bytes()
                            + stem.with_suffix(".json").read_bytes()).hexdigest()[:16]
    if not shield:
        policy.name = f"swingfree-net:{digest}"
        return policy
    agent = SwingShield(policy, QuadLoadParams(), condition_task("baseline"))
    agent.name = f"swingfree+shield:{digest}"
    return agent


class UrbanRollout(PolicyRollout):
    """:class:`cargo_prm.rollout.PolicyRollout` over :class:`SlungLoadBatch` in a scene (no
    point checks of its own: the simulator checks the swept vehicle). ``origins`` and
    ``deliveries`` (the query's start and goal) change only the edges that start or end there,
    so they are not part of the fingerprint."""

    def __init__(self, world, agent, config: RLPlannerConfig | None = None,
                 conditions: RolloutConditions | None = None, progress=None,
                 params: QuadLoadParams | None = None) -> None:
        c = config or RLPlannerConfig()
        self.conditions = conditions or RolloutConditions()
        self.params = params or QuadLoadParams()
        self.check = SweptVehicleCheck(world.checker)
        self.agent = agent
        self.margins = c.margins
        self.origins: np.ndarray | None = None
        self.deliveries: np.ndarray | None = None
        self._pool: np.ndarray | None = None
        super().__init__(world.space, world.checker, self._make_sim, agent,
                         n_rollouts=c.n_rollouts, threshold=c.threshold,
                         max_distance=c.max_distance, seed=c.seed, max_batch=c.max_batch,
                         name=f"urban-rollout-v{VERSION}|{agent.name}|{self.conditions}"
                         f"|{self.margins}",
                         confidence=c.confidence,
                         check_states=False, progress=progress)

    @property
    def pool(self) -> np.ndarray:
        """The hand-over states (flown once, on first use)."""
        if self._pool is None:
            hop = (POOL_HOP[0], max(POOL_HOP[1], self.max_distance))
            self._pool = handover_states(self.agent, self.conditions, self.params, self.seed,
                                         hop)
        return self._pool

    def _make_sim(self, batch: int) -> SlungLoadBatch:
        if hasattr(self.policy, "reset"):  # a new set of flights: the agent's per-flight state
            self.policy.reset()  # (its chained-flight wrapper's integral) starts afresh
        return SlungLoadBatch(batch, self.check, self.params, self.conditions, self.pool,
                              self.origins, self.deliveries, agent=self.policy,
                              margins=self.margins)

    def for_query(self, start: np.ndarray, goal: np.ndarray) -> UrbanRollout:
        """This planner with flights from ``start`` at rest and arrivals at ``goal`` at rest."""
        self.origins = np.asarray(start, dtype=float).reshape(1, 3)
        self.deliveries = np.asarray(goal, dtype=float).reshape(1, 3)
        return self


def flight_simulator(world, batch: int, conditions: RolloutConditions | None = None,
                     params: QuadLoadParams | None = None, agent=None) -> SlungLoadBatch:
    """A simulator for the executive: starts at rest (no hand-over pool), deliveries at rest
    (``finals`` given to ``reset``), every flown state checked in ``world``'s scene; ``agent``
    (the policy flying it): its chained-flight wrapper's per-flight state follows the batch
    when finished flights leave it."""
    return SlungLoadBatch(batch, SweptVehicleCheck(world.checker), params, conditions,
                          agent=agent)


def seed_keys(seed: int, n: int) -> np.ndarray:
    """(n,) uint64 noise keys of ``n`` simulated flights of seed ``seed``."""
    with np.errstate(over="ignore"):
        return splitmix64(np.uint64(int(seed) & 0xFFFFFFFFFFFFFFFF)
                          ^ splitmix64(np.arange(n, dtype=np.uint64)))


