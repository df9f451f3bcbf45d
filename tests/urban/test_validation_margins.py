"""Urban PRM-RL's validation margins: a rollout counts as a success only if it kept a
clearance from the buildings along the leg and arrived well inside the leg's time-out (issue
11's report failures: a 98%-reliable first leg that passed 20 of 20 rollouts)."""

from dataclasses import replace

import numpy as np
import pytest

from cargo_prm.errors import InputError
from cargo_prm.executive import REACHED, Executive
from cargo_prm.keyed_noise import edge_keys
from tests.urban.test_prm_rl import SMALL, _samples
from urban.prm_rl import (
    NO_MARGINS,
    RLPlannerConfig,
    RolloutConditions,
    SlungLoadBatch,
    UrbanRollout,
    ValidationMargins,
    flight_simulator,
    seed_keys,
)
from urban.rollout_checks import DistanceMemo, SweptVehicleCheck

pytestmark = pytest.mark.usefixtures("one_torch_thread")
CALM = RolloutConditions(pool_size=16, noisy=False, wind_max=0.0, gust_std=0.0)


def test_clearance_margin_grows_the_checked_volume(world):
    check = SweptVehicleCheck(world.checker)
    r = world.checker.vehicle.r_quad  # 0.9 m with the safety margin
    cable = np.full(3, 0.8)
    # beside the 30 m building's east face (x = 20), the load hanging straight down
    xs = np.array([20.0 + r + 0.2, 20.0 + r + 1.0, 20.0 + r - 0.2])
    states = np.concatenate([_samples(np.array([[x, 10.0, 25.0]] * 2)) for x in xs], axis=1)
    free, clear, in_band = check.step_clear(states, cable, np.full(3, 0.5))
    assert free.tolist() == [True, True, False]  # the vehicle's own volume
    assert clear.tolist() == [False, True, False]  # 0.2 m is inside the 0.5 m margin
    assert in_band.all()
    free0, clear0, _ = check.step_clear(states, cable, np.zeros(3))
    assert np.array_equal(free0, clear0) and np.array_equal(free0, free)
    assert np.array_equal(free, check.step_free(states, cable)[0])
    # with the batch's distance memo (main's compiled check): the same verdicts, step after
    # step, though the memo spares distance queries
    memo = DistanceMemo.empty(3)
    for _ in range(3):
        f, c, _ = check.step_clear(states, cable, np.full(3, 0.5), memo)
        assert np.array_equal(f, free) and np.array_equal(c, clear)


def test_margins_are_validated():
    with pytest.raises(InputError, match="0 m or more"):
        ValidationMargins(clearance=-0.1)
    with pytest.raises(InputError, match=r"\(0, 1\]"):
        ValidationMargins(time_fraction=0.0)


def _roll(sim, net, start, goal):
    """Fly every robot of ``sim`` from ``start`` to ``goal`` (the edge's noise keys) to the
    end; returns (success, near, collided) per robot."""
    n = sim.batch
    obs = sim.reset(np.repeat(start[None], n, 0), np.repeat(goal[None], n, 0), None,
                    keys=edge_keys(0, start[None], goal[None], n))
    ok, near, hit, done = (np.zeros(n, dtype=bool) for _ in range(4))
    for _ in range(1200):
        obs, d, s, _ = sim.step(net.act(obs))
        ok |= s & ~done
        near |= sim.near & ~done
        hit |= sim.collided & ~done
        done |= d
        if done.all():
            break
    assert done.all()
    return ok, near, hit


def _fly_along_wall(world, net, margins, n=2):
    """Rollouts from rest along the 30 m building's east face, 0.5 m outside the vehicle's
    volume, 16 m long; returns (success, near, collided) per robot."""
    r = world.checker.vehicle.r_quad
    start = np.array([20.0 + r + 0.5, 2.0, 25.0])
    goal = start + np.array([0.0, 16.0, 0.0])
    sim = SlungLoadBatch(n, SweptVehicleCheck(world.checker), conditions=CALM, pool=None,
                         margins=margins)
    return _roll(sim, net, start, goal)


def test_a_pass_inside_the_clearance_margin_fails_validation_only(world, net):
    ok, near, hit = _fly_along_wall(world, net, None)  # the executive's rules
    assert ok.all() and not near.any() and not hit.any()
    ok, near, hit = _fly_along_wall(world, net, ValidationMargins(1.0, 1.0))
    assert not ok.any() and near.all() and not hit.any()  # too close, never touching
    ok, near, hit = _fly_along_wall(world, net, ValidationMargins(0.2, 1.0))
    assert ok.all() and not near.any()  # 0.5 m off the vehicle's volume keeps 0.2 m


