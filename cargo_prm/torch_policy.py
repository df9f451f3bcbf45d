"""Trained policies as plain torch modules (robot-agnostic).

A policy ships as ``<stem>.pt`` (a torch ``state_dict``, loaded with ``weights_only=True``) and
``<stem>.json`` (architecture, robot, observation layout, training command, seeds, metrics).
Nothing is ever unpickled. The robot package checks that the JSON describes its robot.
"""

from __future__ import annotations

import json
import pickle  # only for its exception type: nothing is unpickled outside weights_only
import warnings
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


SB3_ACTOR_OF = {"DDPG": "DDPG", "TD3": "TD3", "SAC": "SAC", "TD3BC": "TD3"}
# the SB3 algorithm whose actor a trained policy's algorithm has (TD3+BC trains TD3's actor)


def sb3_model_with(actor, algorithm: str, env):
    """An SB3 DDPG, TD3 or SAC model on ``env``'s spaces whose
    ``predict(obs, deterministic=True)`` computes ``actor`` (a :func:`build_actor` module of a
    policy trained by ``algorithm``: DDPG, TD3, SAC or TD3BC, which trains TD3's actor): the
    peer that per-edge benchmarks step one observation at a time. Its hidden widths are read
    from ``actor``."""
    import stable_baselines3 as sb3
    import torch.nn as nn

    if algorithm not in SB3_ACTOR_OF:
        raise InputError(f"no SB3 actor for a policy trained by {algorithm!r}; known: "
                         f"{', '.join(sorted(SB3_ACTOR_OF))}")
    hidden = [m.out_features for m in actor if isinstance(m, nn.Linear)][:-1]
    cls = getattr(sb3, SB3_ACTOR_OF[algorithm])
    model = cls("MlpPolicy", env, buffer_size=1, learning_starts=0, device="cpu",
                policy_kwargs=dict(net_arch=hidden))
    import_into_sb3(model, actor)
    return model


def check_state_shapes(state, actor, label: str, filename: str) -> None:
    """Raise :class:`InputError` naming the first tensor of ``state`` (a loaded ``state_dict``)
    that is missing, unexpected or shaped unlike ``actor``'s (built from the policy's JSON)."""
    if not isinstance(state, dict):
        raise InputError(f"{label}: {filename} holds a {type(state).__name__}, not a state_dict")
    expected = actor.state_dict()
    for name, tensor in expected.items():
        if name not in state:
            raise InputError(f"{label}: tensor {name} is missing from {filename}; the JSON's "
                             "architecture does not match the weights")
        shape = tuple(getattr(state[name], "shape", ()))
        if shape != tuple(tensor.shape):
            raise InputError(f"{label}: tensor {name} has shape {shape} in {filename} but the "
                             f"JSON's architecture needs {tuple(tensor.shape)}")
    extra = sorted(set(state) - set(expected))
    if extra:
        raise InputError(f"{label}: {filename} has tensor {extra[0]} that the JSON's "
                         "architecture does not have")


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
            with warnings.catch_warnings():
                # a refused file (e.g. a pickle of arbitrary objects) makes torch warn about its
                # pickle protocol before raising: the one-line error below says enough
                warnings.simplefilter("ignore")
                state = torch.load(weights, map_location="cpu", weights_only=True)
            check_state_shapes(state, actor, f"policy {stem}", weights.name)
            actor.load_state_dict(state)
        except InputError:
            raise
        except (OSError, ValueError, KeyError, TypeError, RuntimeError, EOFError,
                pickle.UnpicklingError) as exc:
            raise InputError(f"policy {stem} is unreadable ({exc.__class__.__name__}); "
                             f"{hint}") from None
        return cls(actor, meta, name=stem.name)

    def act(self, obs: np.ndarray) -> np.ndarray:
        with self._torch.no_grad():
            x = self._torch.as_tensor(np.asarray(obs, dtype=np.float32))
            return self.actor(x).numpy().astype(float)


def single_thread_torch() -> None:
    """Run torch on one intra-op and one inter-op thread. Called once by a command line that
    steps a policy in small batches (PRM-RL rollouts, evaluations), never by library code:
    torch's default of one thread per core spends more time handing tiny matrix products
    between threads than computing them, and on a loaded machine its spinning threads contend
    with every other process (measured on this 2-core machine at load 4: 10x slower indoor
    lazy queries with the default threads)."""
    import torch

    torch.set_num_threads(1)
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:  # already set, or parallel work already ran in this process
        pass
