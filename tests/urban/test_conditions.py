"""The chained-flight task distribution, its arrival rules, the evaluation conditions and the
declared seed sets."""

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from cargo_prm import InputError
from urban.conditions import CONDITIONS, condition_task, training_task
from urban.dynamics import QuadLoadParams, hover_state, step, swing_angle
from urban.seeds import REPORT_SEEDS, SELECTION_SEEDS, TRAINING_SEEDS, condition_seed, seed_kind
from urban.swingfree import OBS_EXTRA_DIM, SwingFreeSim, TaskConfig, Tasks, draw_start_states

QUIET = replace(TaskConfig(), noisy=False, obs_extras=True)


def test_baseline_draws_are_the_rest_to_rest_tasks():
    """The baseline's random stream is untouched: the goals are those of random_goals, every
    start is at rest, the load nominal, no band."""
    sim = SwingFreeSim(1, task=condition_task("baseline"))
    tasks = sim.draw_tasks(50, np.random.default_rng(3))
    assert np.array_equal(tasks.goals, sim.random_goals(50, np.random.default_rng(3)))
    assert np.array_equal(tasks.states, hover_state(50)) and not tasks.pass_through.any()
    assert np.isinf(tasks.ceiling).all() and np.isnan(tasks.load).all()


def test_moving_starts_stay_within_speed_swing_and_acceleration_bounds():
    task = condition_task("moving-start")
    params = QuadLoadParams()
    s = draw_start_states(4000, task, params, np.random.default_rng(0))
    speed = np.linalg.norm(s[:, 3:6], axis=1)
    assert speed.max() <= task.start_speed_max + 1e-9 and speed.max() > 0.95 * 3.0
    assert np.allclose(np.linalg.norm(s[:, 6:9], axis=1), 1.0)
    assert np.allclose(np.sum(s[:, 6:9] * s[:, 9:12], axis=1), 0.0, atol=1e-12)
    swing = swing_angle(s)
    assert swing.max() <= task.start_swing_max + 1e-9
    assert np.linalg.norm(s[:, 12:15], axis=1).max() <= task.start_acc_max + 1e-9
    # a small pendulum's amplitude: angle and rate / w0 together stay under the bound
    w0 = np.sqrt(params.m_total * params.g / (params.m_quad * params.cable_length))
    rate = np.linalg.norm(np.cross(s[:, 9:12], s[:, 6:9]), axis=1)
    assert np.sqrt(swing ** 2 + (rate / w0) ** 2).max() <= task.start_swing_max + 1e-6
    # and the load then swings with that amplitude (held pivot, still air, no command)
    hold = replace(params, coupled=False)
    few = s[:64].copy()
    few[:, 3:6] = few[:, 12:15] = 0.0
    amplitude = np.sqrt(swing_angle(few) ** 2 + (np.linalg.norm(
        np.cross(few[:, 9:12], few[:, 6:9]), axis=1) / np.sqrt(9.81 / 0.8)) ** 2)
    peak = swing_angle(few)
    for _ in range(400):
        few, _ = step(few, np.zeros((64, 3)), hold)
        peak = np.maximum(peak, swing_angle(few))
    assert np.allclose(peak, amplitude, atol=np.deg2rad(0.1))


def test_dwell_rule_counts_an_arrival_only_after_a_held_second():
    task = replace(QUIET, dwell=1.0)
    sim = SwingFreeSim(2, task=task)
    tasks = Tasks.at_rest(np.zeros((2, 3)))
    tasks.states[1, 0], tasks.states[1, 3] = 0.3, 0.25  # inside, drifting out within 0.8 s
    sim.reset(np.zeros((2, 3)), np.zeros((2, 3)), np.random.default_rng(0), tasks=tasks)
    first = None
    for k in range(40):
        _, _, ok, bad, _ = sim.step(np.zeros((2, 3)))
        assert not bad.any() and not ok[1]
        if ok[0] and first is None:
            first = k
    assert first == 20  # inside from t = 0.05 s on, held 1 s at t = 1.05 s (step 20)
    assert np.isclose(sim.arrival_time()[0], 0.05)  # arrival: when the held stay began
    no_dwell = SwingFreeSim(1, task=QUIET)
    no_dwell.reset(np.zeros((1, 3)), np.zeros((1, 3)), np.random.default_rng(0))
    assert no_dwell.step(np.zeros((1, 3)))[2][0]  # without the rule: the first instant counts


