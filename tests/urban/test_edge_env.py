"""The per-edge gymnasium peer of urban PRM-RL edge validation (urban/edge_env.py): one
rollout at a time through the env and an SB3 model's predict gives the batched validator's
verdicts, success counts and costs exactly (same keyed noise, starts, checks)."""

import numpy as np
import pytest

from cargo_prm.keyed_noise import edge_keys
from cargo_prm.local_planner import StraightLine
from cargo_prm.peer_loop import per_edge_loop
from tests.urban.conftest import box_scene
from urban.collision import AltitudeBand, UrbanChecker
from urban.edge_env import UrbanEdgeEnv, peer
from urban.prm_rl import RLPlannerConfig, RolloutConditions, UrbanRollout, load_agent
from urban.world import UrbanWorld

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture(scope="module")
def planner():
    scene = box_scene([(-100, -100, 0, -98, -98, 1), (98, 98, 0, 100, 100, 1),
                       (0, 0, 0, 20, 20, 30), (40, -50, 0, 40.1, 50, 60)])
    checker = UrbanChecker(scene, band=AltitudeBand(10.0, 120.0))
    world = UrbanWorld(scene, checker, StraightLine(checker.space(), checker), {})
    cfg = RLPlannerConfig(n_rollouts=6, threshold=0.8, max_batch=64, max_distance=15.0)
    return UrbanRollout(world, load_agent(shield=False), cfg, RolloutConditions(pool_size=16))


EDGES_A = np.array([[60.0, 60.0, 40.0], [-50.0, -50.0, 30.0], [30.0, 10.0, 25.0]])
EDGES_B = EDGES_A + np.array([[8.0, 0.0, 1.0], [0.0, -10.0, 0.0], [-12.0, 0.0, 0.0]])
# the last edge flies into the 30 m building


def test_per_edge_gym_loop_gives_the_batched_verdicts_exactly(planner):
    batched = planner.connect(EDGES_A, EDGES_B)
    env, model = peer(planner, planner.agent)
    n = planner.n_rollouts
    loop = per_edge_loop(env, model, EDGES_A, EDGES_B, planner.seed, n,
                         planner.min_successes())
    assert np.array_equal(planner.accept(loop.wins), batched.ok)
    assert list(batched.ok) == [True, True, False]
    kept = batched.ok
    assert np.array_equal(loop.wins[kept], np.rint(batched.success_rate[kept] * n))
    assert np.array_equal(loop.cost()[kept], batched.cost[kept])  # same flights, same times
    assert loop.wins[2] == 0 and loop.rollouts[2] < n  # refused once it cannot pass


def test_sb3_model_flies_the_wrapped_network_and_the_env_reports_the_wall(planner):
    env, model = peer(planner, planner.agent)
    net = planner.agent
    key = int(edge_keys(planner.seed, EDGES_A[2:], EDGES_B[2:], 1)[0])
    obs, _ = env.reset(options={"start": EDGES_A[2], "goal": EDGES_B[2], "key": key})
    net.reset()
    want = net.act(env.last_raw)  # TorchPolicy: its chained wrapper around the network
    action, _ = model.predict(obs, deterministic=True)
    assert obs.shape == (net.meta["obs_dim"],)
    assert np.allclose(env.chained.guard(env.last_raw, action[None]), want, atol=1e-6)
    info = {}
    for _ in range(2000):
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert terminated and not info["is_success"] and info["collided"]
    assert 0.0 < info["time"] < 30.0


def test_edge_env_needs_a_start_and_a_goal():
    env = UrbanEdgeEnv()
    with pytest.raises(ValueError, match="start"):
        env.reset(options={"goal": [1.0, 0.0, 0.0]})
    obs, _ = env.reset(seed=3, options={"start": [0.0, 0.0, 20.0], "goal": [5.0, 0.0, 20.0]})
    assert obs.shape == env.observation_space.shape
