"""The chained-flight wrapper: carrot, integral action, band guard and their per-flight state."""

import numpy as np
import pytest

from urban.chained import ChainedConfig, ChainedFlight
from urban.swingfree import LIMIT_SCALE, OBS_EXTRA_DIM, POS_SCALE, VEL_SCALE


def _obs(rel, vel=(0.0, 0.0, 0.0), passing=0.0, headroom=1.0, clearance=1.0):
    obs = np.zeros((1, OBS_EXTRA_DIM), dtype=np.float32)
    obs[0, 0:3] = np.asarray(rel) / POS_SCALE
    obs[0, 3:6] = np.asarray(vel) / VEL_SCALE
    obs[0, 8] = -1.0
    obs[0, 15:18] = passing, headroom, clearance
    return obs


def test_carrot_clamps_far_goals_along_their_direction_only():
    wrap = ChainedFlight(ChainedConfig(carrot=15.0, integral_gain=0.0))
    far = wrap.observe(_obs([30.0, 40.0, 0.0]))
    assert np.allclose(far[0, 0:3] * POS_SCALE, [9.0, 12.0, 0.0], atol=1e-5)
    near = wrap.observe(_obs([3.0, 4.0, 0.0]))  # a jump: a new goal, shown as it is
    assert np.allclose(near[0, 0:3] * POS_SCALE, [3.0, 4.0, 0.0], atol=1e-5)
    assert np.array_equal(near[0, 3:], _obs([3.0, 4.0, 0.0])[0, 3:])  # the rest untouched


def test_carrot_comes_closer_with_speed_towards_it():
    wrap = ChainedFlight(ChainedConfig(carrot=15.0, carrot_speed_gain=2.0, carrot_min=6.0,
                                       integral_gain=0.0))
    shown = wrap.observe(_obs([50.0, 0.0, 0.0], vel=[3.0, 0.0, 0.0]))
    assert shown[0, 0] * POS_SCALE == pytest.approx(9.0, abs=1e-4)
    away = ChainedFlight(wrap.config).observe(_obs([50.0, 0.0, 0.0], vel=[-3.0, 0.0, 0.0]))
    assert away[0, 0] * POS_SCALE == pytest.approx(15.0, abs=1e-4)


def test_integral_moves_the_shown_goal_against_a_steady_offset_and_resets():
    config = ChainedConfig(carrot=None, integral_gain=0.5, integral_max=1.0)
    wrap = ChainedFlight(config)
    offset = np.array([0.6, 0.0, 0.0])  # held off the goal, as a steady wind does
    for _ in range(20):  # 1 s
        shown = wrap.observe(_obs(offset))
    assert shown[0, 0] * POS_SCALE == pytest.approx(0.6 + 20 * 0.5 * 0.05 * 0.6, abs=1e-4)
    for _ in range(400):  # bounded
        shown = wrap.observe(_obs(offset))
    assert shown[0, 0] * POS_SCALE == pytest.approx(1.6, abs=1e-4)
    moved = wrap.observe(_obs(offset + [5.0, 0.0, 0.0]))  # a new waypoint: forgotten
    assert moved[0, 0] * POS_SCALE == pytest.approx(5.6, abs=1e-4)
    wrap.observe(_obs(offset))
    wrap.reset()
    assert wrap.observe(_obs(offset))[0, 0] * POS_SCALE == pytest.approx(0.6 + 0.015, abs=1e-4)


def test_integral_idle_far_from_the_goal_fast_or_passing():
    for obs in (_obs([3.0, 0.0, 0.0]), _obs([0.5, 0.0, 0.0], vel=[2.0, 0.0, 0.0]),
                _obs([0.5, 0.0, 0.0], passing=1.0)):
        wrap = ChainedFlight(ChainedConfig(carrot=None, integral_gain=0.5))
        for _ in range(40):
            shown = wrap.observe(obs)
        assert np.allclose(shown, obs)


