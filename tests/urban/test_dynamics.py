"""Physics of the quadrotor with a slung load: invariants, known periods, batching, slack."""

from dataclasses import replace

import numpy as np
import pytest

from urban.dynamics import (
    ACC,
    CABLE,
    DEFAULT_DT,
    E3,
    OMEGA,
    QuadLoadParams,
    energy,
    hover_state,
    rollout,
    step,
    swing_angle,
)

P = QuadLoadParams()


def tilted(batch, angle, p=P):
    s = hover_state(batch)
    s[:, CABLE] = [np.sin(angle), 0.0, -np.cos(angle)]
    return s


def period_of(signal, dt):
    """Mean period from upward zero crossings (linear interpolation)."""
    idx = np.flatnonzero((signal[:-1] < 0) & (signal[1:] >= 0))
    t = (idx + (-signal[idx] / (signal[idx + 1] - signal[idx]))) * dt
    return float(np.mean(np.diff(t)))


def test_held_pivot_small_swing_period():
    p = replace(P, coupled=False)
    states, _ = rollout(tilted(1, np.deg2rad(2.0)), np.zeros((1, 3)), p, 10.0)
    expected = 2 * np.pi * np.sqrt(p.cable_length / p.g)
    assert period_of(states[:, 0, 6], DEFAULT_DT) == pytest.approx(expected, rel=0.01)
    assert np.allclose(states[:, 0, :3], 0.0)  # the pivot is held


def test_coupled_quadrotor_under_hover_thrust_period():
    states, _ = rollout(tilted(1, np.deg2rad(2.0)), np.zeros((1, 3)), P, 10.0)
    expected = 2 * np.pi * np.sqrt(P.m_quad * P.cable_length / (P.m_total * P.g))
    assert period_of(states[:, 0, 6], DEFAULT_DT) == pytest.approx(expected, rel=0.01)
    # the quadrotor swings against the load: the centre of mass stays put
    com = (P.m_quad * states[:, 0, :3] + P.m_load * (states[:, 0, :3] + P.cable_length *
                                                     states[:, 0, CABLE])) / P.m_total
    assert np.abs(com - com[0]).max() < 1e-9


def test_energy_is_conserved_without_input_or_drag():
    s = tilted(1, np.deg2rad(25.0))
    s[:, OMEGA] = [0.0, 0.8, 0.0]
    s[:, 3:6] = [0.5, -0.3, 0.2]
    states, _ = rollout(s, np.zeros((1, 3)), P, 10.0, DEFAULT_DT)
    hover = P.m_total * P.g * E3
    e = energy(states[:, 0], P, force=hover[None])
    assert np.max(np.abs(e - e[0])) / abs(e[0]) < 1e-6


def test_cable_stays_unit_length_and_omega_normal():
    s = tilted(3, np.deg2rad(30.0))
    rng = np.random.default_rng(0)
    for _ in range(2000):
        s, _ = step(s, rng.uniform(-6, 6, (3, 3)), P)
    assert np.allclose(np.linalg.norm(s[:, CABLE], axis=1), 1.0, atol=1e-12)
    assert np.allclose(np.sum(s[:, CABLE] * s[:, OMEGA], axis=1), 0.0, atol=1e-12)


@pytest.mark.parametrize("coupled", [True, False])
def test_steady_acceleration_gives_swing_atan_a_over_g(coupled):
    p = replace(P, coupled=coupled)
    a = 2.5
    theta = np.arctan(a / p.g)
    s = tilted(1, -theta)  # the load trails behind (-x) when accelerating towards +x
    s[:, ACC] = [a, 0.0, 0.0]
    states, _ = rollout(s, np.array([[a, 0.0, 0.0]]), p, 5.0)
    assert np.abs(swing_angle(states[:, 0]) - theta).max() < 1e-9
    assert states[-1, 0, 3] == pytest.approx(a * 5.0, rel=1e-9)


def test_batched_equals_sequential():
    rng = np.random.default_rng(1)
    s = tilted(6, 0.2)
    s[:, OMEGA] = rng.normal(0, 0.5, (6, 3))
    s[:, OMEGA] -= np.sum(s[:, OMEGA] * s[:, CABLE], 1, keepdims=True) * s[:, CABLE]
    cmds = rng.uniform(-5, 5, (200, 6, 3))
    wind = rng.normal(0, 2, (6, 3))
    p = replace(P, drag_quad=0.2, drag_load=0.05)
    batch = s.copy()
    single = [s[i:i + 1].copy() for i in range(6)]
    for k in range(200):
        batch, _ = step(batch, cmds[k], p, wind=wind)
        for i in range(6):
            single[i], _ = step(single[i], cmds[k, i:i + 1], p, wind=wind[i:i + 1])
    assert np.abs(batch - np.concatenate(single)).max() < 1e-12


