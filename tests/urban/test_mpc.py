"""The CasADi minimum-time reference with the full swing bound."""

from dataclasses import replace

import numpy as np

from urban.conditions import condition_task
from urban.dynamics import QuadLoadParams
from urban.mpc import MinTimePlanner, reference_times
from urban.swingfree import Tasks


def _swing(x: np.ndarray) -> np.ndarray:
    q = x[:, 6:9] / np.linalg.norm(x[:, 6:9], axis=1, keepdims=True)
    return np.arccos(np.clip(-q[:, 2], -1, 1))


def test_full_bound_plan_is_faster_than_the_trackers_and_keeps_every_constraint():
    from urban.trajopt import SwingFreeOptimizer

    task = condition_task("baseline")
    planner = MinTimePlanner(QuadLoadParams(), task, intervals=30)
    offset = np.array([8.0, 3.0, -1.0])
    x0 = np.zeros(15)
    x0[8], x0[0:3] = -1.0, -offset
    rest = planner.solve(x0)
    assert rest.success
    assert np.degrees(_swing(rest.x).max()) <= 10.0 + 1e-3
    assert np.degrees(_swing(rest.x).max()) > 7.0  # it uses the bound, not 60% of it
    assert np.abs(rest.u).max() <= task.action_scale + 1e-6
    assert np.allclose(rest.x[-1, 0:6], 0.0, atol=1e-6)
    margin = SwingFreeOptimizer(replace(QuadLoadParams(), a_max=2.0), task.swing_bound).solve(
        offset)
    assert rest.duration < margin.duration
    passing = planner.solve(x0, pass_through=True)
    assert passing.success and passing.duration < rest.duration
    assert np.linalg.norm(passing.x[-1, 0:3]) <= 0.7 * task.pass_radius + 1e-6
    assert np.linalg.norm(passing.x[-1, 3:6]) <= task.cruise_speed + 1e-6


def test_reference_respects_the_ceiling_and_skips_moving_starts():
    task = condition_task("near-limits")
    tasks = Tasks.at_rest(np.array([[6.0, 0.0, 2.0], [6.0, 0.0, 2.0], [6.0, 0.0, 2.0]]))
    tasks.ceiling[1] = 2.5  # 0.5 m over the goal: the climb may not overshoot
    tasks.states[2, 3] = 1.0  # moving: no reference
    ref = reference_times(tasks, task, QuadLoadParams(), intervals=30)
    assert np.isfinite(ref[:2]).all() and np.isnan(ref[2])
    assert ref[1] >= ref[0] - 1e-6