def test_pass_through_arrival_at_speed_and_its_flag_in_the_observation():
    sim = SwingFreeSim(3, task=replace(QUIET, dwell=1.0))
    goals = np.array([[0.4, 0, 0], [0.4, 0, 0], [0.4, 0, 0]])
    tasks = Tasks.at_rest(goals)
    tasks.pass_through[:] = [True, True, False]
    tasks.states[:, 3] = [2.5, 3.5, 2.5]  # m/s towards the waypoint: under, over the cruise
    obs = sim.reset(np.zeros((3, 3)), goals, np.random.default_rng(0), tasks=tasks)
    assert obs.shape == (3, OBS_EXTRA_DIM) and list(obs[:, 15]) == [1.0, 1.0, 0.0]
    _, _, ok, bad, _ = sim.step(np.zeros((3, 3)))
    assert list(ok) == [True, False, False] and not bad.any()


def test_ceiling_and_floor_are_observed_and_crossing_them_is_a_violation():
    sim = SwingFreeSim(2, task=QUIET)
    goals = np.array([[0.0, 0.0, 2.0], [0.0, 0.0, -2.0]])
    tasks = Tasks.at_rest(goals)
    tasks.ceiling[0] = 2.5  # the quadrotor's ceiling 0.5 m over the goal
    tasks.floor[1] = -2.0 - 0.8 - 0.5  # the load's floor 0.5 m under its rest at the goal
    obs = sim.reset(np.zeros((2, 3)), goals, np.random.default_rng(0), tasks=tasks)
    assert np.allclose(obs[:, 16:18], [[0.25, 1.0], [1.0, 0.25]], atol=1e-6)
    bad_seen = np.zeros(2, dtype=bool)
    for _ in range(60):  # full climb / full descent: both cross their limit
        _, _, _, bad, _ = sim.step(np.array([[0, 0, 1.0], [0, 0, -1.0]]))
        bad_seen |= bad
        if bad.any():
            assert sim.band_violation[bad].all()
    assert bad_seen.all()


def test_gusts_are_an_ornstein_uhlenbeck_process_of_the_stated_spread():
    task = condition_task("wind-gusts")
    sim = SwingFreeSim(4000, task=task)
    sim.reset(np.zeros((4000, 3)), np.ones((4000, 3)), np.random.default_rng(1))
    first = sim.gust.copy()
    for _ in range(10):  # 0.5 s
        sim.step(np.zeros((4000, 3)))
    std = sim.gust.std(axis=0)
    assert np.allclose(std, [0.75, 0.75, 0.375], rtol=0.06)
    corr = np.mean(first[:, 0] * sim.gust[:, 0]) / 0.75 ** 2
    assert abs(corr - np.exp(-0.5 / task.gust_tau)) < 0.05
    assert np.linalg.norm(sim.wind[:, :2], axis=1).max() <= 3.0


