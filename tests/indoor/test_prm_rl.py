"""PRM-RL on the indoor robot: verdicts independent of batching, determinism, acceptance by a
confidence bound, and edges the straight line cannot give."""

import numpy as np

from cargo_prm import Roadmap, query
from cargo_prm.rollout import PolicyRollout, lower_confidence_bound
from indoor.prm_rl import RLPlannerConfig, make_sim_factory
from indoor.world import IndoorWorld
from tests.indoor.nav_helpers import GoToGoal


def _planner(world, **kw):
    c = RLPlannerConfig(**{"n_rollouts": 8, "threshold": 0.6, "confidence": 0.9, **kw})
    return PolicyRollout(world.space, world.checker, make_sim_factory(world), GoToGoal(),
                         n_rollouts=c.n_rollouts, threshold=c.threshold,
                         max_distance=c.max_distance, seed=c.seed, max_batch=c.max_batch,
                         name="go-to-goal", confidence=c.confidence, check_states=False)


def _edges(world, m, seed=0):
    rng = np.random.default_rng(seed)
    free = world.raw.cell_center(*np.nonzero(~world.inflated.occupied)[::-1])
    a = free[rng.integers(len(free), size=m)]
    b = a + rng.uniform(-4.0, 4.0, size=(m, 2))
    keep = world.checker.points_free(b)
    return a[keep], b[keep]


def test_verdicts_do_not_depend_on_which_edges_share_the_batch():
    world = IndoorWorld.load()
    a, b = _edges(world, 120)
    together = _planner(world, max_batch=4096).connect(a, b)
    small = _planner(world, max_batch=24).connect(a, b)  # 3 edges per batch
    alone = [_planner(world).connect(a[i:i + 1], b[i:i + 1]) for i in range(0, len(a), 7)]
    assert np.array_equal(together.success_rate, small.success_rate)
    assert np.array_equal(together.ok, small.ok)
    assert np.allclose(together.cost[together.ok], small.cost[small.ok])
    assert np.array_equal(together.success_rate[::7], [e.success_rate[0] for e in alone])
    shuffled = np.random.default_rng(1).permutation(len(a))
    again = _planner(world).connect(a[shuffled], b[shuffled])
    assert np.array_equal(again.success_rate, together.success_rate[shuffled])
    # the noise matters: another seed changes the flight times
    other = _planner(world, seed=9).connect(a, b)
    both = together.ok & other.ok
    assert 0 < np.mean(together.ok) < 1 and not np.allclose(other.cost[both],
                                                            together.cost[both])


def test_same_seed_same_roadmap():
    world = IndoorWorld.load()
    maps = [Roadmap.build(world.space, _planner(world), 60, connection_distance=4.0, seed=2)
            for _ in range(2)]
    assert maps[0].directed and maps[0].n_edges > 0
    assert np.array_equal(maps[0].edges, maps[1].edges)
    assert np.array_equal(maps[0].cost, maps[1].cost)


def test_acceptance_is_a_lower_confidence_bound():
    lcb = lower_confidence_bound(np.array([28, 29, 30]), 30, 0.95)
    assert np.allclose(lcb, [0.8047, 0.8514, 0.9050], atol=1e-4)
    world = IndoorWorld.load()
    planner = _planner(world, n_rollouts=30, threshold=0.85, confidence=0.95)
    assert planner.accept(np.array([28, 29, 30])).tolist() == [False, True, True]
    bare = _planner(world, n_rollouts=30, threshold=0.85, confidence=None)
    assert bare.accept(np.array([25, 26])).tolist() == [False, True]


def test_the_rule_keeps_from_the_clopper_pearson_minimal_success_count():
    """For several N, thresholds and levels, the least success count the planner accepts is
    the least k whose exact (Clopper-Pearson) lower bound, computed by scipy's binomtest, reaches
    the threshold; equivalently the least k with P(X >= k | p = threshold) <= 1 - confidence,
    so an edge at the threshold is falsely kept with probability at most 1 - confidence."""
    from scipy.stats import binom, binomtest

    world = IndoorWorld.load()
    for n, threshold, confidence in [(10, 0.7, 0.9), (20, 0.85, 0.95), (30, 0.85, 0.95),
                                     (50, 0.9, 0.95), (30, 0.6, 0.5)]:
        planner = _planner(world, n_rollouts=n, threshold=threshold, confidence=confidence)
        kept = planner.accept(np.arange(n + 1))
        k_min = int(np.argmax(kept))
        assert kept[k_min:].all() and not kept[:k_min].any()
        # the two-sided exact interval at level 2c - 1 has the one-sided level-c lower bound
        lows = [binomtest(k, n).proportion_ci(2 * confidence - 1, method="exact").low
                for k in range(n + 1)]
        assert k_min == next(k for k, low in enumerate(lows) if low >= threshold - 1e-12)
        assert k_min == next(k for k in range(n + 1)
                             if binom.sf(k - 1, n, threshold) <= 1 - confidence + 1e-12)


