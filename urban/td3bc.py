"""TD3 with a behaviour-cloning term in the actor loss (TD3+BC, Fujimoto and Gu, 2021), on
stable-baselines3's TD3: the fine-tuning step of the swing-free policy.

Plain TD3 started from a cloned policy forgets it within a few thousand updates, because the
actor follows a critic that has not learnt the task yet. TD3+BC keeps it anchored: the actor
minimises ``-lambda * Q(s, pi(s)) + |pi(s_d) - a_d|^2`` with ``lambda = alpha / mean|Q|`` and
(s_d, a_d) drawn from the expert-labelled demonstrations, so the critic can only move the policy
where its value gain outweighs the departure from the expert (here: away from the swing bound,
which the reward penalises and the expert's labels ignore).
"""

from __future__ import annotations

import numpy as np
import torch as th
import torch.nn.functional as F
from stable_baselines3 import TD3
from stable_baselines3.common.utils import polyak_update


class TD3BC(TD3):
    """SB3 TD3 whose actor update adds the cloning term. Call :meth:`set_demonstrations`
    before ``learn``; ``bc_alpha`` weighs the critic (larger: more RL, less cloning)."""

    def __init__(self, *args, bc_alpha: float = 2.5, **kwargs):
        self.bc_alpha = bc_alpha
        self._demo_obs: th.Tensor | None = None
        self._demo_act: th.Tensor | None = None
        self._demo_rng = np.random.default_rng(0)
        super().__init__(*args, **kwargs)

    def set_demonstrations(self, obs: np.ndarray, actions: np.ndarray, seed: int = 0) -> None:
        """Expert-labelled states (n, obs_dim) and actions (n, act_dim) in [-1, 1]."""
        self._demo_obs = th.as_tensor(np.asarray(obs, dtype=np.float32))
        self._demo_act = th.as_tensor(np.clip(np.asarray(actions, dtype=np.float32), -1, 1))
        self._demo_rng = np.random.default_rng(seed)

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        if self._demo_obs is None:
            raise RuntimeError("TD3BC needs set_demonstrations() before learning")
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_losses, critic_losses, bc_losses = [], [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)
            discounts = data.discounts if getattr(data, "discounts", None) is not None \
                else self.gamma
            with th.no_grad():
                noise = data.actions.clone().normal_(0, self.target_policy_noise)
                noise = noise.clamp(-self.target_noise_clip, self.target_noise_clip)
                next_actions = (self.actor_target(data.next_observations) + noise).clamp(-1, 1)
                next_q = th.cat(self.critic_target(data.next_observations, next_actions), dim=1)
                next_q, _ = th.min(next_q, dim=1, keepdim=True)
                target_q = data.rewards + (1 - data.dones) * discounts * next_q
            current = self.critic(data.observations, data.actions)
            critic_loss = sum(F.mse_loss(q, target_q) for q in current)
            critic_losses.append(float(critic_loss.detach()))
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            if self._n_updates % self.policy_delay == 0:
                q = self.critic.q1_forward(data.observations, self.actor(data.observations))
                lam = self.bc_alpha / q.abs().mean().detach().clamp_min(1e-6)
                idx = th.as_tensor(self._demo_rng.integers(0, len(self._demo_obs), batch_size))
                bc = F.mse_loss(self.actor(self._demo_obs[idx]), self._demo_act[idx])
                actor_loss = -lam * q.mean() + bc
                actor_losses.append(float(actor_loss.detach()))
                bc_losses.append(float(bc.detach()))
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/critic_loss", np.mean(critic_losses))
        if actor_losses:
            self.logger.record("train/actor_loss", np.mean(actor_losses))
            self.logger.record("train/bc_loss", np.mean(bc_losses))