def test_rk4_step_converges():
    """DEFAULT_DT is the largest power-of-two step within 1e-6 of a step eight times smaller."""
    rng = np.random.default_rng(5)
    cmds = rng.uniform(-6, 6, (10, 1, 3))  # 5 s, a new command every 0.5 s
    p = replace(P, drag_quad=0.1, drag_load=0.02)

    def fly(dt):
        s = tilted(1, 0.1)
        per = int(round(0.5 / dt))
        for c in cmds:
            for _ in range(per):
                s, _ = step(s, c, p, dt)
        return s

    ref = fly(DEFAULT_DT / 8)
    err = {k: np.abs(fly(DEFAULT_DT * k) - ref).max() for k in (0.5, 1, 2)}
    assert err[1] < 1e-6 < err[2]
    assert err[1] / err[0.5] > 8  # fourth order: ~16 expected


def test_tension_positive_in_normal_manoeuvres_and_slack_detected():
    rng = np.random.default_rng(3)
    s = hover_state(16)
    low = np.inf
    for _ in range(2000):  # 5 s of random commands within the acceleration bounds
        s, t = step(s, rng.uniform(-6, 6, (16, 3)), P)
        low = min(low, t.min())
    assert low > 0
    # the load swung above the quadrotor and nearly at rest: the rigid-cable model would need
    # the cable to push; step reports the negative tension instead of hiding it
    s = tilted(2, np.deg2rad(120.0))
    s[1, CABLE] = -E3
    _, t = step(s, np.zeros((2, 3)), P)
    assert t[0] < 0 < t[1]


@pytest.mark.parametrize("coupled", [True, False])
def test_compiled_single_vehicle_step_equals_the_batched_kernel(coupled):
    from urban.dynamics_jit import pack, step_one

    rng = np.random.default_rng(7)
    p = replace(P, drag_quad=0.2, drag_load=0.05, coupled=coupled)
    packed = pack(p)
    s = tilted(1, 0.3)
    s[0, OMEGA] = [0.1, 0.5, 0.0]
    s[0, OMEGA] -= np.dot(s[0, OMEGA], s[0, CABLE]) * s[0, CABLE]
    one = s[0].copy()
    wind = np.array([1.0, -0.5, 0.1])
    for _ in range(300):
        a = rng.uniform(-7, 7, 3)
        s, t_batch = step(s, a[None], p, wind=wind[None])
        one, t_one = step_one(one, a, packed, DEFAULT_DT, wind)
        assert abs(t_batch[0] - t_one) < 1e-9
    assert np.abs(s[0] - one).max() < 1e-12


@pytest.mark.parametrize("coupled", [True, False])
def test_compiled_control_period_is_bit_identical_to_the_numpy_steps(coupled):
    """What SwingFreeSim flies (urban.dynamics_jit.control_period) against ten numpy steps:
    per-robot loads and cables, wind, saturated commands, a slack cable and the band."""
    from urban.dynamics import swing_angle
    from urban.dynamics_jit import control_period

    rng = np.random.default_rng(11)
    b = 64
    p = replace(P, drag_quad=0.2, drag_load=0.05, coupled=coupled,
                m_load=rng.uniform(0.2, 0.5, b), cable_length=rng.uniform(0.6, 1.0, b))
    s = tilted(b, 0.4)
    s[:, 3:6] = rng.normal(size=(b, 3))  # velocities
    s[:, OMEGA] = np.cross(rng.normal(size=(b, 3)), s[:, CABLE])
    s[0, CABLE] = E3  # load above the quadrotor: a slack cable
    a = rng.uniform(-9, 9, (b, 3))  # beyond a_max and the tilt: saturated
    wind = rng.normal(size=(b, 3))
    ceiling = s[:, 2] + rng.uniform(-0.01, 0.05, b)
    floor = s[:, 2] - p.cable_length - rng.uniform(-0.01, 0.05, b)
    x, track, tension, swing = s.copy(), [s], np.full(b, np.inf), np.zeros(b)
    slack, band = np.zeros(b, dtype=bool), np.zeros(b, dtype=bool)
    for _ in range(10):
        x, t = step(x, a, p, DEFAULT_DT, wind)
        track.append(x)
        tension, slack = np.minimum(tension, t), slack | (t <= 0)
        swing = np.maximum(swing, swing_angle(x))
        band |= (x[:, 2] > ceiling) | (x[:, 2] + p.cable_length * x[:, 8] < floor)
    got_track = np.empty((11, b, 15))
    before = s.copy()
    new, seen = control_period(s, a, p, DEFAULT_DT, 10, wind, p.cable_length, ceiling, floor,
                               track=got_track)
    assert np.array_equal(new, x) and np.array_equal(got_track, np.stack(track))
    assert np.array_equal(seen.min_tension, tension) and np.array_equal(seen.slack, slack)
    assert np.array_equal(seen.swing, swing) and np.array_equal(seen.band, band)
    assert band.any() and not band.all() and (slack[0] or not coupled)
    assert np.array_equal(s, before)  # the input is not written to
    unlimited = control_period(s, a, p, DEFAULT_DT, 10, wind)[1]
    assert not unlimited.band.any()
