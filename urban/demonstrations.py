"""Demonstrations of the swing-free task by the CasADi trajectory tracker, for starting the RL
policy from behaviour cloning and seeding its replay buffer (as in DDPGfD / SACfD).

The executed action is the expert's plus Gaussian noise while the recorded label is the
expert's clean action (DART, Laskey et al. 2017): the demonstrations then cover the states a
slightly imperfect student reaches, and show how the expert recovers from them. Given a
``student`` (DAgger, Ross et al. 2011) the student's actions are flown instead and the expert
labels the states the student itself visits.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from urban.swingfree import SwingFreeSim, TaskConfig


@dataclass
class Demonstrations:
    """Transitions of ``tasks`` flights, time-major: arrays of shape (T, tasks, ...).

    ``obs``/``next_obs`` observations, ``executed`` the actions flown (expert + noise, in
    [-1, 1]), ``label`` the expert's actions, ``reward`` the task reward of the executed step,
    ``terminal`` where the flight ended for good (slack cable), ``truncated`` where it was cut
    by the time limit, ``live`` the transitions that belong to a flight (False after it
    ended)."""

    obs: np.ndarray
    next_obs: np.ndarray
    executed: np.ndarray
    label: np.ndarray
    reward: np.ndarray
    terminal: np.ndarray
    truncated: np.ndarray
    live: np.ndarray
    success_rate: float

    @property
    def transitions(self) -> int:
        return int(self.live.sum())

    def flat(self) -> dict[str, np.ndarray]:
        """The live transitions as flat arrays (n, ...)."""
        keep = self.live
        return {k: getattr(self, k)[keep] for k in ("obs", "next_obs", "executed", "label",
                                                      "reward", "terminal", "truncated")}


def collect_demonstrations(tasks: int, task: TaskConfig, seed: int,
                           action_noise: float = 0.1, student=None,
                           swing_margin: float = 0.6,
                           descent_acc_max: float | None = None) -> Demonstrations:
    """Fly ``tasks`` random flights (one episode each, the whole ``task.time_limit``) with the
    CasADi tracker, or with ``student`` (``act(obs) -> actions``) labelled by the tracker;
    ``action_noise`` is the standard deviation of the executed-action noise in action units
    (1 = ``task.action_scale``); the tracker plans within ``swing_margin`` of the swing
    bound and, if ``descent_acc_max`` is given, accelerates downwards by at most that (m/s^2)."""
    from urban.trajopt import TrajectoryTracker

    sim = SwingFreeSim(tasks, task=task)
    rng = np.random.default_rng(seed)
    goals = sim.random_goals(tasks, rng)
    obs = sim.reset(np.zeros((tasks, 3)), goals, rng)
    expert = TrajectoryTracker(tasks, task=task, swing_margin=swing_margin,
                               descent_acc_max=descent_acc_max)
    expert.reset(np.arange(tasks), goals)
    steps = int(round(task.time_limit / task.control_dt))
    rows: dict[str, list] = {k: [] for k in ("obs", "next_obs", "executed", "label", "reward",
                                             "terminal", "truncated", "live")}
    alive = np.ones(tasks, dtype=bool)
    reached = np.zeros(tasks, dtype=bool)
    for _ in range(steps):
        label = expert.act(obs)
        flown = label if student is None else np.asarray(student(obs), dtype=float)
        executed = np.clip(flown + rng.normal(0.0, action_noise, label.shape), -1.0, 1.0)
        nxt, reward, success, violation, truncated = sim.step(executed)
        reached |= success & alive
        # transitions after a flight ended are not part of it
        for key, value in (("obs", obs), ("next_obs", nxt), ("executed", executed),
                           ("label", label), ("reward", np.where(alive, reward, 0.0)),
                           ("terminal", violation & alive), ("truncated", truncated & alive),
                           ("live", alive)):
            rows[key].append(np.asarray(value).copy())
        alive &= ~(violation | truncated)
        obs = nxt
        if not alive.any():
            break
    arrays = {k: np.stack(v) for k, v in rows.items()}
    arrays["reward"] = arrays["reward"].astype(np.float32)
    return Demonstrations(**arrays, success_rate=float(reached.mean()))


@dataclass
class ShieldCorrections:
    """States a policy visited flying alone, labelled with what its swing shield would have
    flown there: ``obs`` (n, 15), ``label`` (n, 3) in [-1, 1], ``intervened`` (n,) where the
    shield replaced the policy's command; and how the flights went."""

    obs: np.ndarray
    label: np.ndarray
    intervened: np.ndarray
    success_rate: float
    violations: int


