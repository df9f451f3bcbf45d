"""Urban PRM-RL: the slung-load BatchSimulator, keyed noise, swept whole-vehicle checks, the
executive's pass-through and at-rest arrivals."""

from pathlib import Path

import numpy as np
import pytest

from cargo_prm.executive import REACHED, Executive
from cargo_prm.keyed_noise import edge_keys
from urban.dynamics import hover_state
from urban.prm_rl import (
    KeyedGenerator,
    RLPlannerConfig,
    RolloutConditions,
    SlungLoadBatch,
    UrbanRollout,
    flight_simulator,
    load_agent,
    seed_keys,
)
from urban.rollout_checks import SUBSTEP_SLACK, SweptVehicleCheck, cable_fractions
from urban.vehicle import VehicleVolume

SMALL = RolloutConditions(pool_size=16)


pytestmark = pytest.mark.usefixtures("one_torch_thread")

def test_keyed_generator_rows_do_not_depend_on_the_batch():
    keys = seed_keys(3, 6)
    big, alone = KeyedGenerator(keys), KeyedGenerator(keys[4:5])
    for draw in ("normal", "random"):
        a = getattr(big, draw)(size=(6, 3))
        b = getattr(alone, draw)(size=(1, 3))
        assert np.array_equal(a[4:5], b)
    u = big.uniform(-2.0, 2.0, (6, 1))
    assert u.shape == (6, 1) and np.all(np.abs(u) < 2.0)
    assert np.std(KeyedGenerator(seed_keys(1, 4000)).normal(size=(4000, 1))) == \
        pytest.approx(1.0, abs=0.05)
    with pytest.raises(ValueError):
        big.normal(size=(5, 3))  # the batch must come first


def test_cable_tube_is_covered_by_the_balls():
    # the default vehicle: the quadrotor's and the load's balls already hold the cable
    v = VehicleVolume()
    assert cable_fractions(v.r_quad, v.r_load, v.r_cable, v.cable_length)[0].size == 0
    # a long thin cable needs interior balls; every tube point is inside one of them
    rq, rl, rc, length = 0.5, 0.3, 0.05, 3.0
    u, r_mid = cable_fractions(rq, rl, rc, length)
    assert u.size > 0
    centres = np.r_[0.0, u, 1.0] * length
    radii = np.r_[rq, np.full(u.size, r_mid), rl]
    s = np.linspace(0, length, 2001)
    dist = np.sqrt((s[:, None] - centres[None]) ** 2 + rc ** 2)  # tube surface points
    assert np.all((dist <= radii[None] + 1e-12).any(axis=1))


