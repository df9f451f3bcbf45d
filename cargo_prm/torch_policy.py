"""Trained policies as plain torch modules (robot-agnostic).

A policy ships as ``<stem>.pt`` (a torch ``state_dict``, loaded with ``weights_only=True``) and
``<stem>.json`` (architecture, robot, observation layout, training command, seeds, metrics).
Nothing is ever unpickled. The robot package checks that the JSON describes its robot.
"""

from __future__ import annotations

import json
import pickle  # only for its exception type: nothing is unpickled outside weights_only
from pathlib import Path

import numpy as np

from cargo_prm.errors import InputError


def build_actor(obs_dim: int, act_dim: int, hidden: list[int]):
    """MLP with ReLU hidden layers and a tanh output (the deterministic DDPG/TD3/SAC actor)."""
    import torch.nn as nn

    layers, last = [], obs_dim
    for width in hidden:
        layers += [nn.Linear(last, width), nn.ReLU()]
        last = width
    layers += [nn.Linear(last, act_dim), nn.Tanh()]
    return nn.Sequential(*layers)


def export_sb3_actor(model, hidden: list[int]):
    """Copy an SB3 DDPG, TD3 or SAC actor (its deterministic action) into
    :func:`build_actor`'s module."""
    import torch.nn as nn

    actor = build_actor(model.observation_space.shape[0], model.action_space.shape[0], hidden)
    src = model.actor
    if hasattr(src, "latent_pi"):  # SAC: latent_pi MLP, then mu (Linear), squashed by tanh
        linears = [m for m in src.latent_pi if isinstance(m, nn.Linear)] + [src.mu]
    else:  # DDPG/TD3: mu = Sequential(Linear, ReLU, ..., Linear, Tanh)
        linears = [m for m in src.mu if isinstance(m, nn.Linear)]
    targets = [m for m in actor if isinstance(m, nn.Linear)]
    for dst, s in zip(targets, linears, strict=True):
        dst.load_state_dict(s.state_dict())
    return actor


def import_into_sb3(model, actor) -> None:
    """Copy a :func:`build_actor` module into an SB3 DDPG, TD3 or SAC model's actor (the
    inverse of :func:`export_sb3_actor`), so that ``model.predict(obs, deterministic=True)``
    computes the same actions."""
    import torch.nn as nn

    dst = model.actor
    if hasattr(dst, "latent_pi"):
        targets = [m for m in dst.latent_pi if isinstance(m, nn.Linear)] + [dst.mu]
    else:
        targets = [m for m in dst.mu if isinstance(m, nn.Linear)]
    sources = [m for m in actor if isinstance(m, nn.Linear)]
    for d, s in zip(targets, sources, strict=True):
        d.load_state_dict(s.state_dict())


class TorchPolicy:
    """Batched deterministic actor: ``act(obs (B, k)) -> actions (B, m)`` in [-1, 1]."""

    def __init__(self, actor, meta: dict, name: str = "rl") -> None:
        import torch

        self.actor = actor.eval()
        self.meta = meta
        self.name = name
        self._torch = torch

    @classmethod
    def load(cls, stem: str | Path, hint: str = "train one first") -> TorchPolicy:
        """Load ``<stem>.pt`` + ``<stem>.json``; a missing or broken file is an
        :class:`InputError` naming it (``hint`` says how to make one)."""
        import torch

        stem = Path(stem)
        stem = stem.with_suffix("") if stem.suffix in (".pt", ".json") else stem
        weights, meta_path = stem.with_suffix(".pt"), stem.with_suffix(".json")
        if not weights.is_file() or not meta_path.is_file():
            raise InputError(f"policy {stem} needs {weights.name} and {meta_path.name}; {hint}")
        try:
            meta = json.loads(meta_path.read_text())
            actor = build_actor(int(meta["obs_dim"]), int(meta["act_dim"]),
                                [int(h) for h in meta["hidden"]])
            state = torch.load(weights, map_location="cpu", weights_only=True)
            actor.load_state_dict(state)
        except (OSError, ValueError, KeyError, TypeError, RuntimeError, EOFError,
                pickle.UnpicklingError) as exc:
            raise InputError(f"policy {stem} is unreadable ({exc.__class__.__name__}); "
                             f"{hint}") from None
        return cls(actor, meta, name=stem.name)

    def act(self, obs: np.ndarray) -> np.ndarray:
        with self._torch.no_grad():
            x = self._torch.as_tensor(np.asarray(obs, dtype=np.float32))
            return self.actor(x).numpy().astype(float)