def test_rollout_edges_go_where_straight_lines_cannot_and_answer_queries():
    world = IndoorWorld.load()
    planner = _planner(world)
    start, goal = np.array([3.0, 3.0]), np.array([23.0, 23.0])
    roadmap = Roadmap.build(world.space, planner, 200, connection_distance=4.0, seed=0)
    path = query(roadmap, planner, start, goal)
    assert np.all(path.edge_success >= 0.6)
    assert np.allclose(path.waypoints[0], start) and np.allclose(path.waypoints[-1], goal)


def test_probe_first_keeps_the_same_edges_at_the_same_costs_for_fewer_rollout_steps():
    world = IndoorWorld.load()
    a, b = _edges(world, 150, seed=3)
    probed, plain = _planner(world), _planner(world)
    plain.probe = False
    with_probe, without = probed.connect(a, b), plain.connect(a, b)
    assert 0 < with_probe.ok.sum() < len(a)  # some edges kept, some refused
    assert np.array_equal(with_probe.ok, without.ok)
    assert np.allclose(with_probe.cost[with_probe.ok], without.cost[without.ok])
    assert np.array_equal(with_probe.success_rate[with_probe.ok],
                          without.success_rate[without.ok])
    assert probed.rollout_steps < plain.rollout_steps


def test_rollouts_start_in_the_executives_handover_states():
    from indoor.nav_sim import Handover

    world = IndoorWorld.load()
    handover = Handover(switch_radius=0.5, max_turn=np.pi / 2, heading_sigma=0.1)
    a, b = _edges(world, 400, seed=5)
    keys = np.arange(len(a), dtype=np.uint64) * np.uint64(977) + np.uint64(3)
    sim = make_sim_factory(world, handover=handover)(len(a))
    sim.reset(a, b, None, keys=keys)
    start, heading = sim.pose[:, :2].copy(), sim.pose[:, 2].copy()
    back = np.linalg.norm(a - start, axis=1)
    assert back.max() < 0.5 and np.mean(back > 0.1) > 0.5  # short of a, mostly not on it
    moved = back > 1e-9
    approach = np.arctan2(*(a - start)[moved][:, ::-1].T)
    bearing = np.arctan2(*(b - a)[moved][:, ::-1].T)
    turn = np.abs(np.angle(np.exp(1j * (approach - bearing))))
    assert turn.max() <= np.pi / 2 + 1e-9 and turn.max() > 1.2  # the whole cone, no more
    err = np.abs(np.angle(np.exp(1j * (heading[moved] - approach))))
    assert err.max() < 0.6 and 0.03 < err.mean() < 0.15  # heading along the approach
    assert (sim.prev_cmd[:, 0] >= 0).all() and (sim.prev_cmd[:, 0] <= sim.robot.v_max).all()
    # the way from the start to a is free (else the robot starts on a)
    assert not sim.collides(start, a).any()
    # a pure function of the keys
    again = make_sim_factory(world, handover=handover)(len(a))
    again.reset(a, b, None, keys=keys)
    assert np.array_equal(again.pose, sim.pose)
    # without a handover the robot starts on a
    plain = make_sim_factory(world)(len(a))
    plain.reset(a, b, None, keys=keys)
    assert np.array_equal(plain.pose[:, :2], a)


def test_a_start_backed_into_a_wall_moves_onto_the_node():
    from indoor.nav_sim import Handover
    from indoor.occupancy import OccupancyMap

    occ = np.zeros((50, 50), dtype=bool)  # 5 m x 5 m at 0.1 m, a wall along the bottom
    occ[:10] = True
    world = IndoorWorld.from_map(OccupancyMap(occ, resolution=0.1), 0.2)
    a = np.tile([2.5, 1.0 + 0.2 + 0.15], (64, 1))  # 0.15 m clear of the wall
    b = a + [0.0, 3.0]  # leading away from it: the approach comes from the wall's side
    assert world.checker.points_free(a).all()
    sim = make_sim_factory(world, handover=Handover(max_turn=0.01))(64)
    sim.reset(a, b, None, keys=np.arange(64, dtype=np.uint64) + np.uint64(11))
    back = np.linalg.norm(sim.pose[:, :2] - a, axis=1)
    assert not sim.collides(sim.pose[:, :2], a).any()
    assert (back[back > 0] < 0.15).all()  # only starts that stay clear of the wall are short
    assert np.mean(back == 0) > 0.5  # most draws (0.15-0.5 m back) would hit it: on a


def test_the_rl_planners_fingerprint_names_its_handover():
    from dataclasses import replace

    from indoor.prm_rl import make_rl_planner

    world = IndoorWorld.load()
    c = RLPlannerConfig()
    policy = GoToGoal()
    policy.name = "go-to-goal"
    one = make_rl_planner(world, policy, c)
    other = make_rl_planner(world, policy, replace(c, handover=replace(
        c.handover, max_turn=1.0)))
    assert one.fingerprint() != other.fingerprint()


def test_eval_prm_reports_on_a_seed_never_used_to_choose_its_settings():
    from indoor.seeds import PRM_REPORT_SEED, PRM_SELECTION_SEEDS

    assert PRM_REPORT_SEED not in PRM_SELECTION_SEEDS
