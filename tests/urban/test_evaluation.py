"""eval-controller's flights report their progress: control steps against the horizon (the
batch flies in lockstep), with the simulated time and the flights ended."""

import io

import numpy as np
import pytest

from cargo_prm.progress import Progress
from urban.controllers import PDController
from urban.dynamics import QuadLoadParams
from urban.evaluation import fly
from urban.swingfree import SwingFreeSim, TaskConfig


def test_progress_counts_steps_against_the_horizon():
    task, params = TaskConfig(), QuadLoadParams()
    offsets = SwingFreeSim(1, params, task).random_goals(4, np.random.default_rng(0))
    stream = io.StringIO()
    progress = Progress(stream=stream, interval_s=0.0, terminal=False)
    result = fly(PDController(a_max=task.action_scale), offsets, 1, task, params, progress)
    lines = stream.getvalue().splitlines()
    horizon = int(round(task.time_limit / task.control_dt))
    assert lines[-1].startswith("pd: flying: done, ") and " steps in " in lines[-1]
    assert "of 25 s, 4/4 flights ended" in lines[-1]
    steps = [int(line.split(": ")[2].split("/")[0]) for line in lines[:-1]]
    totals = {int(line.split("/")[1].split(" ")[0]) for line in lines[:-1]}
    assert totals == {horizon}  # the horizon, not the number of flights
    assert steps == sorted(steps) and 0 < steps[-1] <= horizon
    ended = [int(line.split(" flights ended")[0].rsplit(" ", 1)[1].split("/")[0])
             for line in lines]
    assert ended == sorted(ended) and ended[-1] == 4
    simulated = [float(line.split("simulated ")[1].split(" ")[0]) for line in lines[:-1]]
    assert simulated[-1] == pytest.approx(steps[-1] * task.control_dt, abs=0.051)
    assert len(result.success) == 4


def test_switch_states_refuse_a_time_limit_too_short_instead_of_looping():
    from dataclasses import replace

    from cargo_prm.errors import InputError
    from urban.conditions import condition_task
    from urban.evaluation import switch_states

    task = replace(condition_task("moving-start"), time_limit=0.5)
    with pytest.raises(InputError, match="longer time limit"):
        switch_states(3, task, QuadLoadParams(), np.random.default_rng(0))
    states = switch_states(2, condition_task("moving-start"), QuadLoadParams(),
                           np.random.default_rng(0), hop=(3.0, 4.0))
    assert states.shape == (2, 15) and np.linalg.norm(states[:, 3:6], axis=1).min() > 0.1
