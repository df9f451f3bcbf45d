"""Trained swing-free policies as plain torch modules.

A policy ships as ``<name>.pt`` (a torch ``state_dict``, loaded with ``weights_only=True``) and
``<name>.json`` (architecture, training command, seed, metrics). No pickle is ever loaded.
"""

from __future__ import annotations

import json
import pickle  # only for its exception type: nothing is unpickled outside weights_only
from pathlib import Path

import numpy as np

from cargo_prm.errors import InputError
from cargo_prm.torch_policy import build_actor as build_actor  # re-exported
from urban.chained import ChainedConfig, ChainedFlight

POLICY_DIR = Path(__file__).resolve().parent / "policies"
DEFAULT_POLICY = POLICY_DIR / "swingfree_td3bc"


class TorchPolicy:
    """Batched deterministic actor: ``act(obs (B, k)) -> actions (B, m)`` in [-1, 1]."""

    def __init__(self, actor, meta: dict, name: str = "rl", wrapper: ChainedFlight | None = None):
        import torch

        self.actor = actor.eval()
        self.meta = meta
        self.name = name
        self._torch = torch
        if wrapper is None and meta.get("chained") is not None:
            wrapper = ChainedFlight(ChainedConfig.from_dict(meta["chained"]))
        self.wrapper = wrapper  # the chained-flight wrapper (urban.chained), if the card has one

    @classmethod
    def load(cls, stem: str | Path = DEFAULT_POLICY) -> TorchPolicy:
        import torch

        stem = Path(stem)
        stem = stem.with_suffix("") if stem.suffix in (".pt", ".json") else stem
        weights, meta_path = stem.with_suffix(".pt"), stem.with_suffix(".json")
        if not weights.is_file() or not meta_path.is_file():
            raise InputError(f"policy {stem} needs {weights.name} and {meta_path.name}; train "
                             "one with tools/train_swingfree.py")
        try:
            meta = json.loads(meta_path.read_text())
            actor = build_actor(int(meta["obs_dim"]), int(meta["act_dim"]),
                                [int(h) for h in meta["hidden"]])
            state = torch.load(weights, map_location="cpu", weights_only=True)
            actor.load_state_dict(state)
            policy = cls(actor, meta)
        except (OSError, ValueError, KeyError, TypeError, RuntimeError, EOFError,
                pickle.UnpicklingError) as exc:
            raise InputError(f"policy {stem} is unreadable ({exc.__class__.__name__}); "
                             "retrain it with tools/train_swingfree.py") from None
        return policy

    def act(self, obs: np.ndarray) -> np.ndarray:
        if self.wrapper is None:
            return self.network_act(obs)
        obs = np.atleast_2d(np.asarray(obs, dtype=np.float32))
        return self.wrapper.guard(obs, self.network_act(self.wrapper.observe(obs)))

    def network_act(self, obs: np.ndarray) -> np.ndarray:
        """The network alone on (B, k) observations as the wrapper shows them."""
        with self._torch.no_grad():
            # A policy trained on a shorter observation reads its leading entries.
            width = int(self.meta.get("obs_dim", np.shape(obs)[-1]))
            x = self._torch.as_tensor(np.asarray(obs, dtype=np.float32)[..., :width])
            return self.actor(x).numpy().astype(float)

    def reset(self, index=None) -> None:
        if self.wrapper is not None:
            self.wrapper.reset(index)


def export_sb3_actor(model, hidden: list[int]):
    """Copy an SB3 SAC or TD3 actor into :func:`build_actor`'s module."""
    import torch.nn as nn

    actor = build_actor(model.observation_space.shape[0], model.action_space.shape[0], hidden)
    src = model.actor
    if hasattr(src, "latent_pi"):  # SAC: latent_pi MLP, then mu (Linear), squashed by tanh
        linears = [m for m in src.latent_pi if isinstance(m, nn.Linear)] + [src.mu]
    else:  # TD3: mu = Sequential(Linear, ReLU, ..., Linear, Tanh)
        linears = [m for m in src.mu if isinstance(m, nn.Linear)]
    targets = [m for m in actor if isinstance(m, nn.Linear)]
    for dst, s in zip(targets, linears, strict=True):
        dst.load_state_dict(s.state_dict())
    return actor
