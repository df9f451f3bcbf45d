"""Plain torch policies: SB3 actor export/import round trips, weights_only loading."""

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from cargo_prm.errors import InputError
from cargo_prm.torch_policy import TorchPolicy, build_actor, export_sb3_actor, import_into_sb3


class BoxEnv(gym.Env):
    """Any env with 3 observations and 2 actions in [-1, 1] (SB3 only reads its spaces)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(3, np.float32), {}

    def step(self, action):
        return np.zeros(3, np.float32), 0.0, True, False, {}


@pytest.mark.parametrize("algo", ["DDPG", "TD3", "SAC"])
def test_sb3_predict_equals_the_exported_actor(algo):
    import stable_baselines3 as sb3

    env = BoxEnv()
    model = getattr(sb3, algo)("MlpPolicy", env, buffer_size=1, seed=0, device="cpu",
                               policy_kwargs=dict(net_arch=[16, 16]))
    actor = export_sb3_actor(model, [16, 16])
    obs = np.random.default_rng(0).uniform(-1, 1, (5, 3)).astype(np.float32)
    want, _ = model.predict(obs, deterministic=True)
    got = TorchPolicy(actor, {}).act(obs)
    assert np.allclose(got, want, atol=1e-6)
    other = getattr(sb3, algo)("MlpPolicy", env, buffer_size=1, seed=1, device="cpu",
                               policy_kwargs=dict(net_arch=[16, 16]))
    import_into_sb3(other, actor)
    assert np.allclose(other.predict(obs, deterministic=True)[0], want, atol=1e-6)


def test_load_round_trip_and_missing_files(tmp_path):
    actor = build_actor(4, 2, [8])
    torch.save(actor.state_dict(), tmp_path / "p.pt")
    (tmp_path / "p.json").write_text(json.dumps({"obs_dim": 4, "act_dim": 2, "hidden": [8]}))
    policy = TorchPolicy.load(tmp_path / "p")
    x = np.ones((3, 4), dtype=np.float32)
    assert np.allclose(policy.act(x), actor(torch.as_tensor(x)).detach().numpy())
    with pytest.raises(InputError, match="needs q.pt and q.json"):
        TorchPolicy.load(tmp_path / "q")


@pytest.mark.parametrize("algo", ["DDPG", "TD3", "SAC", "TD3BC"])
def test_sb3_model_with_predicts_the_actor(algo):
    from cargo_prm.torch_policy import sb3_model_with

    torch.manual_seed(0)
    actor = build_actor(3, 2, [8, 8])
    model = sb3_model_with(actor, algo, BoxEnv())
    obs = np.random.default_rng(1).uniform(-1, 1, (4, 3)).astype(np.float32)
    want = TorchPolicy(actor, {}).act(obs)
    got, _ = model.predict(obs, deterministic=True)
    assert np.allclose(got, want, atol=1e-6)
    with pytest.raises(InputError, match="PPO"):
        sb3_model_with(actor, "PPO", BoxEnv())