def test_time_fraction_shortens_the_validation_time_out_only(world):
    start, goal = np.array([[60.0, 60.0, 40.0]]), np.array([[60.0, 90.0, 40.0]])
    plain = SlungLoadBatch(1, conditions=CALM)
    tight = SlungLoadBatch(1, conditions=CALM, margins=ValidationMargins(0.0, 0.5))
    for sim in (plain, tight):
        sim.reset(start, goal, None, keys=seed_keys(0, 1))
    full = CALM.leg_limit(30.0)
    assert plain.limit[0] == pytest.approx(full)
    assert tight.limit[0] == pytest.approx(0.5 * full)
    tight.set_goals(np.array([0]), np.array([[60.0, 75.0, 40.0]]))  # 15 m from the start
    assert tight.limit[0] == pytest.approx(0.5 * CALM.leg_limit(15.0))
    # a rollout that needs longer than the tightened limit times out
    slow = SlungLoadBatch(1, conditions=CALM, margins=ValidationMargins(0.0, 0.05))
    obs = slow.reset(start, goal, None, keys=seed_keys(0, 1))
    for _ in range(int(np.ceil(0.05 * full / slow.task.control_dt)) + 1):
        obs, done, ok, _ = slow.step(np.zeros((1, 3)))
        if done[0]:
            break
    assert done[0] and not ok[0]


def test_margins_are_in_the_planner_fingerprint_and_not_in_the_flights(world, net):
    a = UrbanRollout(world, net, RLPlannerConfig(n_rollouts=4), SMALL)
    b = UrbanRollout(world, net, RLPlannerConfig(n_rollouts=4, margins=NO_MARGINS), SMALL)
    assert a.fingerprint() != b.fingerprint()  # a roadmap judged by other rules is not reused
    assert a.make_simulator(2).margins == RLPlannerConfig().margins
    assert flight_simulator(world, 2).margins is None  # flights: the vehicle and the time-out
    path = np.array([[20.0 + world.checker.vehicle.r_quad + 0.5, 2.0, 25.0],
                     [20.0 + world.checker.vehicle.r_quad + 0.5, 18.0, 25.0]])
    res = Executive(switch_radius=1.0, goal_radius=0.5, arrive_on_success=True).run(
        flight_simulator(world, 1, CALM), net, [path], None, keys=seed_keys(0, 1),
        finals=path[-1:])
    assert res.outcome[0] == REACHED  # the same pass along the wall flies in the executive


def test_the_margin_ramps_down_near_the_query_s_own_ends_only(world):
    margins = ValidationMargins(clearance=0.5, time_fraction=1.0, end_radius=1.0)
    start, goal = np.array([60.0, 60.0, 40.0]), np.array([60.0, 90.0, 40.0])
    sim = SlungLoadBatch(3, SweptVehicleCheck(world.checker), conditions=CALM, pool=None,
                         origins=start[None], deliveries=goal[None], margins=margins)
    # robot 0 leaves the query's start, robot 1 arrives at its goal, robot 2 neither
    other = np.array([[60.0, 70.0, 40.0], [60.0, 80.0, 40.0]])
    sim.reset(np.stack([start, other[0], other[0]]), np.stack([other[1], goal, other[1]]),
              None, keys=seed_keys(0, 3))
    for offset, want in ((0.0, 0.0), (1.2, 0.2), (1.5, 0.5), (3.0, 0.5)):
        quad = np.stack([start + [offset, 0, 0], goal - [0, offset, 0],
                         other[0] + [offset, 0, 0]])
        sim.sim.substeps = np.repeat(_samples(quad).transpose(1, 0, 2), 2, axis=0)  # (2, 3, 15)
        need = sim.required_clearance()
        assert need[0] == pytest.approx(want) and need[1] == pytest.approx(want)
        assert need[2] == pytest.approx(0.5)  # a leg between roadmap nodes: the full margin
    sim.set_goals(np.array([0]), other[1:])  # a switch: in motion, from no query end
    assert sim.required_clearance()[0] == pytest.approx(0.5)
    sim.select(np.array([1, 2]))
    assert np.isfinite(sim.ends[0, 1]).all() and not np.isfinite(sim.ends[1]).any()
    with pytest.raises(InputError, match="end radius"):
        ValidationMargins(end_radius=-1.0)


def _leave_wall(world, net, margins, origin: bool, n=2):
    """Rollouts from rest 0.2 m outside the vehicle's volume from the 30 m building's east
    face, flying 16 m straight away from it; ``origin``: the start is the query's start.
    Returns (success, near, collided) per robot."""
    r = world.checker.vehicle.r_quad
    start = np.array([20.0 + r + 0.2, 10.0, 25.0])
    goal = start + np.array([16.0, 0.0, 0.0])
    sim = SlungLoadBatch(n, SweptVehicleCheck(world.checker), conditions=CALM, pool=None,
                         origins=start[None] if origin else None, margins=margins)
    return _roll(sim, net, start, goal)


def test_a_query_start_next_to_a_wall_is_left_under_the_ramped_margin(world, net):
    waived = ValidationMargins(clearance=0.5, time_fraction=1.0, end_radius=1.0)
    ok, near, hit = _leave_wall(world, net, waived, origin=True)
    assert ok.all() and not near.any() and not hit.any()
    # the same leg with the margin everywhere, or from a roadmap node (not the query's
    # start): every rollout starts inside the margin and fails
    for margins, origin in ((replace(waived, end_radius=0.0), True), (waived, False)):
        ok, near, _ = _leave_wall(world, net, margins, origin=origin)
        assert not ok.any() and near.all()
