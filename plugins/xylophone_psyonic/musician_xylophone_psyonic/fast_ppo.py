"""PPO's update with a leaner gradient clipping, computing exactly what SB3's computes.

Each of the 200 minibatch steps of a PPO update (Table III) clips the gradients with
``torch.nn.utils.clip_grad_norm_``; with the 12 small tensors of the 64x64 actor-critic most of
its time is Python (the grouping of tensors by device, the norm helpers' wrappers).
:func:`clip_grad_norm` issues the same torch operations directly for gradients that are all
dense CPU tensors of one dtype: the norm of each (``torch._foreach_norm``), the 2-norm of the
stacked norms, ``max_norm / (total + 1e-6)`` clamped at 1, and ``torch._foreach_mul_``; anything
else goes to torch's function. :class:`FastPPO` is SB3's ``PPO`` whose :meth:`~FastPPO.train`
is SB3's own (copied from stable-baselines3 2.x, whose licence is MIT) with that clipping, so
the same rollout gives the same weights, bit for bit (``tests/test_xylophone_psyonic_fastpath.py``
trains both on one rollout and compares).

The update's statistics (policy-gradient, value and entropy losses, the clip fraction, the
approximate KL) only feed SB3's logger: with a logger that writes nowhere (the learner's
``Logger(folder=None, output_formats=[])``) and no ``target_kl`` (Table III has none), they are
not computed (:meth:`FastPPO.logs_statistics`); the losses, gradients and weights are the same
operations on the same numbers, so nothing the run produces changes (speed: about a fifth of a
minibatch's torch calls are these statistics and their ``.item()`` reads).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.utils import explained_variance
from torch.nn import functional as F


def clip_grad_norm(parameters: Any, max_norm: float) -> Any:
    """``torch.nn.utils.clip_grad_norm_(parameters, max_norm)`` (2-norm), with the same
    operations issued directly for dense CPU gradients of one dtype; returns the total norm."""
    parameters = list(parameters)
    grads = [p.grad for p in parameters if p.grad is not None]
    if not grads or any(g.device.type != "cpu" or g.is_sparse or g.dtype != grads[0].dtype
                        for g in grads):
        return th.nn.utils.clip_grad_norm_(parameters, max_norm)
    with th.no_grad():
        norms = th._foreach_norm(grads, 2.0)
        total_norm = th.linalg.vector_norm(th.stack(norms), 2.0)
        clip_coef = max_norm / (total_norm + 1e-6)
        th._foreach_mul_(grads, th.clamp(clip_coef, max=1.0))
    return total_norm


class FastPPO(PPO):
    """SB3's PPO with :func:`clip_grad_norm` in its update (see the module docstring)."""

    def logs_statistics(self) -> bool:
        """True when the update's statistics are read: the logger writes somewhere, or
        ``target_kl`` stops the epochs on the approximate KL. Otherwise :meth:`train` skips
        them (same weights)."""
        return self.target_kl is not None or bool(getattr(self.logger, "output_formats", True))

    def train(self) -> None:
        """SB3's ``PPO.train`` (stable-baselines3 2.x, copied; MIT licence) with the gradient
        clipping of :func:`clip_grad_norm`, and without the statistics nobody reads
        (:meth:`logs_statistics`)."""
        stats = self.logs_statistics()
        # Switch to train mode (this affects batch norm / dropout)
        self.policy.set_training_mode(True)
        # Update optimizer learning rate
        self._update_learning_rate(self.policy.optimizer)
        # Compute current clip range
        clip_range = self.clip_range(self._current_progress_remaining)  # type: ignore[operator]
        # Optional: clip range for the value function
        if self.clip_range_vf is not None:
            clip_range_vf = self.clip_range_vf(self._current_progress_remaining)  # type: ignore[operator]

        entropy_losses = []
        pg_losses, value_losses = [], []
        clip_fractions = []

        continue_training = True
        # train for n_epochs epochs
        for epoch in range(self.n_epochs):
            approx_kl_divs = []
            # Do a complete pass on the rollout buffer
            for rollout_data in self.rollout_buffer.get(self.batch_size):
                actions = rollout_data.actions
                if isinstance(self.action_space, spaces.Discrete):
                    # Convert discrete action from float to long
                    actions = rollout_data.actions.long().flatten()

                values, log_prob, entropy = self.policy.evaluate_actions(rollout_data.observations, actions)
                values = values.flatten()
                # Normalize advantage
                advantages = rollout_data.advantages
                # Normalization does not make sense if mini batchsize == 1, see GH issue #325
                if self.normalize_advantage and len(advantages) > 1:
                    advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)

                # ratio between old and new policy, should be one at the first iteration
                ratio = th.exp(log_prob - rollout_data.old_log_prob)

                # clipped surrogate loss
                policy_loss_1 = advantages * ratio
                policy_loss_2 = advantages * th.clamp(ratio, 1 - clip_range, 1 + clip_range)
                policy_loss = -th.min(policy_loss_1, policy_loss_2).mean()

                # Logging
                if stats:
                    pg_losses.append(policy_loss.item())
                    clip_fraction = th.mean((th.abs(ratio - 1) > clip_range).float()).item()
                    clip_fractions.append(clip_fraction)

                if self.clip_range_vf is None:
                    # No clipping
                    values_pred = values
                else:
                    # Clip the difference between old and new value
                    # NOTE: this depends on the reward scaling
                    values_pred = rollout_data.old_values + th.clamp(
                        values - rollout_data.old_values, -clip_range_vf, clip_range_vf
                    )
                # Value loss using the TD(gae_lambda) target
                value_loss = F.mse_loss(rollout_data.returns, values_pred)
                if stats:
                    value_losses.append(value_loss.item())

                # Entropy loss favor exploration
                if entropy is None:
                    # Approximate entropy when no analytical form
                    entropy_loss = -th.mean(-log_prob)
                else:
                    entropy_loss = -th.mean(entropy)

                if stats:
                    entropy_losses.append(entropy_loss.item())

                loss = policy_loss + self.ent_coef * entropy_loss + self.vf_coef * value_loss

                # Calculate approximate form of reverse KL Divergence for early stopping
                # see issue #417: https://github.com/DLR-RM/stable-baselines3/issues/417
                # and discussion in PR #419: https://github.com/DLR-RM/stable-baselines3/pull/419
                # and Schulman blog: http://joschu.net/blog/kl-approx.html
                if stats:
                    with th.no_grad():
                        log_ratio = log_prob - rollout_data.old_log_prob
                        approx_kl_div = th.mean((th.exp(log_ratio) - 1) - log_ratio).cpu().numpy()
                        approx_kl_divs.append(approx_kl_div)

                if self.target_kl is not None and approx_kl_div > 1.5 * self.target_kl:
                    continue_training = False
                    if self.verbose >= 1:
                        print(f"Early stopping at step {epoch} due to reaching max kl: {approx_kl_div:.2f}")
                    break

                # Optimization step
                self.policy.optimizer.zero_grad()
                loss.backward()
                # Clip grad norm
                clip_grad_norm(self.policy.parameters(), self.max_grad_norm)
                self.policy.optimizer.step()

            self._n_updates += 1
            if not continue_training:
                break

        if not stats:
            self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
            return
        explained_var = explained_variance(self.rollout_buffer.values.flatten(), self.rollout_buffer.returns.flatten())

        # Logs
        self.logger.record("train/entropy_loss", np.mean(entropy_losses))
        self.logger.record("train/policy_gradient_loss", np.mean(pg_losses))
        self.logger.record("train/value_loss", np.mean(value_losses))
        self.logger.record("train/approx_kl", np.mean(approx_kl_divs))
        self.logger.record("train/clip_fraction", np.mean(clip_fractions))
        self.logger.record("train/loss", loss.item())
        self.logger.record("train/explained_variance", explained_var)
        if hasattr(self.policy, "log_std"):
            self.logger.record("train/std", th.exp(self.policy.log_std).mean().item())

        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        if self.clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)