def collect_shield_corrections(policy, tasks: int, task: TaskConfig, seed: int,
                               params=None, full_tasks: bool = False) -> ShieldCorrections:
    """DAgger with the swing shield as the expert: ``policy`` (``act(obs) -> actions``) flies
    ``tasks`` random flights alone (one episode each, ending as ``task`` says); every state it
    visits is labelled with the action of :class:`urban.shield.SwingShield` around it, which
    is the policy's own action except where the shield's forecast sees the bound coming.

    With ``full_tasks`` the flights are drawn from the whole of ``task``'s distribution
    (:func:`urban.evaluation.condition_tasks`: moving starts, a quarter of them from waypoint
    switches, pass-through goals, band limits, loads and cables), else rest-to-rest goals. A
    policy with a chained-flight wrapper (``policy.wrapper``, :mod:`urban.chained`) is flown
    whole; ``obs`` then holds what the wrapper shows its network (the first
    ``policy.meta['obs_dim']`` entries) and ``label`` the shield's action around the network
    there, before the wrapper's band guard."""
    from urban.dynamics import QuadLoadParams
    from urban.evaluation import condition_tasks
    from urban.shield import SwingShield

    params = params or QuadLoadParams()
    wrapper = getattr(policy, "wrapper", None)
    network = policy if wrapper is None else _Network(policy)
    shield = SwingShield(network, params, task)
    sim = SwingFreeSim(tasks, params, task)
    if full_tasks:
        drawn = condition_tasks(tasks, task, params, seed, switch_share=0.25)
        rng = np.random.default_rng(seed + 1)
        obs = sim.reset(np.zeros((tasks, 3)), drawn.goals, rng, tasks=drawn)
    else:
        rng = np.random.default_rng(seed)
        obs = sim.reset(np.zeros((tasks, 3)), sim.random_goals(tasks, rng), rng)
    if wrapper is not None:
        wrapper.reset()
    width = int(getattr(policy, "meta", {}).get("obs_dim", obs.shape[1]))
    done = np.zeros(tasks, dtype=bool)
    reached = np.zeros(tasks, dtype=bool)
    bad = np.zeros(tasks, dtype=bool)
    rows: dict[str, list] = {"obs": [], "label": [], "intervened": []}
    while not done.all():
        shown = obs if wrapper is None else wrapper.observe(obs)
        # the shield forecasts from the measured state (the shown goal does not enter it)
        label = shield.act(shown)
        flown = shield.last_policy_actions.copy()  # what the policy alone flies
        if wrapper is not None:
            flown = wrapper.guard(obs, flown)
        live = ~done
        rows["obs"].append(shown[live, :width])
        rows["label"].append(label[live])
        rows["intervened"].append(shield.last_interventions[live])
        flown[done] = 0.0
        obs, _, success, violation, truncated = sim.step(flown)
        reached |= success & live
        bad |= violation & live
        done |= success | violation | truncated
    arrays = {k: np.concatenate(v) for k, v in rows.items()}
    return ShieldCorrections(**arrays, success_rate=float(reached.mean()),
                             violations=int(bad.sum()))


class _Network:
    """A wrapped :class:`urban.policy.TorchPolicy`'s network alone, on the shown observation."""

    def __init__(self, policy):
        self.policy = policy

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.policy.network_act(obs)
