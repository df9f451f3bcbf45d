"""Urban PRM-RL edges rolled out on a local Ray of 2 workers give the single-process roadmap
(same seed): verdicts, costs and success rates bit for bit; ``urban plan --workers 2`` answers
as one process. Slow: starting Ray and its workers takes 10-20 s on the 2-core machine."""

import json

import numpy as np
import pytest

from cargo_prm.lazy import LazyRoadmap
from cargo_prm.local_planner import StraightLine
from tests.urban.conftest import box_scene
from urban.collision import AltitudeBand, UrbanChecker
from urban.prm_rl import RLPlannerConfig, RolloutConditions, UrbanRollout, load_agent
from urban.prm_rl_cli import edge_estimate
from urban.world import UrbanWorld

pytest.importorskip("ray")
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _planner():
    scene = box_scene([(-30, -30, 0, -29, -29, 1), (29, 29, 0, 30, 30, 1),
                       (-5, -5, 0, 5, 5, 25)])
    checker = UrbanChecker(scene, band=AltitudeBand(10.0, 18.0))
    world = UrbanWorld(scene, checker, StraightLine(checker.space(), checker), {})
    return world, UrbanRollout(world, load_agent(shield=False),
                               RLPlannerConfig(n_rollouts=2, threshold=0.5, max_distance=25.0,
                                               seed=10_160),
                               RolloutConditions(pool_size=16))


@pytest.mark.slow
def test_two_ray_workers_validate_the_single_process_roadmap():
    from cargo_prm.sharding import RayExecutor, ShardedPlanner

    world, planner = _planner()
    args = dict(estimate=edge_estimate(), connection_distance=25.0, seed=10_161)
    single = LazyRoadmap.build(world.space, planner, 16, **args)
    single.validate_all(planner)
    with RayExecutor(workers=2) as executor:
        wrapped = ShardedPlanner(_planner()[1], executor, largest_shard=16)
        shard = LazyRoadmap.build(world.space, wrapped, 16, **args)
        shard.validate_all(wrapped)
    assert single.n_candidates > 0 and single.complete and shard.complete
    assert np.array_equal(single.base.edges, shard.base.edges)
    for key in ("ok", "cost", "success_rate"):
        assert np.array_equal(getattr(shard, key), getattr(single, key))
    assert wrapped.rollout_steps > 0  # the workers rolled them out


@pytest.mark.slow
def test_plan_with_two_ray_workers_answers_as_one_process(tmp_path, capsys):
    from tests.cli_helpers import run

    argv = ["urban", "plan", "--scene", "training_block", "--alt-band", "10,40", "--nodes",
            "80", "--connection-distance", "25", "--local-planner", "rl", "--rollouts", "2",
            "--no-shield", "--validation", "lazy", "--objective", "reliability", "--quiet"]
    answers = []
    for extra in ([], ["--workers", "2"]):
        out = tmp_path / f"m{len(extra)}.geojson"
        code, text, err = run(capsys, *argv, *extra, "--out", str(out))
        assert code == 0, text + err
        answers.append(json.loads(out.read_text()))
    assert answers[0] == answers[1]
