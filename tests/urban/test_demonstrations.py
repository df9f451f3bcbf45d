"""Demonstrations by the CasADi tracker: labels, flown actions, episode bookkeeping."""

from dataclasses import replace

import numpy as np

from urban.demonstrations import collect_demonstrations
from urban.swingfree import OBS_DIM, TaskConfig

TASK = replace(TaskConfig(), noisy=False, time_limit=4.0, terminate_on_success=False,
               terminate_on_violation=False)


def test_expert_flights_record_clean_labels_and_noisy_executed_actions():
    demos = collect_demonstrations(3, TASK, seed=0, action_noise=0.1)
    steps = int(round(TASK.time_limit / TASK.control_dt))
    assert demos.obs.shape == (steps, 3, OBS_DIM) and demos.transitions == steps * 3
    noise = demos.executed - demos.label
    assert 0.05 < noise.std() < 0.15  # the flown actions carry the noise, the labels do not
    assert np.all(np.abs(demos.executed) <= 1.0)
    assert np.allclose(demos.next_obs[:-1], demos.obs[1:])  # one continuous flight per task
    assert demos.truncated[-1].all() and not demos.truncated[:-1].any()
    assert not demos.terminal.any()
    # the tracker makes progress: the goal gets closer over the flight
    start, end = (np.linalg.norm(demos.obs[k, :, :3], axis=1) for k in (0, -1))
    assert np.all(end < start)


def test_student_flies_and_the_expert_labels_its_states():
    hover = np.zeros  # a student that never moves
    demos = collect_demonstrations(2, TASK, seed=1, action_noise=0.0,
                                   student=lambda obs: hover((len(obs), 3)))
    assert np.allclose(demos.executed, 0.0)
    assert np.abs(demos.label).max() > 0.1  # the expert would have flown
    flat = demos.flat()
    assert len(flat["obs"]) == demos.transitions and demos.success_rate == 0.0
