"""A hand-written go-to-goal controller for the diff-drive observation (tests only): turn in
place towards the goal, then drive at full speed while steering. Blind to obstacles."""

import numpy as np


class GoToGoal:
    def act(self, obs):
        beta = np.arctan2(obs[:, 2], obs[:, 1])
        steer = np.clip(3.0 * beta, -1.0, 1.0)
        forward = np.where(np.abs(beta) < 0.3, 1.0, -1.0)
        return np.column_stack([forward, steer])
