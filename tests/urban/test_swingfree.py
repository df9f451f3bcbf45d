"""Swing-free task: gymnasium env, batched VecEnv, controllers and policy files."""

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from cargo_prm import InputError
from tests.sitl_helpers import free_port
from urban.controllers import PDController
from urban.dynamics import QuadLoadParams
from urban.evaluation import fly
from urban.swingfree import OBS_DIM, SwingFreeSim, TaskConfig
from urban.swingfree_env import ENV_ID, SwingFreeCargoEnv, SwingFreeVecEnv

QUIET = replace(TaskConfig(), noisy=False)


def test_env_is_registered_and_passes_the_checker():
    env = gym.make(ENV_ID)
    check_env(env.unwrapped, skip_render_check=True)
    obs, _ = env.reset(seed=3, options={"goal": [4.0, 0.0, 0.0]})
    assert obs.shape == (OBS_DIM,) and np.allclose(obs[:3], [0.4, 0.0, 0.0], atol=0.01)
    assert np.allclose(obs[12:15], 0.0, atol=0.1)  # at rest: no achieved acceleration
    assert isinstance(env.unwrapped, SwingFreeCargoEnv)


def test_vecenv_resets_finished_flights_and_keeps_terminal_obs():
    env = SwingFreeVecEnv(8, seed=0)
    obs = env.reset()
    pd = PDController()
    seen = 0
    for _ in range(200):
        obs, reward, done, infos = env.step(pd.act(obs))
        for i in np.flatnonzero(done):
            assert "terminal_observation" in infos[i]
            assert infos[i]["violation"] or infos[i]["is_success"] or \
                infos[i]["TimeLimit.truncated"]
            seen += 1
    assert seen > 0 and obs.shape == (8, OBS_DIM) and reward.dtype == np.float32


def test_batched_simulator_equals_one_at_a_time():
    rng = np.random.default_rng(0)
    goals = SwingFreeSim(1, task=QUIET).random_goals(5, rng)
    actions = rng.uniform(-1, 1, (40, 5, 3))
    batch = SwingFreeSim(5, task=QUIET)
    batch.reset(np.zeros((5, 3)), goals, rng)
    singles = [SwingFreeSim(1, task=QUIET) for _ in range(5)]
    for i, sim in enumerate(singles):
        sim.reset(np.zeros((1, 3)), goals[i:i + 1], rng)
    for k in range(40):
        ob, rb, *_ = batch.step(actions[k])
        for i, sim in enumerate(singles):
            o1, r1, *_ = sim.step(actions[k, i:i + 1])
            assert np.allclose(ob[i], o1[0], atol=1e-6) and np.isclose(rb[i], r1[0], atol=1e-5)


def test_naive_pd_swings_past_the_bound_and_optimal_tracker_does_not():
    from urban.trajopt import TrajectoryTracker

    offsets = np.array([[8.0, 0.0, 0.0], [-4.0, 6.0, 1.0], [0.0, -10.0, -1.0]])
    pd = fly(PDController(), offsets, 0, QUIET, QuadLoadParams())
    assert pd.violation.all()
    tracker = TrajectoryTracker(3, task=QUIET)
    mpc = fly(tracker, offsets, 0, QUIET, QuadLoadParams())
    assert mpc.success.all() and not mpc.violation.any()
    assert np.degrees(mpc.max_swing.max()) < 10.0
    optimum = np.array([t.duration for t in tracker.trajectories])
    assert np.all(mpc.time_to_goal < 1.6 * optimum + 1.0)


