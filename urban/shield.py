"""A predictive swing shield: a margin-backed safety filter of the learned policy against the
load-displacement bound. It gives no guarantee.

Each control step the shield asks, for every robot, whether the load would stay under
``threshold`` (7.5 degrees, a margin under the task's 10-degree bound) if the policy's command
were flown for one control period and a swing-damping recovery law took over after it for
``horizon`` seconds (the nominal model in still air, from the state the observation describes).
Where the answer is yes, the policy's command passes unchanged. Where it is no, the shield flies
the first of a short list of blends from the policy's command towards the recovery command
whose forecast stays under the threshold, or the recovery command itself when none does. It is
a shield in the sense of Alshiekh et al. ("Safe reinforcement learning via shielding", AAAI
2018) and built like a predictive safety filter (Wabersich and Zeilinger, Automatica 2021), but
it lacks what makes such a filter safe: the forecast knows neither the wind, the gusts, the
actuation noise and bias nor the load and cable of the flight (no disturbance bound), its
horizon ends after 1 s in no terminal invariant set, the state it starts from is the noisy
measured one, and the recovery command it falls back on is flown whether or not its own
forecast stays under the threshold. So the recursive argument does not hold, and what keeps the
bound is the 2.5-degree margin between threshold and bound.

Measured (``cargo-prm urban eval-controller --condition all --controller rl``, 1,000
report-seed tasks per condition, ``stats()``), around the policy retrained for chained flight:
over the seven conditions no swing-bound violation in 7,000 flights; the shield replaced 692
of 2.96 million commands (0.33% from moving starts, at most 0.01% elsewhere); in 75-100% of
the replaced steps (per condition) none of its blends was forecast under the threshold, and in
most not even the recovery command's forecast was (95% of the 634 from moving starts): there
the bound was kept by the margin alone. (Around the previous policy, trained from rest only:
5.1% of the commands replaced from moving starts, 17.9% on 15-60 m hops, 74-91% of them with
no blend under the threshold.)
It does not know the altitude band either: the policy's chained-flight wrapper
(:mod:`urban.chained`) guards it, the shield does not.

The recovery law (:func:`recovery_command`) is pure swing damping: the quadrotor accelerates
after a load that swings away from it (a crane operator's move) and gravity restores the
pendulum; vertically it keeps a climb but never accelerates downwards, since falling slackens
the pendulum and a climb stiffens it; each axis stays within the policy's action range, as in
the forecast. (Holding the current cable angle's equilibrium instead, or part of it, was
measured to let the swing grow through the acceleration lag.) The forecast is one compiled
loop (:func:`urban.dynamics_jit.forecast_swing`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from urban.dynamics import QuadLoadParams
from urban.dynamics_jit import forecast_swing, pack
from urban.swingfree import TaskConfig, state_from_observation


@dataclass(frozen=True)
class ShieldConfig:
    """Shield settings (angles in radians, times in seconds)."""

    threshold: float = np.deg2rad(7.5)  # forecast swing that triggers the shield
    horizon: float = 1.0  # recovery flown after the command: about half the pendulum's period
    predict_dt: float = 0.025  # RK4 step of the forecast (two per 0.05 s control period)
    damping: float = 5.0  # 1/s, recovery gain on the load's velocity relative to the quadrotor
    blends: tuple[float, ...] = (0.75, 0.5, 0.25)  # shares of the policy's command to try


@dataclass
class SwingShield:
    """``act(obs (B, 15)) -> actions (B, 3)`` in [-1, 1]: ``policy``'s actions, filtered."""

    policy: object
    params: QuadLoadParams = field(default_factory=QuadLoadParams)
    task: TaskConfig = field(default_factory=TaskConfig)
    config: ShieldConfig = field(default_factory=ShieldConfig)
    name: str = "rl"
    steps: int = 0  # robot-steps seen
    interventions: int = 0  # robot-steps whose command the shield replaced
    fallbacks: int = 0  # of those: no blend was forecast under the threshold (recovery flown)
    unverified: int = 0  # of those: the recovery's own forecast was not under it either
    last_interventions: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    last_policy_actions: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        c = self.config
        self._packed = pack(self.params)
        self._n_hold = max(1, int(round(self.task.control_dt / c.predict_dt)))
        self._n_steps = self._n_hold + max(1, int(round(c.horizon / c.predict_dt)))

    @property
    def meta(self) -> dict:
        return getattr(self.policy, "meta", {})

    def forecast(self, states: np.ndarray, commands: np.ndarray,
                 stop_above: float = np.inf) -> np.ndarray:
        """(N,) largest swing (radians) of each (N, 15) state when its (N, 3) command (m/s^2,
        ENU) is flown for one control period and the recovery law for the rest (cut short
        once past ``stop_above``: see :func:`urban.dynamics_jit.forecast_swing`)."""
        c = self.config
        return forecast_swing(states, commands, self._packed, c.predict_dt, self._n_hold,
                              self._n_steps, c.damping, self.task.action_scale, stop_above)

    def act(self, obs: np.ndarray) -> np.ndarray:
        scale, limit = self.task.action_scale, self.config.threshold
        self.last_policy_actions = np.asarray(self.policy.act(obs), dtype=float)
        command = self.last_policy_actions * scale
        state = state_from_observation(obs)
        risky = np.flatnonzero(self.forecast(state, command, limit) > limit)
        self.steps += len(command)
        self.last_interventions = np.zeros(len(command), dtype=bool)
        self.last_interventions[risky] = True
        if risky.size:
            command[risky] = self._safest(state[risky], command[risky], limit)
            self.interventions += risky.size
        return np.clip(command / scale, -1.0, 1.0)

    def _safest(self, state: np.ndarray, command: np.ndarray, limit: float) -> np.ndarray:
        """The first blend towards the recovery command (most of the policy's command first)
        whose forecast stays under ``limit``; the recovery command where none does. Blends
        are tried in order, each only for the robots still without a safe one."""
        scale = self.task.action_scale
        recovery = recovery_command(state, command[:, 2], self.params, self.config.damping,
                                    scale)
        chosen = recovery.copy()
        open_ = np.arange(len(state))
        for keep in self.config.blends:
            blend = recovery[open_] + keep * (command[open_] - recovery[open_])
            safe = self.forecast(state[open_], blend, limit) <= limit
            chosen[open_[safe]] = blend[safe]
            open_ = open_[~safe]
            if not open_.size:
                break
        if open_.size:  # flown on the margin alone: counted, and the recovery's forecast too
            self.fallbacks += open_.size
            self.unverified += int(np.sum(self.forecast(state[open_], recovery[open_])
                                          > limit))
        return chosen

    def stats(self) -> dict:
        """Counts since the shield was made: robot-steps, interventions, and of those the
        fallbacks (no candidate forecast under the threshold) and the unverified ones (not
        even the recovery command's forecast under it)."""
        return {"steps": self.steps, "interventions": self.interventions,
                "fallbacks": self.fallbacks, "unverified": self.unverified,
                "fallback_share": self.fallbacks / max(self.interventions, 1),
                "unverified_share": self.unverified / max(self.interventions, 1)}

    def reset(self, *args, **kwargs) -> None:
        if hasattr(self.policy, "reset"):
            self.policy.reset()


def recovery_command(state: np.ndarray, climb: np.ndarray, params: QuadLoadParams,
                     damping: float, limit: float = np.inf) -> np.ndarray:
    """(B, 3) swing-damping accelerations (m/s^2, ENU) for (B, 15) states: horizontally
    ``damping`` (1/s) times the load's velocity relative to the quadrotor (the quadrotor
    follows a load that swings away, and the pendulum's own gravity restores it); vertically
    ``climb`` (B,) where positive, else zero; each axis clipped to +-``limit`` m/s^2. The
    compiled forecast flies the same law."""
    q_dot = np.cross(state[:, 9:12], state[:, 6:9])
    out = np.empty((len(state), 3))
    out[:, 0:2] = damping * params.cable_length * q_dot[:, 0:2]
    out[:, 2] = np.maximum(climb, 0.0)
    return np.clip(out, -limit, limit)
