"""The diff-drive env: gymnasium checker, the batched VecEnv, batched == per-robot simulation,
per-robot noise keys, training maps and task sampling."""

import hashlib

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import indoor
from indoor.nav_env import DiffDriveNavEnv, DiffDriveVecEnv
from indoor.nav_sim import DiffDriveSim
from indoor.training_maps import TaskSampler, training_map
from indoor.world import IndoorWorld


def test_env_is_registered_on_import_and_passes_the_checker():
    assert indoor.DIFFDRIVE_ENV_ID in gym.registry
    env = gym.make("cargo_prm/DiffDriveNav-v0")
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=3)
    again, _ = env.reset(seed=3)
    assert np.array_equal(obs, again) and obs.shape == (12,)


def test_episode_ends_on_collision_and_on_success():
    env = DiffDriveNavEnv(maps=[training_map(2)])
    env.reset(seed=0, options={"start": [1.0, 1.0], "goal": [1.0, 1.2], "heading": np.pi / 2})
    _, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0]))
    assert info["is_success"] and terminated and not truncated and reward > 1.0
    env.reset(seed=0, options={"start": [0.5, 5.0], "goal": [5.0, 5.0], "heading": np.pi})
    for _ in range(20):  # drive into the west wall (cells x < 0.2 m)
        _, reward, terminated, _, info = env.step(np.array([1.0, 0.0]))
        if terminated:
            break
    assert info["collision"] and reward < -1.0


def test_vec_env_steps_all_robots_and_resets_finished_ones():
    env = DiffDriveVecEnv(16, seed=0, maps=[training_map(s) for s in range(4)])
    obs = env.reset()
    assert obs.shape == (16, 12)
    rng = np.random.default_rng(0)
    finished = 0
    for _ in range(300):
        obs, reward, done, infos = env.step(rng.uniform(-1, 1, (16, 2)))
        assert obs.shape == (16, 12) and reward.shape == (16,)
        for i in np.flatnonzero(done):
            assert "terminal_observation" in infos[i]
            finished += 1
    assert finished > 0 and len(env.episodes) == finished


def test_batched_simulation_equals_per_robot_simulation():
    world = IndoorWorld.load()
    rng = np.random.default_rng(5)
    starts = np.array([[3.0, 3.0], [23.0, 20.0], [10.0, 12.0], [5.0, 22.0]])
    goals = starts[::-1].copy()
    keys = np.array([11, 22, 33, 44], dtype=np.uint64)
    actions = rng.uniform(-1, 1, (60, 4, 2))
    batch = DiffDriveSim([world.raw], 4)
    batch.reset(starts, goals, None, keys=keys)
    traj = []
    for a in actions:
        r = batch.advance(a)
        traj.append((batch.pose.copy(), r.obs.copy(), r.collision.copy()))
    for i in range(4):
        one = DiffDriveSim([world.raw], 1)
        one.reset(starts[i:i + 1], goals[i:i + 1], None, keys=keys[i:i + 1])
        for step, a in enumerate(actions):
            r = one.advance(a[i:i + 1])
            pose, obs, hit = traj[step]
            assert np.array_equal(one.pose[0], pose[i])
            assert np.array_equal(r.obs[0], obs[i]) and r.collision[0] == hit[i]


def test_dropping_finished_robots_keeps_the_others_unchanged():
    world = IndoorWorld.load()
    starts = np.array([[3.0, 3.0], [10.0, 12.0], [5.0, 22.0]])
    keys = np.array([1, 2, 3], dtype=np.uint64)
    full, part = DiffDriveSim([world.raw], 3), DiffDriveSim([world.raw], 3)
    full.reset(starts, starts + 2, None, keys=keys)
    part.reset(starts, starts + 2, None, keys=keys)
    a = np.full((3, 2), 0.3)
    for _ in range(5):
        full.advance(a)
        part.advance(a)
    part.select(np.array([0, 2]))
    for _ in range(5):
        rf, rp = full.advance(a), part.advance(a[:2])
    assert np.array_equal(rp.obs, rf.obs[[0, 2]]) and np.array_equal(part.pose, full.pose[[0, 2]])


def test_training_maps_are_seeded_and_differ_from_the_evaluation_maps():
    a, b = training_map(4), training_map(4)
    assert np.array_equal(a.occupied, b.occupied)
    assert not np.array_equal(training_map(5).occupied, a.occupied)
    kinds = {training_map(s).source.split()[2] for s in range(12)}
    assert kinds == {"rooms", "corridors", "clutter"}


