"""The swing shield: its forecast, its state reconstruction, and what it changes."""

import numpy as np

from urban.dynamics import QuadLoadParams, hover_state, rollout, step, swing_angle
from urban.dynamics_jit import forecast_swing, pack
from urban.evaluation import fly
from urban.shield import ShieldConfig, SwingShield, recovery_command
from urban.swingfree import SwingFreeSim, TaskConfig, build_observation, state_from_observation


def swinging_states(n: int, seed: int, swing_deg: float = 6.0) -> np.ndarray:
    """Hovering states with the load displaced and moving, the quadrotor moving and
    accelerating (a taut cable: q unit length, omega normal to q)."""
    rng = np.random.default_rng(seed)
    s = hover_state(n, rng.uniform(-5, 5, (n, 3)))
    tilt = np.deg2rad(rng.uniform(0, swing_deg, n))
    azimuth = rng.uniform(0, 2 * np.pi, n)
    s[:, 6:9] = np.c_[np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth),
                      -np.cos(tilt)]
    w = rng.normal(0, 0.3, (n, 3))
    s[:, 9:12] = w - np.sum(w * s[:, 6:9], axis=1, keepdims=True) * s[:, 6:9]
    s[:, 3:6] = rng.normal(0, 1.0, (n, 3))
    s[:, 12:15] = rng.normal(0, 0.5, (n, 3))
    return s


def test_state_from_observation_inverts_the_observation():
    states = swinging_states(64, 0)
    goals = np.random.default_rng(1).uniform(-10, 10, (64, 3))
    back = state_from_observation(build_observation(states, goals))
    expected = states.copy()
    expected[:, 0:3] -= goals  # the goal is the origin of the reconstructed frame
    assert np.allclose(back, expected, atol=1e-12)


def test_forecast_of_a_held_command_equals_the_batched_kernel():
    params = QuadLoadParams()
    states = swinging_states(16, 2)
    commands = np.random.default_rng(3).uniform(-2, 2, (16, 3))
    traj, _ = rollout(states, commands, params, duration=0.5, dt=0.025)
    expected = swing_angle(traj).max(axis=0)
    got = forecast_swing(states, commands, pack(params), 0.025, 20, 20, 5.0)
    assert np.allclose(got, expected, atol=1e-10)


def test_forecast_flies_the_recovery_law_after_the_command():
    """The compiled forecast's recovery is the numpy :func:`recovery_command`, recomputed at
    every forecast step; and that law calms a swinging load."""
    params, dt, damping, scale = QuadLoadParams(), 0.025, 5.0, 2.0
    states = swinging_states(16, 4, swing_deg=8.0)
    states[:8, 9:12] *= 4.0  # fast swings: recovery commands past the action range
    commands = np.random.default_rng(5).uniform(-2, 2, (16, 3))
    s, worst, clipped = states.copy(), swing_angle(states), 0
    for k in range(40):
        if k < 2:
            cmd = commands
        else:
            cmd = recovery_command(s, commands[:, 2], params, damping, scale)
            free = recovery_command(s, commands[:, 2], params, damping)
            clipped += int(np.sum(np.abs(free) > scale))
            assert np.all(np.abs(cmd) <= scale)
        s, _ = step(s, cmd, params, dt)
        worst = np.maximum(worst, swing_angle(s))
    assert clipped > 0  # the clipping is exercised, in the forecast as in the numpy law
    got = forecast_swing(states, commands, pack(params), dt, 2, 40, damping, scale)
    assert np.allclose(got, worst, atol=1e-10)
    limit = np.median(worst)  # cut short past a limit: same verdict, exact below it
    cut = forecast_swing(states, commands, pack(params), dt, 2, 40, damping, scale, limit)
    assert np.array_equal(cut > limit, worst > limit)
    assert np.allclose(cut[worst <= limit], worst[worst <= limit], atol=1e-10)
    s = states.copy()
    for _ in range(120):  # 3 s of recovery alone
        s, _ = step(s, recovery_command(s, np.zeros(16), params, damping, scale), params, dt)
    assert np.degrees(swing_angle(s)).max() < 1.0 < np.degrees(swing_angle(states)).max()


class Fixed:
    """A stand-in policy that asks for fixed normalised commands: one (3,) command for every
    robot, or row i of a (B, 3) array for robot i."""

    def __init__(self, actions):
        self.actions = np.asarray(actions, dtype=float)

    def act(self, obs):
        return np.broadcast_to(self.actions, (len(obs), 3)).copy()


def test_shield_passes_commands_with_a_safe_forecast_unchanged():
    shield = SwingShield(Fixed([0.1, -0.05, 0.0]))
    obs = build_observation(hover_state(4), np.zeros((4, 3)))
    assert np.array_equal(shield.act(obs), np.tile([0.1, -0.05, 0.0], (4, 1)))
    assert shield.steps == 4 and shield.interventions == 0


