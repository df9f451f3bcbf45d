"""The receding-horizon linear MPC: its model against the nonlinear dynamics (the small-angle
approximation), one warm-started QP per flight and control step, and closed-loop flights from
moving, swinging starts, at rest and past a ceiling, in the nonlinear simulator."""

from dataclasses import replace

import numpy as np
import pytest

from urban.conditions import condition_task
from urban.dynamics import QuadLoadParams, step, swing_angle
from urban.evaluation import fly
from urban.linear_mpc import NZ, LinearMPC, full_state, linear_model, reduced_state
from urban.swingfree import build_observation, draw_start_states


def test_reduced_coordinates_round_trip_through_the_observation():
    rng = np.random.default_rng(0)
    task = condition_task("moving-start")
    states = draw_start_states(8, task, QuadLoadParams(), rng)
    states[:, 0:3] = rng.normal(size=(8, 3))
    z = reduced_state(build_observation(states, np.zeros((8, 3))))
    assert np.allclose(full_state(z), states, atol=1e-12)


def test_linear_model_has_the_coupled_pendulum_and_the_lag():
    p = QuadLoadParams()
    a, b, _ = linear_model(p, 0.1)
    freqs = np.abs(np.angle(np.linalg.eigvals(a))) / 0.1  # rad/s of the discrete modes
    w0 = np.sqrt(p.m_total * p.g / (p.m_quad * p.cable_length))
    assert np.isclose(freqs.max(), w0, rtol=1e-4)
    assert np.isclose(a[10, 10], np.exp(-0.1 / p.tau), rtol=1e-6)  # the lag, per axis
    assert b[10, 0] == pytest.approx(1 - np.exp(-0.1 / p.tau), rel=1e-6)


def test_small_angle_model_predicts_the_nonlinear_flight_near_the_bound():
    """From 2.5 m/s with the load swinging at 8 degrees, a 1 s braking command that swings it
    past 10 degrees: the linear prediction of the cable's horizontal components stays within
    0.75 degrees of the nonlinear model (measured 0.58), the position within 2 cm."""
    p = QuadLoadParams()
    angle = np.deg2rad(8.0)
    s = np.zeros((1, 15))
    s[0, 3] = 2.5
    s[0, 6:9] = [np.sin(angle), 0.0, -np.cos(angle)]
    u = np.array([[-1.5, 0.5, 0.3]])
    a, b, _ = linear_model(p, 0.05)
    z = reduced_state(build_observation(s, np.zeros((1, 3))))[0]
    worst, peak = 0.0, 0.0
    for _ in range(20):
        for _ in range(10):
            s, _ = step(s, u, p, 0.005)
        z = a @ z + b @ u[0]
        truth = reduced_state(build_observation(s, np.zeros((1, 3))))[0]
        worst = max(worst, float(np.abs(z[6:8] - truth[6:8]).max()))
        peak = max(peak, float(swing_angle(s)[0]))
    assert np.degrees(peak) > 10.0
    assert np.degrees(worst) < 0.75
    assert np.abs(z[0:3] - truth[0:3]).max() < 0.02


def test_one_warm_started_qp_per_flight_and_step_and_the_shift():
    task = condition_task("baseline")
    mpc = LinearMPC(QuadLoadParams(), task)
    x = np.arange(mpc.nvar, dtype=float)
    shifted = mpc._shifted(x)
    n = mpc.config.horizon
    assert np.array_equal(shifted[:NZ * (n - 1)], x[NZ:NZ * n])  # z_2.. becomes z_1..
    assert np.array_equal(shifted[NZ * (n - 1):NZ * n], x[NZ * (n - 1):NZ * n])
    obs = build_observation(np.tile(full_state(np.zeros((1, NZ))), (3, 1)),
                            np.array([[5.0, 0, 0], [0, -4.0, 0], [1.0, 1.0, 1.0]]))
    obs = np.c_[obs, np.zeros((3, 1)), np.ones((3, 2))]  # at-rest goals, no band
    mpc.live = np.array([True, False, True])
    first = mpc.act(obs)
    assert mpc.stats()["solves"] == 2 and np.all(first[1] == 0.0)  # ended flights: no solve
    assert first[0, 0] > 0.2 and first[1, 1] == 0.0 and first[2, 2] > 0.0
    mpc.act(obs)
    assert mpc.stats()["solves"] == 4 and mpc.stats()["statuses"].get("solved", 0) >= 3


def _flights(condition, n, seed, noisy=False, **task_changes):
    params = QuadLoadParams()
    task = replace(condition_task(condition), noisy=noisy, **task_changes)
    from urban.evaluation import condition_tasks

    tasks = condition_tasks(n, task, params, seed)
    return fly(LinearMPC(params, task), tasks, seed + 1, task, params), tasks


def test_mpc_flies_moving_swinging_starts_to_rest_within_the_bound():
    res, tasks = _flights("moving-start", 3, 3, noisy=True)
    assert np.linalg.norm(tasks.states[:, 3:6], axis=1).max() > 0.5  # they do start moving
    assert res.success.all() and not res.violation.any()
    assert np.degrees(res.max_swing.max()) < 10.0
    assert res.shield_stats["solves"] > 0 and res.solve_s > 0


def test_mpc_keeps_under_a_ceiling_and_passes_through_waypoints():
    res, tasks = _flights("near-limits", 3, 5, noisy=True)
    assert np.isfinite(tasks.ceiling).any() or np.isfinite(tasks.floor).any()
    assert res.success.all() and not res.band_violation.any()
    res, tasks = _flights("pass-through", 2, 7)
    assert tasks.pass_through.all() and res.success.all()