def test_band_guard_brakes_before_the_ceiling_and_the_floor():
    wrap = ChainedFlight(ChainedConfig(band_margin=0.25, band_brake=1.0, band_time=0.3))
    up = np.array([[0.0, 0.0, 1.0]])
    # 0.75 m under the ceiling, climbing at 1 m/s: the allowed speed is 1 m/s, so no more climb
    obs = _obs([1.0, 0, 0], vel=[0, 0, 1.0], headroom=0.75 / LIMIT_SCALE)
    assert wrap.guard(obs, up)[0, 2] == pytest.approx(0.0, abs=1e-6)
    # inside the margin and still climbing: a full brake
    obs = _obs([1.0, 0, 0], vel=[0, 0, 0.5], headroom=0.1 / LIMIT_SCALE)
    assert wrap.guard(obs, up)[0, 2] == -1.0
    # inside the margin at rest: back out at 0.15 m / 1 s, reached within the guard's time
    obs = _obs([1.0, 0, 0], headroom=0.1 / LIMIT_SCALE)
    assert wrap.guard(obs, up)[0, 2] == pytest.approx(-0.15 / 0.3 / 2.0, abs=1e-4)
    # the floor mirrors it for the load
    obs = _obs([1.0, 0, 0], vel=[0, 0, -1.0], clearance=0.75 / LIMIT_SCALE)
    assert wrap.guard(obs, -up)[0, 2] == pytest.approx(0.0, abs=1e-6)
    # no limit in sight (10 m or more), or a 15-entry observation: unchanged
    assert np.array_equal(wrap.guard(_obs([1.0, 0, 0], vel=[0, 0, 3.0]), up), up)
    assert np.array_equal(wrap.guard(_obs([1.0, 0, 0])[:, :15], up), up)


def test_config_round_trips_and_rejects_unknown_settings():
    config = ChainedConfig(carrot=12.0, integral_gain=0.1)
    assert ChainedConfig.from_dict(config.to_dict()) == config
    with pytest.raises(ValueError, match="unknown"):
        ChainedConfig.from_dict({"carot": 3.0})


def test_pass_through_goal_is_shown_nearer_but_never_closer_than_its_share():
    wrap = ChainedFlight(ChainedConfig(carrot=15.0, pass_short=0.8, pass_keep=0.6,
                                       integral_gain=0.0))
    far = wrap.observe(_obs([6.0, 8.0, 0.0], passing=1.0))  # 10 m: shown 9.2 m, same direction
    assert np.allclose(far[0, 0:3] * POS_SCALE, [6.0 * 0.92, 8.0 * 0.92, 0.0], atol=1e-5)
    near = wrap.observe(_obs([1.2, 0.0, 0.0], passing=1.0))  # 1.2 m: 0.4 m < 0.6 x 1.2 m
    assert near[0, 0] * POS_SCALE == pytest.approx(0.72, abs=1e-5)
    rest = ChainedFlight(wrap.config).observe(_obs([6.0, 8.0, 0.0]))  # at-rest goals: as is
    assert np.allclose(rest[0, 0:3] * POS_SCALE, [6.0, 8.0, 0.0], atol=1e-5)
    long = ChainedFlight(wrap.config).observe(_obs([40.0, 0.0, 0.0], passing=1.0))
    assert long[0, 0] * POS_SCALE == pytest.approx(15.0, abs=1e-4)  # the carrot still clamps


def test_select_keeps_the_state_of_the_flights_that_stay():
    """Flights leaving the batch do not touch the others' integral (before ``select`` the
    wrapper re-sized on the smaller batch and forgot everyone's)."""
    config = ChainedConfig(carrot=None, integral_gain=0.5, integral_max=1.0)
    rows = [_obs([0.6, 0.0, 0.0]), _obs([3.0, 0.0, 0.0]), _obs([0.0, -0.4, 0.2])]
    batch, alone = ChainedFlight(config), ChainedFlight(config)
    for _ in range(20):
        batch.observe(np.concatenate(rows))
        alone.observe(np.concatenate([rows[0], rows[2]]))
    batch.select(np.array([True, False, True]))
    after = batch.observe(np.concatenate([rows[0], rows[2]]))
    assert np.array_equal(after, alone.observe(np.concatenate([rows[0], rows[2]])))
    assert after[0, 0] * POS_SCALE > 0.6 + 0.25  # the integral built up (0.3 m) is still there
    ChainedFlight(config).select(np.array([0]))  # nothing observed yet: nothing to keep
