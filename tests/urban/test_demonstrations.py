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


def test_shield_corrections_on_the_chained_task_through_the_wrapper():
    """Chained-flight distillation data: the whole task distribution is flown (moving starts,
    long hops), the network's inputs are what the wrapper showed it (goals no farther than its
    carrot, the first 15 entries), and the labels are the shield's actions in range."""
    from urban.chained import ChainedConfig, ChainedFlight
    from urban.conditions import training_task
    from urban.demonstrations import collect_shield_corrections
    from urban.policy import TorchPolicy
    from urban.swingfree import POS_SCALE

    network = TorchPolicy.load()
    policy = TorchPolicy(network.actor, network.meta,
                         wrapper=ChainedFlight(ChainedConfig(carrot=15.0)))
    # (switch states need the time to reach their 5-20 m waypoints: 15 s, not less)
    task = replace(training_task(), time_limit=15.0)
    data = collect_shield_corrections(policy, 8, task, seed=7, full_tasks=True)
    assert data.obs.shape[1] == OBS_DIM and len(data.obs) == len(data.label) > 8
    assert np.linalg.norm(data.obs[:, :3], axis=1).max() * POS_SCALE <= 15.0 + 1e-3
    first = data.obs[:8]  # the first step of every flight: some start in motion
    assert np.linalg.norm(first[:, 3:6], axis=1).max() > 0.05
    assert np.all(np.abs(data.label) <= 1.0)
    assert data.intervened.dtype == bool