def test_per_flight_load_and_cable_fly_as_separate_scalar_simulations():
    task = replace(condition_task("heavy-load"), noisy=False)
    sim = SwingFreeSim(4, task=task)
    tasks = sim.draw_tasks(4, np.random.default_rng(5))
    assert np.all((tasks.load >= 0.2) & (tasks.load <= 0.6))
    assert np.all((tasks.cable >= 0.6) & (tasks.cable <= 1.5))
    sim.reset(np.zeros((4, 3)), tasks.goals, np.random.default_rng(0), tasks=tasks)
    actions = np.random.default_rng(6).uniform(-1, 1, (30, 4, 3))
    singles = []
    for i in range(4):
        one = SwingFreeSim(1, QuadLoadParams(m_load=tasks.load[i],
                                             cable_length=tasks.cable[i]), replace(task,
                                             load_range=None, cable_range=None))
        one.reset(np.zeros((1, 3)), tasks.goals[i:i + 1], np.random.default_rng(0))
        singles.append(one)
    for k in range(30):
        sim.step(actions[k])
        for i, one in enumerate(singles):
            one.step(actions[k, i:i + 1])
            assert np.allclose(sim.state[i], one.state[0], atol=1e-12)


def test_condition_presets_and_bad_names():
    tasks = {name: condition_task(name) for name in CONDITIONS}
    assert all(t.dwell == 1.0 and t.obs_extras for t in tasks.values())
    base = tasks["baseline"]
    assert (base.max_distance, base.wind_max, base.moving_fraction) == (15.0, 1.5, 0.0)
    assert tasks["long-hops"].max_distance == 60.0
    assert tasks["moving-start"].start_speed_max == tasks["moving-start"].cruise_speed
    assert tasks["moving-start"].start_swing_max < base.swing_bound
    assert tasks["wind-gusts"].wind_max == 3.0 and tasks["wind-gusts"].gust_std > 0
    assert tasks["heavy-load"].load_range == (0.2, 0.6)
    assert tasks["heavy-load"].cable_range == (0.6, 1.5)
    assert tasks["pass-through"].pass_fraction == 1.0
    assert tasks["near-limits"].near_limit_fraction == 1.0
    assert condition_task("baseline", wind=2.5).wind_max == 2.5
    mixed = training_task()
    assert mixed.max_distance == 60.0 and 0 < mixed.pass_fraction < 1
    with pytest.raises(InputError, match="unknown condition"):
        condition_task("hurricane")
    with pytest.raises(InputError, match="--wind"):
        condition_task("baseline", wind=-1.0)


def test_switch_states_are_those_an_executive_leaves_at_a_waypoint():
    from urban.evaluation import condition_tasks

    task = condition_task("moving-start")
    tasks = condition_tasks(24, task, QuadLoadParams(), seed=SELECTION_SEEDS.start)
    switched = tasks.states[:12]
    assert np.allclose(switched[:, 0:3], 0.0)  # relative to the vehicle where it switched
    speed = np.linalg.norm(switched[:, 3:6], axis=1)
    assert np.all(speed <= task.cruise_speed) and np.median(speed) > 0.1  # still moving
    assert np.all(swing_angle(switched) < task.swing_bound)


def test_report_seeds_are_disjoint_from_training_and_selection_seeds():
    sets = [set(TRAINING_SEEDS), set(SELECTION_SEEDS), set(REPORT_SEEDS)]
    assert not (sets[0] & sets[1]) and not (sets[0] & sets[2]) and not (sets[1] & sets[2])
    for i in range(len(CONDITIONS)):
        for kind in ("report", "selection"):
            seed = condition_seed(i, kind)
            assert seed_kind(seed) == kind and seed_kind(seed + 1) == kind
    # every seed the training script flies or selects on lies outside the report set
    sys.path.insert(0, "tools")
    try:
        import train_swingfree
    finally:
        sys.path.remove("tools")
    assert seed_kind(train_swingfree.SELECTION_SEED) == "selection"
    for seed in train_swingfree.training_seeds(train_swingfree.parse_args([])):
        assert seed_kind(seed) == "training", seed


def test_importing_urban_registers_the_gymnasium_env():
    code = ("import gymnasium, urban; assert 'cargo_prm/SwingFreeCargo-v0' in "
            "gymnasium.registry; import sys; assert 'urban.swingfree_env' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True)
