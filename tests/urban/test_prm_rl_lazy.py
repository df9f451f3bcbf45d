"""Lazy urban PRM-RL (urban/prm_rl_cli.py over cargo_prm.lazy): on a small scene, lazy and
eager validation answer the same queries with paths of the same reliability (and, for the
fastest path, the same expected flight time), rolling out fewer edges; long edges get leg
time-outs by their length; the edge estimate stays under the measured flight times."""

import numpy as np
import pytest

from cargo_prm import NoPathError
from cargo_prm.lazy import LazyRoadmap, QueryStats
from cargo_prm.local_planner import StraightLine
from tests.urban.conftest import box_scene
from urban.collision import AltitudeBand, UrbanChecker
from urban.prm_rl import (
    MAX_EDGE,
    RLPlannerConfig,
    RolloutConditions,
    SlungLoadBatch,
    UrbanRollout,
    load_agent,
)
from urban.prm_rl_cli import edge_estimate, rl_query
from urban.world import UrbanWorld

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def setting():
    # a 60 m lot, a 25 m tower and a wall, band 10-18 m
    scene = box_scene([(-30, -30, 0, -29, -29, 1), (29, 29, 0, 30, 30, 1),
                       (-5, -5, 0, 5, 5, 25), (15, -30, 0, 16, 5, 40)])
    checker = UrbanChecker(scene, band=AltitudeBand(10.0, 18.0))
    world = UrbanWorld(scene, checker, StraightLine(checker.space(), checker), {})
    planner = UrbanRollout(world, load_agent(shield=False),
                           RLPlannerConfig(n_rollouts=2, threshold=0.5, max_distance=25.0,
                                           seed=10_150),
                           RolloutConditions(pool_size=16))
    return world, planner


def test_lazy_and_eager_answer_with_the_same_reliability(setting):
    world, planner = setting
    args = dict(estimate=edge_estimate(), connection_distance=25.0, seed=10_151)
    eager = LazyRoadmap.build(world.space, planner, 24, **args)
    eager.validate_all(planner)
    lazy = LazyRoadmap.build(world.space, planner, 24, **args)
    assert np.array_equal(lazy.base.edges, eager.base.edges)
    starts = np.array([[-25.0, -25.0, 14.0], [-25.0, 20.0, 14.0], [25.0, -25.0, 13.0]])
    goals = np.array([[25.0, 25.0, 14.0], [25.0, -20.0, 14.0], [-25.0, 25.0, 14.0]])
    answered = 0
    for q, (start, goal) in enumerate(zip(starts, goals, strict=True)):
        planner.for_query(start, goal)
        # the fastest path (many small lazy rounds with a 5 m/s estimate) on one query only
        for objective in ("reliability", "cost") if q == 0 else ("reliability",):
            try:
                want = rl_query(eager, planner, start, goal, objective=objective, quiet=True)
            except NoPathError:
                with pytest.raises(NoPathError):
                    rl_query(lazy, planner, start, goal, objective=objective, quiet=True)
                continue
            stats = QueryStats()
            got = rl_query(lazy, planner, start, goal, objective=objective, quiet=True,
                           stats=stats)
            answered += 1
            assert got.success_probability == pytest.approx(want.success_probability)
            if objective == "cost":  # the estimate is a lower bound: the fastest path's time
                assert got.cost == pytest.approx(want.cost)
            assert stats.rounds >= 1
    assert answered >= 3
    assert lazy.n_validated < eager.n_validated  # fewer edges rolled out
    # every judged verdict is the eager one (the rollouts do not depend on the batch)
    judged = lazy.validated
    assert np.array_equal(lazy.ok[judged], eager.ok[judged])
    assert np.allclose(lazy.cost[judged & lazy.ok], eager.cost[judged & lazy.ok])
    # the estimate never exceeds a kept edge's measured mean flight time
    kept = eager.validated & eager.ok
    assert kept.any()
    assert np.all(eager.base.cost[kept] <= eager.cost[kept])


def test_verdicts_survive_the_roadmap_file(setting, tmp_path):
    world, planner = setting
    lazy = LazyRoadmap.build(world.space, planner, 24, estimate=edge_estimate(),
                             connection_distance=25.0, seed=10_151)
    start, goal = np.array([-25.0, -25.0, 14.0]), np.array([25.0, 25.0, 14.0])
    planner.for_query(start, goal)
    target = tmp_path / "r.npz"
    try:
        rl_query(lazy, planner, start, goal, objective="reliability", quiet=True,
                 roadmap_file=target)
    except NoPathError:
        pass
    assert lazy.n_validated > 0 and target.exists()
    again = LazyRoadmap.load(target, planner.fingerprint())
    assert again.n_validated == lazy.n_validated
    assert np.array_equal(again.ok, lazy.ok)


def test_leg_time_outs_grow_with_the_leg():
    c = RolloutConditions()
    assert c.leg_limit(15.0) == pytest.approx(30.0)
    assert c.leg_limit(60.0) == pytest.approx(60.0)
    sim = SlungLoadBatch(2, conditions=RolloutConditions(noisy=False))
    sim.reset(np.zeros((2, 3)), np.array([[10.0, 0.0, 0.0], [55.0, 0.0, 0.0]]), None,
              keys=np.arange(2, dtype=np.uint64))
    assert np.allclose(sim.limit, c.leg_limit(np.array([10.0, 55.0])))
    sim.set_goals(np.array([1]), np.array([[0.0, 30.0, 0.0]]))
    assert sim.limit[1] == pytest.approx(c.leg_limit(np.hypot(30.0, 0.0)))
    sim.select(np.array([1]))
    assert sim.limit.shape == (1,)


def test_no_edge_past_the_validated_range():
    with pytest.raises(Exception, match="at most 60"):
        RLPlannerConfig(max_distance=MAX_EDGE + 1)


def test_the_agents_name_covers_its_wrapper_settings(tmp_path):
    import json
    import shutil

    from urban.policy import DEFAULT_POLICY

    for name in ("a", "b"):
        shutil.copy(DEFAULT_POLICY.with_suffix(".pt"), tmp_path / f"{name}.pt")
    meta = json.loads(DEFAULT_POLICY.with_suffix(".json").read_text())
    (tmp_path / "a.json").write_text(json.dumps(meta))
    meta["chained"] = {**meta.get("chained", {}), "carrot": 12.0}
    (tmp_path / "b.json").write_text(json.dumps(meta))
    one, other = (load_agent(tmp_path / n, shield=False) for n in ("a", "b"))
    assert one.name != other.name  # a roadmap judged with other settings is not reused
    assert load_agent(tmp_path / "a", shield=False).name == one.name