def test_shield_replaces_a_command_that_would_sling_the_load():
    """Load 8 degrees out towards +x and still rising; the policy asks to brake hard towards
    -x while descending (which slackens the pendulum): the shield flies a command with a
    lower forecast, under its threshold where any blend towards the recovery law is."""
    params, config = QuadLoadParams(), ShieldConfig()
    state = hover_state(1)
    tilt = np.deg2rad(8.0)
    state[0, 6:9] = [np.sin(tilt), 0.0, -np.cos(tilt)]
    state[0, 9:12] = [0.0, -0.4, 0.0]  # omega about -y: the load swings further towards +x
    obs = build_observation(state, np.zeros((1, 3)))
    shield = SwingShield(Fixed([-1.0, 0.0, -1.0]), params, config=config)
    raw = np.array([[-2.0, 0.0, -2.0]])
    assert shield.forecast(state, raw)[0] > config.threshold
    action = shield.act(obs)
    assert shield.interventions == 1
    assert shield.forecast(state, action * 2.0)[0] < shield.forecast(state, raw)[0]


def test_shield_flies_the_first_safe_blend_or_else_the_recovery():
    """On many swinging states with random commands: passed commands have a safe forecast;
    a replaced one is the blend keeping the most of the command whose forecast is safe (every
    blend keeping more is unsafe), or the recovery command when no blend is safe."""
    params, config, task = QuadLoadParams(), ShieldConfig(), TaskConfig()
    states = swinging_states(300, 9, swing_deg=8.0)
    commands = np.random.default_rng(10).uniform(-1, 1, (300, 3))
    shield = SwingShield(Fixed(commands), params, task, config)
    actions = shield.act(build_observation(states, np.zeros((300, 3))))
    scale, limit = task.action_scale, config.threshold
    raw, flown = commands * scale, actions * scale
    passed = ~shield.last_interventions
    assert passed.any() and shield.last_interventions.any()
    assert np.array_equal(flown[passed], raw[passed])
    assert np.all(shield.forecast(states[passed], raw[passed]) <= limit)
    recovery = recovery_command(states, raw[:, 2], params, config.damping, scale)
    kinds = set()
    recoveries = 0
    for i in np.flatnonzero(shield.last_interventions):
        blends = [recovery[i] + k * (raw[i] - recovery[i]) for k in config.blends]
        safe = [shield.forecast(states[i:i + 1], b[None])[0] <= limit for b in blends]
        if any(safe):
            first = safe.index(True)
            assert np.allclose(flown[i], blends[first]), i
            kinds.add("blend")
        else:
            assert np.allclose(flown[i], recovery[i]), i
            kinds.add("recovery")
            recoveries += 1
    assert kinds == {"blend", "recovery"}  # both branches are exercised
    stats = shield.stats()  # the fallbacks (recovery flown on the margin alone) are counted
    assert stats["fallbacks"] == recoveries and stats["interventions"] == \
        int(shield.last_interventions.sum())
    fell_back = shield.last_interventions & np.all(np.isclose(flown, recovery), axis=1)
    unverified = fell_back & (shield.forecast(states, recovery) > limit)
    assert stats["unverified"] == int(unverified.sum())


def test_shield_keeps_even_the_naive_pd_controller_under_the_bound():
    """PD position control ignores the load and swings past the bound in nearly every flight;
    behind the shield the same controller flies the same noisy tasks without a violation."""
    from urban.controllers import PDController

    task, params = TaskConfig(), QuadLoadParams()
    offsets = SwingFreeSim(1, task=task).random_goals(100, np.random.default_rng(7))
    bare = fly(PDController(a_max=task.action_scale), offsets, 8, task, params)
    shield = SwingShield(PDController(a_max=task.action_scale), params, task, name="pd+shield")
    shielded = fly(shield, offsets, 8, task, params)
    assert bare.violation.mean() > 0.9
    assert not shielded.violation.any() and shielded.success.mean() > 0.95
    assert np.degrees(shielded.max_swing.max()) < 10.0
    assert shielded.intervention_rate > 0.1  # here the shield does much of the work


def test_shielded_policy_flies_noisy_tasks_and_rarely_intervenes():
    """The shipped policy behind its shield (``--controller rl``) on 300 seeded tasks with
    noise and wind: every flight arrives without a violation, the shield leaves almost every
    command as the network gave it, and arrivals are no slower than the network's alone."""
    from urban.policy import TorchPolicy

    task, params = TaskConfig(), QuadLoadParams()
    offsets = SwingFreeSim(1, task=task).random_goals(300, np.random.default_rng(100))
    network = TorchPolicy.load()
    bare = fly(network, offsets, 101, task, params)
    shielded = fly(SwingShield(network, params, task), offsets, 101, task, params)
    assert shielded.success.all() and not shielded.violation.any()
    assert np.degrees(shielded.max_swing.max()) < 10.0
    assert shielded.intervention_rate < 0.02
    assert np.nanmean(shielded.time_to_goal) < 1.02 * np.nanmean(bare.time_to_goal[bare.success])
