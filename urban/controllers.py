"""Controllers for swing-free flights, behind one ``act(obs_batch) -> actions`` interface.

Observations and actions are those of :mod:`urban.swingfree` (scaled; actions in [-1, 1] times
``a_max``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from urban.swingfree import POS_SCALE, VEL_SCALE


class Controller(Protocol):
    name: str

    def act(self, obs: np.ndarray) -> np.ndarray:
        """(B, 12) observations -> (B, 3) normalised commanded accelerations."""
        ...

    def reset(self, index: np.ndarray | None = None) -> None:
        """Forget per-flight state (for the robots in ``index``)."""
        ...


@dataclass
class PDController:
    """Naive PD position control towards the goal: fast, ignores the load, swings.

    a = kp * (goal - x) - kd * v, in m/s^2, then scaled by the task's ``action_scale``.
    """

    kp: float = 1.2
    kd: float = 1.8
    a_max: float = 2.0
    name: str = "pd"

    def act(self, obs: np.ndarray) -> np.ndarray:
        rel = obs[:, 0:3] * POS_SCALE
        vel = obs[:, 3:6] * VEL_SCALE
        return np.clip((self.kp * rel - self.kd * vel) / self.a_max, -1.0, 1.0)

    def reset(self, index=None) -> None:
        pass


class PolicyController:
    """A trained actor (an SB3 TD3/SAC policy) run deterministically on a batch."""

    def __init__(self, model, name: str = "rl"):
        self.model = model
        self.name = name

    def act(self, obs: np.ndarray) -> np.ndarray:
        actions, _ = self.model.predict(obs, deterministic=True)
        return np.asarray(actions, dtype=float)

    def reset(self, index=None) -> None:
        pass