def test_policy_export_round_trip_without_pickle(tmp_path):
    import torch
    from stable_baselines3 import SAC

    from urban.policy import TorchPolicy, export_sb3_actor

    model = SAC("MlpPolicy", SwingFreeVecEnv(2), policy_kwargs=dict(net_arch=[32, 32]),
                learning_starts=0, device="cpu")
    actor = export_sb3_actor(model, [32, 32])
    torch.save(actor.state_dict(), tmp_path / "p.pt")
    (tmp_path / "p.json").write_text(f'{{"obs_dim": {OBS_DIM}, "act_dim": 3, '
                                     '"hidden": [32, 32]}')
    policy = TorchPolicy.load(tmp_path / "p")
    obs = np.random.default_rng(0).normal(size=(16, OBS_DIM)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    assert np.allclose(policy.act(obs), expected, atol=1e-5)
    (tmp_path / "p.pt").write_bytes(b"not a torch file")
    with pytest.raises(InputError):
        TorchPolicy.load(tmp_path / "p")
    with pytest.raises(InputError):
        TorchPolicy.load(tmp_path / "missing")


def test_policy_card_brings_its_chained_flight_wrapper_and_a_bad_one_is_refused(tmp_path):
    import json

    import torch

    from urban.chained import ChainedConfig
    from urban.policy import TorchPolicy, build_actor

    actor = build_actor(OBS_DIM, 3, [8])
    torch.save(actor.state_dict(), tmp_path / "p.pt")
    meta = {"obs_dim": OBS_DIM, "act_dim": 3, "hidden": [8],
            "chained": ChainedConfig(carrot=12.0).to_dict()}
    (tmp_path / "p.json").write_text(json.dumps(meta))
    policy = TorchPolicy.load(tmp_path / "p")
    assert policy.wrapper.config == ChainedConfig(carrot=12.0)
    far = np.zeros((1, OBS_DIM), dtype=np.float32)
    far[0, 0] = 4.0  # 40 m ahead: the network is shown the carrot, 12 m ahead
    shown = far.copy()
    shown[0, 0] = 1.2
    assert np.allclose(policy.act(far), TorchPolicy(actor, {}).act(shown), atol=1e-6)
    meta["chained"] = {"carot": 3.0}
    (tmp_path / "p.json").write_text(json.dumps(meta))
    with pytest.raises(InputError, match="unreadable"):
        TorchPolicy.load(tmp_path / "p")


def test_observation_carries_the_achieved_acceleration_and_old_policies_read_their_part():
    from urban.dynamics import ACC
    from urban.policy import TorchPolicy, build_actor

    sim = SwingFreeSim(2, task=QUIET)
    sim.reset(np.zeros((2, 3)), np.array([[5.0, 0, 0], [0, 5.0, 0]]), np.random.default_rng(0))
    for _ in range(20):
        obs, *_ = sim.step(np.array([[1.0, 0, 0], [0, -0.5, 0]]))
    assert np.allclose(obs[:, 12:15] * 2.0, sim.state[:, ACC], atol=1e-5)
    assert obs[0, 12] * 2.0 > 1.9 and obs[1, 13] * 2.0 < -0.9  # lag settled towards 2, -1
    actor = build_actor(12, 3, [8])
    short = TorchPolicy(actor, {"obs_dim": 12})
    assert np.allclose(short.act(obs), TorchPolicy(actor, {}).act(obs[:, :12]))


def test_load_model_against_udaan_when_installed():
    """Cross-check the equations against udaan's point-mass slung-load model (optional)."""
    udaan_model = pytest.importorskip("udaan.models.base.pointmass_suspended_payload")
    from urban.dynamics import derivatives, hover_state

    p = QuadLoadParams()
    try:
        ref = udaan_model.PointmassSuspendedPayload()
        ref.mQ, ref.mL, ref.cable_length = p.m_quad, p.m_load, p.cable_length
        ref.sim_timestep = 1e-7
        q = np.array([np.sin(0.3), 0.0, -np.cos(0.3)])
        om = np.array([0.0, 0.7, 0.0])
        ref.reset(payload_position=p.cable_length * q, payload_velocity=np.zeros(3),
                  cable_attitude=q.copy(), cable_ang_velocity=om.copy())
        force = np.array([1.0, -0.5, p.m_total * p.g])
        ref.step(force)
    except (AttributeError, TypeError) as exc:
        pytest.skip(f"udaan's API differs from the one this test knows: {exc}")
    s = hover_state(1)
    s[0, 6:9], s[0, 9:12] = q, om
    s[0, 12:15] = force / p.m_total - np.array([0, 0, p.g])
    d, _ = derivatives(s, s[:, 12:15], p)
    load_acc = d[0, 3:6] + p.cable_length * (np.cross(d[0, 9:12], q) + np.cross(om,
                                                                               np.cross(om, q)))
    assert np.allclose(ref.state.payload_velocity / 1e-7, load_acc, rtol=1e-4, atol=1e-4)
    assert np.allclose((ref.state.cable_ang_velocity - om) / 1e-7, d[0, 9:12], atol=1e-4)


def test_shipped_policy_flies_noisy_tasks_swing_free():
    """The policy in urban/policies/ (the default of ``--controller rl``) on 50 seeded tasks
    with noise and wind: every flight arrives, none passes the bound, arrival is calm."""
    from urban.policy import TorchPolicy

    task = TaskConfig()
    offsets = SwingFreeSim(1, task=task).random_goals(50, np.random.default_rng(2024))
    result = fly(TorchPolicy.load(), offsets, 2025, task, QuadLoadParams())
    assert result.success.all() and not result.violation.any()
    assert np.degrees(result.max_swing.max()) < 10.0
    assert np.degrees(np.nanmean(result.residual_swing)) < 2.0


def test_shipped_policy_crosses_pass_through_waypoints_with_the_load_settled():
    """Through its wrapper's pass-through approach shaping the shipped network enters a
    pass-through waypoint's radius with a mean residual swing under 2 degrees (without the
    shaping, the same flights: about 3.3 degrees, entered in mid-braking)."""
    from dataclasses import replace

    from urban.chained import ChainedFlight
    from urban.conditions import condition_task
    from urban.evaluation import condition_tasks
    from urban.policy import TorchPolicy

    task, params = condition_task("pass-through"), QuadLoadParams()
    tasks = condition_tasks(40, task, params, 2026)  # a training-set seed
    policy = TorchPolicy.load()
    shaped = fly(policy, tasks, 2027, task, params)
    assert shaped.success.all() and not shaped.violation.any()
    assert np.degrees(np.nanmean(shaped.residual_swing)) < 2.0
    policy.wrapper = ChainedFlight(replace(policy.wrapper.config, pass_short=0.0,
                                           pass_keep=0.0))
    plain = fly(policy, tasks, 2027, task, params)
    assert np.nanmean(plain.residual_swing) > 1.5 * np.nanmean(shaped.residual_swing)


def test_sitl_vehicle_flies_to_a_target_with_the_policy():
    """As ``cargo-prm sitl --controller rl`` flies an AUTO leg that ends at rest: the policy
    behind its swing shield (tests/test_sitl_rl_guidance.py flies whole missions)."""
    from sitl.cli import make_autopilot
    from urban.shield import SwingShield

    ap = make_autopilot(f"udpout:127.0.0.1:{free_port()}", None, None, 1.0, "rl", "rtl", 5.0)
    ap.conn.close()
    vehicle = ap.vehicle
    assert isinstance(vehicle.rl.agent, SwingShield)
    vehicle.armed, vehicle.landed = True, False
    vehicle.state[0, 2] = 30.0  # in the default band (10-120 m above the ground)
    vehicle.fly_leg(np.array([8.0, -5.0, 30.0]), at_rest=True)
    for _ in range(int(20.0 / 0.02)):
        vehicle.step(0.02)
    assert np.linalg.norm(vehicle.position - vehicle.target) < 0.5
    assert vehicle.swing_violations == 0 and vehicle.max_swing < np.deg2rad(10.0)


def test_optimizer_descent_bound_keeps_downward_commands_within_it():
    from urban.trajopt import SwingFreeOptimizer

    offset = np.array([6.0, 0.0, -6.0])
    free = SwingFreeOptimizer(swing_margin=0.4).solve(offset)
    held = SwingFreeOptimizer(swing_margin=0.4, descent_acc_max=0.5).solve(offset)
    assert free.success and held.success
    assert free.u[:, 1].min() < -1.0  # unbounded, the plan drops hard
    assert held.u[:, 1].min() >= -0.5 - 1e-6
    assert held.duration > free.duration
    assert np.degrees(np.abs(held.x[:, 4]).max()) <= 4.0 + 1e-6
