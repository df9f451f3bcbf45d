"""The PRM-RL roadmap built on a local Ray of 2 workers is the single-process roadmap (same
seed): edges, costs and success rates bit for bit. Slow: starting Ray and its workers takes
about 10-20 s on the 2-core machine."""

import json

import numpy as np
import pytest
import torch

from cargo_prm import Roadmap
from indoor.prm_rl import RLPlannerConfig, load_policy, make_rl_planner, robot_for
from indoor.world import IndoorWorld

pytest.importorskip("ray")


@pytest.mark.slow
def test_two_ray_workers_build_the_single_process_roadmap():
    from cargo_prm.sharding import RayExecutor, ShardedPlanner

    torch.set_num_threads(1)
    world = IndoorWorld.load()
    planner = make_rl_planner(world, load_policy(None, robot=robot_for(world)),
                              RLPlannerConfig(n_rollouts=6, threshold=0.6, confidence=None))
    single = Roadmap.build(world.space, planner, 60, connection_distance=4.0, seed=3)
    with RayExecutor(workers=2) as executor:
        wrapped = ShardedPlanner(planner, executor, largest_shard=64)
        shard = Roadmap.build(world.space, wrapped, 60, connection_distance=4.0, seed=3)
    assert single.n_edges > 0 and single.stats["candidates"] > 0
    for key in ("nodes", "edges", "cost", "success_rate"):
        assert np.array_equal(getattr(shard, key), getattr(single, key))
    # the same rollouts ran, all on the workers (the local planner simulated only the first)
    assert wrapped.rollout_steps == planner.rollout_steps > 0


@pytest.mark.slow
def test_plan_with_two_ray_workers_answers_as_one_process(tmp_path, capsys):
    from tests.cli_helpers import run

    argv = ["indoor", "plan", "--local-planner", "rl", "--start", "3,3", "--goal", "9,4",
            "--nodes", "120", "--connection-distance", "3", "--rollouts", "6", "--confidence",
            "1", "--threshold", "0.8", "--lazy", "--quiet"]
    answers = []
    for extra in ([], ["--workers", "2"]):
        out_json = tmp_path / f"path{len(extra)}.json"
        code, out, _ = run(capsys, *argv, *extra, "--out", str(out_json))
        assert code == 0, out
        answers.append(json.loads(out_json.read_text())["waypoints"])
    assert answers[0] == answers[1]