def _samples(quad: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
    """(S, 3) quadrotor positions (and (3,) cable direction) -> (S, 1, 15) states."""
    s = hover_state(len(quad))
    s[:, 0:3] = quad
    if q is not None:
        s[:, 6:9] = q / np.linalg.norm(q)
    return s[:, None, :]


def test_swung_load_is_checked_where_it_is(world):
    check = SweptVehicleCheck(world.checker)
    # beside the 30 m building's east face (x = 20): straight down, the load is clear
    p = np.array([21.0, 10.0, 25.0])
    assert world.checker.points_free(p[None])[0]
    cable = np.array([0.8])
    straight = _samples(np.stack([p, p]))
    assert not check.hits(straight, cable)[0]
    swung = _samples(np.stack([p, p]), q=np.array([-np.sin(0.6), 0.0, -np.cos(0.6)]))
    assert check.hits(swung, cable)[0]  # the load swung towards the wall touches it


def test_motion_between_samples_is_covered(world):
    check = SweptVehicleCheck(world.checker)
    cable = np.array([0.8])
    # across the thin wall at x = 40..40.1 between two samples 4 m apart: both ends clear
    a, b = np.array([38.0, 0.0, 30.0]), np.array([42.0, 0.0, 30.0])
    assert world.checker.points_free(np.stack([a, b])).all()
    assert check.hits(_samples(np.stack([a, b])), cable)[0]
    # a bulge between samples: ends and chord clear of the 30 m block's roof, the middle
    # sample dips into it; the chord capsule grows by the sample's deviation
    ends = np.array([[5.0, 10.0, 33.0], [15.0, 10.0, 33.0]])
    assert not check.hits(_samples(ends), cable)[0]
    dip = np.array([[5.0, 10.0, 33.0], [10.0, 10.0, 31.0], [15.0, 10.0, 33.0]])
    assert check.hits(_samples(dip), cable)[0]
    # the band: one sample over the ceiling of 120 m
    high = np.array([[60.0, 60.0, 119.0], [60.0, 60.0, 120.5], [60.0, 60.0, 119.0]])
    assert not check.band_ok(_samples(high)[:, :, :], cable)[0]


def test_fast_path_agrees_with_fcl_on_random_swung_steps(world):
    check = SweptVehicleCheck(world.checker)
    rng = np.random.default_rng(4)
    n = 300
    p0 = world.space.sample(n, rng)
    p0[:, :2] = rng.uniform(-5, 45, (n, 2))  # near the buildings
    p0[:, 2] = rng.uniform(10, 40, n)
    move = rng.normal(0, 0.15, (n, 3))
    q = np.c_[rng.normal(0, 0.15, (n, 2)), -np.ones(n)]
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    states = np.stack([hover_state(n), hover_state(n)])
    states[0, :, 0:3], states[1, :, 0:3] = p0, p0 + move
    states[:, :, 6:9] = q
    cable = np.full(n, 0.8)
    fast = check.hits(states, cable)
    a, b, rad = check._geometry(states, cable)[:3]
    v = world.checker.vehicle
    assert np.allclose(rad, np.array([v.r_quad, v.r_load]) + SUBSTEP_SLACK)  # straight moves
    exact = check._capsules_hit(a, b, rad)
    assert fast.any() and not fast.all()
    assert np.array_equal(fast, exact)
    assert check.counts.fcl_states < n  # the distance query spared FCL most of them


def test_distance_memo_gives_the_verdicts_of_asking_every_step(world):
    """Flights past the 30 m block and through the thin wall, checked step by step with and
    without the memo (the distance's 1-Lipschitz bound): the same collisions and band
    verdicts, with far fewer distance queries."""
    from urban.rollout_checks import DistanceMemo

    rng = np.random.default_rng(9)
    n, steps = 40, 60
    start = np.c_[rng.uniform(-10, 30, n), rng.uniform(-20, 0, n), rng.uniform(10, 40, n)]
    velocity = np.c_[rng.normal(0, 0.1, n), np.full(n, 0.6), rng.normal(0, 0.05, n)]
    plain, memoised = SweptVehicleCheck(world.checker), SweptVehicleCheck(world.checker)
    memo = DistanceMemo.empty(n)
    cable = np.full(n, 0.8)
    seen_hit = np.zeros(n, dtype=bool)
    for k in range(steps):
        t = (k + np.linspace(0.0, 1.0, 11))[:, None, None]
        states = np.broadcast_to(hover_state(n), (11, n, 15)).copy()
        states[:, :, 0:3] = start[None] + t * velocity[None]
        swing = 0.3 * np.sin(0.2 * (k + np.linspace(0, 1, 11)))[:, None]
        states[:, :, 6] = np.sin(swing)
        states[:, :, 8] = -np.cos(swing)
        free_a, band_a = plain.step_free(states, cable)
        free_b, band_b = memoised.step_free(states, cable, memo)
        assert np.array_equal(free_a, free_b) and np.array_equal(band_a, band_b)
        assert np.array_equal(band_a, plain.band_ok(states, cable))
        seen_hit |= ~free_a
        if k == steps // 2:  # robots leaving the batch: the memo follows it
            keep = np.arange(0, n, 2)
            memo.select(keep)
            start, velocity, cable, seen_hit = (start[keep], velocity[keep], cable[keep],
                                                seen_hit[keep])
            n = len(keep)
    assert seen_hit.any() and not seen_hit.all()
    assert memoised.counts.distance_queries < 0.3 * plain.counts.distance_queries


def test_rollout_verdicts_do_not_depend_on_the_batch(world, net):
    a = np.array([[60.0, 60.0, 40.0], [-50.0, -50.0, 30.0], [30.0, 10.0, 25.0]])
    b = a + np.array([[8.0, 0.0, 1.0], [0.0, -10.0, 0.0], [-12.0, 0.0, 0.0]])  # last: into a wall
    cfg = RLPlannerConfig(n_rollouts=6, threshold=0.8, max_batch=64)
    planner = UrbanRollout(world, net, cfg, SMALL)
    together = planner.connect(a, b)
    alone = [UrbanRollout(world, net, cfg, SMALL).connect(a[i:i + 1], b[i:i + 1])
             for i in range(len(a))]
    for i, one in enumerate(alone):
        assert one.success_rate[0] == together.success_rate[i]
        assert one.ok[0] == together.ok[i]
    assert together.ok[0] and together.ok[1]
    assert not together.ok[2] and together.success_rate[2] == 0.0  # flies into the building
    assert 2.0 < together.cost[0] < 25.0  # mean flight time, s


def test_starts_and_arrivals(world, net):
    planner = UrbanRollout(world, net, RLPlannerConfig(n_rollouts=4), SMALL)
    start, goal = np.array([60.0, 60.0, 40.0]), np.array([60.0, 70.0, 40.0])
    planner.for_query(start, goal)
    n = 400
    sim = planner.make_simulator(n)
    starts = np.repeat([start, goal], n // 2, axis=0)
    goals = np.repeat([goal, start], n // 2, axis=0)
    sim.reset(starts, goals, None, keys=edge_keys(0, starts[:1], goals[:1], n))
    moving = np.linalg.norm(sim.sim.state[:, 3:6], axis=1) > 1e-9
    assert not moving[: n // 2].any()  # from the mission's start: at rest
    assert moving[n // 2:].all()  # elsewhere: from the hand-over pool
    assert not sim.sim.pass_through[: n // 2].any()  # to the delivery point: at rest
    assert sim.sim.pass_through[n // 2:].all()  # elsewhere pass-through
    speeds = np.linalg.norm(planner.pool[:, 3:6], axis=1)
    assert np.all(speeds <= 3.0 + 1e-6) and speeds.mean() > 0.5  # handed over in motion
    offsets = np.linalg.norm(planner.pool[:, 0:3], axis=1)  # where inside the 1 m radius
    assert offsets.max() <= 1.0 and offsets.mean() > 0.5
    moved = np.linalg.norm(sim.positions()[n // 2:] - goal, axis=1)
    assert moved.max() <= 1.0 and moved.mean() > 0.5  # starts where the switch would be
    half = SlungLoadBatch(n, pool=planner.pool, conditions=RolloutConditions(rest_share=0.5))
    half.reset(starts, goals, None, keys=edge_keys(0, starts[:1], goals[:1], n))
    assert 0.4 < (np.linalg.norm(half.sim.state[:, 3:6], axis=1) > 1e-9).mean() < 0.6


def test_select_keeps_the_remaining_flights_unchanged(world, net):
    starts = np.array([[60.0, 60.0, 40.0], [-50.0, -50.0, 30.0], [60.0, -60.0, 50.0]])
    goals = starts + np.array([6.0, 3.0, 0.0])
    keys = seed_keys(9, 3)
    full, part = SlungLoadBatch(3, SweptVehicleCheck(world.checker)), \
        SlungLoadBatch(3, SweptVehicleCheck(world.checker))
    obs_f = full.reset(starts, goals, None, keys=keys)
    obs_p = part.reset(starts, goals, None, keys=keys)
    for k in range(40):
        obs_f, *_ = full.step(net.act(obs_f))
        obs_p, *_ = part.step(net.act(obs_p))
        if k == 5:
            part.select(np.array([0, 2]))
            obs_p = obs_p[[0, 2]]
    assert np.allclose(part.positions(), full.positions()[[0, 2]], atol=1e-9)
    assert np.allclose(part.elapsed(), 2.0)


def test_substep_accelerations_are_far_under_the_slack_bound(world, net):
    sim = SlungLoadBatch(64, SweptVehicleCheck(world.checker), pool=None)
    rng = np.random.default_rng(0)
    starts = np.c_[rng.uniform(50, 90, (64, 2)), rng.uniform(20, 60, 64)]
    goals = starts + rng.normal(0, 6, (64, 3))
    obs = sim.reset(starts, goals, rng)
    worst = 0.0
    h = sim.task.physics_dt
    for _ in range(60):
        obs, *_ = sim.step(net.act(obs))
        s = sim.sim.substeps
        for pts in (s[:, :, 0:3], s[:, :, 0:3] + sim.sim.cable[None, :, None] * s[:, :, 6:9]):
            acc = np.linalg.norm(pts[2:] - 2 * pts[1:-1] + pts[:-2], axis=-1) / h ** 2
            worst = max(worst, float(acc.max()))
    assert worst < 0.2 * 8 * SUBSTEP_SLACK / h ** 2  # 320 m/s^2 allowed, 5x under it


def test_executive_passes_through_and_arrives_at_rest(world, net):
    path = np.array([[60.0, 60.0, 40.0], [66.0, 64.0, 41.0], [72.0, 60.0, 40.0],
                     [78.0, 66.0, 42.0]])
    sim = flight_simulator(world, 2)
    exe = Executive(switch_radius=1.0, goal_radius=0.5, time_limit=120.0,
                    arrive_on_success=True)
    res = exe.run(sim, net, [path, path[[0, 3]]], None, record=True, keys=seed_keys(1, 2),
                  finals=np.stack([path[-1], path[-1]]))
    assert np.all(res.outcome == REACHED)
    assert res.legs_done.tolist() == [3, 1]
    # arrived at rest: the last trace points barely move (speed under 0.3 m/s, 0.05 s apart)
    for trace in res.traces:
        assert np.linalg.norm(trace[-1] - path[-1]) < 0.5
        assert np.linalg.norm(trace[-1] - trace[-2]) < 0.3 * 0.05 + 1e-9
    # without the hook the same flight "arrives" on distance alone, earlier and moving
    plain = Executive(switch_radius=1.0, goal_radius=0.5, time_limit=120.0).run(
        flight_simulator(world, 1), net, [path[[0, 3]]], None, keys=seed_keys(1, 2)[1:],
        finals=path[-1:])
    assert plain.time[0] < res.time[1]


def test_executive_flight_does_not_depend_on_flights_that_end_before_it(world, net):
    """A flight's commands (the chained-flight wrapper's integral near its goal) are the same
    flown alone and beside a shorter flight that leaves the batch first."""
    long = np.array([[60.0, 60.0, 40.0], [66.0, 64.0, 41.0], [72.0, 60.0, 40.0]])
    short = np.array([[60.0, 60.0, 40.0], [62.0, 60.0, 40.0]])
    keys = seed_keys(3, 2)

    def fly(paths, k):
        exe = Executive(switch_radius=1.0, goal_radius=0.5, time_limit=120.0,
                        arrive_on_success=True)
        net.reset()
        return exe.run(flight_simulator(world, len(paths), agent=net), net, paths, None,
                       record=True, keys=k, finals=np.stack([p[-1] for p in paths]))

    both, alone = fly([short, long], keys), fly([long], keys[1:])
    assert np.all(both.outcome == REACHED) and alone.outcome[0] == REACHED
    assert both.time[0] < both.time[1]  # the short flight left the batch first
    assert both.time[1] == alone.time[0]
    assert np.allclose(both.traces[1], alone.traces[0], atol=1e-6)  # batched matmul rounding


def test_executive_reports_a_collision(world, net):
    path = np.array([[30.0, 10.0, 25.0], [12.0, 10.0, 25.0]])  # into the 30 m block
    res = Executive(switch_radius=1.0, goal_radius=0.5, arrive_on_success=True).run(
        flight_simulator(world, 1), net, [path], None, keys=seed_keys(2, 1), finals=path[-1:])
    assert res.outcome[0] != REACHED


def test_substeps_record_every_physics_step(net):
    from urban.dynamics import step as physics_step
    from urban.swingfree import SwingFreeSim, TaskConfig

    sim = SwingFreeSim(3, task=TaskConfig(noisy=False), record_substeps=True)
    rng = np.random.default_rng(0)
    obs = sim.reset(np.zeros((3, 3)), rng.normal(0, 5, (3, 3)), rng)
    before = sim.state.copy()
    actions = net.act(obs)
    sim.step(actions)
    assert sim.substeps.shape == (11, 3, 15)
    assert np.array_equal(sim.substeps[0], before) and np.array_equal(sim.substeps[-1], sim.state)
    a = np.clip(actions, -1, 1) * sim.task.action_scale
    again, _ = physics_step(before, a, sim.flown_params(), sim.task.physics_dt)
    assert np.allclose(sim.substeps[1], again)


def test_agent_name_changes_with_the_wrapper_settings(tmp_path):
    """The agent's name (in every PRM-RL fingerprint) covers its JSON, where the wrapper's
    settings live: a roadmap validated with other settings must not be reused."""
    import json
    import shutil

    from urban.policy import DEFAULT_POLICY

    stem = Path(DEFAULT_POLICY).with_suffix("")
    copy = tmp_path / "agent"
    for suffix in (".pt", ".json"):
        shutil.copy(stem.with_suffix(suffix), copy.with_suffix(suffix))
    same = load_agent(copy, shield=False).name
    assert same == load_agent(stem, shield=False).name
    meta = json.loads(copy.with_suffix(".json").read_text())
    meta["chained"]["pass_short"] = 0.0
    copy.with_suffix(".json").write_text(json.dumps(meta))
    assert load_agent(copy, shield=False).name != same