def _resampled(grid: np.ndarray, factor: int) -> np.ndarray:
    """Each cell becomes factor x factor cells (a coarser grid at a finer resolution)."""
    return np.repeat(np.repeat(grid, factor, axis=0), factor, axis=1)


def _contains(big: np.ndarray, small: np.ndarray) -> bool:
    """Whether ``small`` equals some window of ``big`` (occupancy grids of one resolution);
    windows whose occupied-cell count differs (integral image) are skipped unread."""
    h, w = small.shape
    if h > big.shape[0] or w > big.shape[1]:
        return False
    s = np.zeros((big.shape[0] + 1, big.shape[1] + 1), dtype=np.int64)
    s[1:, 1:] = big.astype(np.int64).cumsum(0).cumsum(1)
    counts = s[h:, w:] - s[:-h, w:] - s[h:, :-w] + s[:-h, :-w]
    return any(np.array_equal(big[i:i + h, j:j + w], small)
               for i, j in zip(*np.nonzero(counts == small.sum()), strict=True))


def test_contains_finds_a_window_and_only_an_equal_one():
    big = np.random.default_rng(0).random((40, 50)) < 0.3
    assert _contains(big, big[7:27, 11:41]) and _contains(big, big)
    other = big[7:27, 11:41].copy()
    other[3, 4] = ~other[3, 4]
    assert not _contains(big, other)


def test_no_training_or_selection_map_equals_or_contains_an_evaluation_map():
    from indoor.agent_eval import SELECTION_MAP_SEEDS
    from indoor.evaluation import HELD_OUT_MAPS, scenes_dir
    from indoor.nav_env import TRAIN_MAP_SEEDS
    from indoor.training_maps import TRAIN_RES

    generated = [training_map(s) for s in [*TRAIN_MAP_SEEDS, *SELECTION_MAP_SEEDS]]
    digests = {hashlib.sha256(m.occupied.tobytes()).hexdigest() for m in generated}
    assert len(digests) == len(generated)  # 80 distinct maps
    for name in HELD_OUT_MAPS:
        held = IndoorWorld.load(scenes_dir() / name).raw
        assert hashlib.sha256(held.occupied.tobytes()).hexdigest() not in digests
        ratio = held.resolution / TRAIN_RES
        for m in generated:
            if ratio >= 1:  # env1-3 (1 m cells) at 0.2 m: inside a 32 m training map?
                assert not _contains(m.occupied, _resampled(held.occupied, round(ratio))), name
            else:  # the office (0.1 m, 100 x 60 m): a training map inside it?
                factor = round(1 / ratio)
                assert not _contains(held.occupied, _resampled(m.occupied, factor)), name


def test_task_sampler_keeps_distances_and_regions():
    maps = [training_map(s) for s in range(3)]
    sampler = TaskSampler(maps, clearance=0.35, min_distance=1.0, max_distance=10.0)
    starts, goals, midx = sampler.sample(500, np.random.default_rng(0))
    d = np.linalg.norm(goals - starts, axis=1)
    assert d.min() > 0.8 and d.max() < 10.2 and set(midx.tolist()) <= {0, 1, 2}
    sim = DiffDriveSim(maps, 500)
    assert not sim.collides(starts, starts, map_idx=midx).any()
    assert not sim.collides(goals, goals, map_idx=midx).any()


def test_maps_of_other_shapes_cannot_share_a_batch():
    from cargo_prm.errors import InputError

    with pytest.raises(InputError):
        DiffDriveSim([training_map(0), IndoorWorld.load().raw], 2)


def test_the_edge_task_starts_episodes_in_handover_states():
    from indoor.nav_sim import Handover

    maps = [training_map(s) for s in range(2)]
    env = DiffDriveVecEnv(64, seed=4, maps=maps, handover=Handover(), min_distance=0.5,
                          max_distance=3.5, margin=0.05)
    obs = env.reset()
    sim = env.sim
    d = np.linalg.norm(sim.goal - sim.pose[:, :2], axis=1)
    assert d.max() <= 3.5 + 0.5 + 1e-9 and d.min() >= 0.5 - 0.5 - 1e-9
    assert np.any(sim.prev_cmd[:, 0] > 0)  # moving at the handover
    assert np.allclose(obs[:, 3], sim.prev_cmd[:, 0] / sim.robot.v_max, atol=1e-6)
    rel = sim.goal - sim.pose[:, :2]
    off = np.abs(np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - sim.pose[:, 2]))))
    assert np.mean(off < np.pi / 2) > 0.6  # mostly heading towards the goal, not uniformly
    for _ in range(40):  # resets of finished robots draw handover states too
        obs, _, done, _ = env.step(np.tile([1.0, 0.0], (64, 1)))
    assert len(env.episodes) > 0
