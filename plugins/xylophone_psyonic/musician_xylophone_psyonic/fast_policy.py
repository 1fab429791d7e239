"""PPO's actor-critic with less Python per call, computing exactly what SB3's computes.

Every rollout step runs the policy once (60 000 times in the default run) and every PPO update
evaluates it 200 times (Table III: 20 epochs x 10 minibatches); with Table III's 64x64 networks
most of a call is Python: ``nn.Module`` dispatch, SB3's observation preprocessing and its
distribution objects (a torch ``Categorical`` per action dimension). :class:`FastActorCriticPolicy`
is SB3's ``ActorCriticPolicy`` (same modules, parameters, initialisation, optimiser and saved
``state_dict``) whose :meth:`forward` and :meth:`evaluate_actions` issue the same torch
operations, in the same order, directly:

* the MLPs: ``F.linear`` and ``torch.tanh`` per layer (what ``nn.Linear`` and ``nn.Tanh`` call);
* per action dimension, torch's ``Categorical``: logits normalised by their ``logsumexp``,
  probabilities ``softmax`` of them, a sample by ``torch.multinomial`` (one call per dimension,
  in order, on the global generator; for a batch of observations, as SB3 has them), ``log_prob``
  by ``gather``, the entropy
  ``-(clamp(logits, finfo.min) * probs).sum(-1)``.

So the same seed samples the same actions and the updates compute the same gradients, bit for
bit (``tests/test_xylophone_psyonic_fastpath.py`` compares both policies' outputs and gradients;
the end-to-end ``metrics.json`` is unchanged). Anything else (a non-box observation, another
distribution, a feature extractor that is not shared or not a flatten) goes to SB3's own code.
``predict`` (the deterministic trials, evaluation and Twinkle) is SB3's, unchanged.

A rollout's :meth:`forward` (called with gradients off, SB3's ``collect_rollouts``) runs in
``torch.inference_mode``: the same kernels on the same numbers, less bookkeeping per torch call
(no version counters, no autograd metadata); SB3 copies what it keeps (``clone()`` into its
rollout buffer, ``numpy()`` for the actions), so nothing downstream sees an inference tensor.
"""

from __future__ import annotations

from typing import Any

from stable_baselines3.common.policies import ActorCriticPolicy


def _mlp(layers: Any, x: Any) -> Any:
    """An ``nn.Sequential`` of ``nn.Linear`` / ``nn.Tanh`` applied by their functions."""
    import torch
    from torch import nn
    from torch.nn import functional as F

    for layer in layers:
        if type(layer) is nn.Linear:
            x = F.linear(x, layer.weight, layer.bias)
        elif type(layer) is nn.Tanh:
            x = torch.tanh(x)
        else:
            x = layer(x)
    return x


class FastActorCriticPolicy(ActorCriticPolicy):
    """SB3's ``ActorCriticPolicy`` with a direct :meth:`forward` and :meth:`evaluate_actions`,
    torch's Adam stepped directly (:class:`~musician_xylophone_psyonic.fast_optim.LeanAdam`) and
    its parameter list kept once built (:meth:`parameters`)."""

    def _build(self, lr_schedule: Any) -> None:
        """SB3's networks and optimiser; a plain ``torch.optim.Adam`` becomes the same
        optimiser as a :class:`~musician_xylophone_psyonic.fast_optim.LeanAdam`."""
        import torch

        from musician_xylophone_psyonic.fast_optim import LeanAdam

        super()._build(lr_schedule)
        if type(self.optimizer) is torch.optim.Adam:
            self.optimizer = LeanAdam.like(self.optimizer)
        self.__dict__["_parameter_list"] = list(super().parameters())

    def parameters(self, recurse: bool = True) -> Any:
        """``nn.Module.parameters``: the same parameters in the same order; after the networks
        are built (every module exists then) a kept list, not a walk of the module tree (PPO's
        gradient clipping asks for them 24 000 times a run)."""
        kept = self.__dict__.get("_parameter_list")
        if kept is None or not recurse:
            return super().parameters(recurse)
        return iter(kept)

    def _fast_dims(self) -> list[int] | None:
        """The action dimensions' sizes if the direct path applies, else None (cached)."""
        dims = self.__dict__.get("_fast_dims_cache", False)
        if dims is not False:
            return dims
        from gymnasium import spaces
        from stable_baselines3.common.distributions import (CategoricalDistribution,
                                                            MultiCategoricalDistribution)
        from stable_baselines3.common.torch_layers import FlattenExtractor

        dims = None
        if (self.share_features_extractor and type(self.features_extractor) is FlattenExtractor
                and type(self.observation_space) is spaces.Box):
            if type(self.action_dist) is MultiCategoricalDistribution:
                dims = [int(d) for d in self.action_dist.action_dims]
            elif type(self.action_dist) is CategoricalDistribution:
                dims = [int(self.action_dist.action_dim)]
        self.__dict__["_fast_dims_cache"] = dims
        return dims

    def _latents(self, obs: Any) -> tuple[Any, Any]:
        """SB3's ``extract_features`` (a box: ``obs.float()``, flattened) and ``mlp_extractor``
        (actor first, then critic)."""
        features = obs.float().flatten(1, -1)  # FlattenExtractor's nn.Flatten()
        return (_mlp(self.mlp_extractor.policy_net, features),
                _mlp(self.mlp_extractor.value_net, features))

    def _normalised_logits(self, latent_pi: Any, dims: list[int]) -> list[Any]:
        """Per action dimension, the logits as ``Categorical(logits=...)`` keeps them."""
        import torch
        from torch.nn import functional as F

        logits = F.linear(latent_pi, self.action_net.weight, self.action_net.bias)
        parts = torch.split(logits, dims, dim=1) if len(dims) > 1 else (logits,)
        return [p - p.logsumexp(dim=-1, keepdim=True) for p in parts]

    @staticmethod
    def _log_prob(norm: list[Any], actions: list[Any]) -> Any:
        """``Categorical.log_prob`` per dimension, summed over the dimensions as SB3 does."""
        import torch

        out = []
        for logits, action in zip(norm, actions):
            value, log_pmf = torch.broadcast_tensors(action.long().unsqueeze(-1), logits)
            out.append(log_pmf.gather(-1, value[..., :1]).squeeze(-1))
        return torch.stack(out, dim=1).sum(dim=1) if len(norm) > 1 else out[0]

    def forward(self, obs: Any, deterministic: bool = False) -> tuple[Any, Any, Any]:
        """Actions, values and log-probabilities, as ``ActorCriticPolicy.forward``."""
        dims = self._fast_dims()
        if dims is None:
            return super().forward(obs, deterministic)
        import torch

        if not torch.is_grad_enabled() and not torch.is_inference_mode_enabled():
            with torch.inference_mode():  # a rollout step: the same numbers, less overhead
                return self._forward(obs, deterministic, dims)
        return self._forward(obs, deterministic, dims)

    def _forward(self, obs: Any, deterministic: bool, dims: list[int]) -> tuple[Any, Any, Any]:
        """:meth:`forward`'s torch operations (SB3's, issued directly)."""
        import torch
        from torch.nn import functional as F

        latent_pi, latent_vf = self._latents(obs)
        values = F.linear(latent_vf, self.value_net.weight, self.value_net.bias)
        norm = self._normalised_logits(latent_pi, dims)
        probs = [F.softmax(n, dim=-1) for n in norm]
        if deterministic:
            index = [torch.argmax(p, dim=1).unsqueeze(-1) for p in probs]
        else:  # Categorical.sample: one multinomial draw per row, one dimension after the other
            index = [torch.multinomial(p, 1, True) for p in probs]
        # Categorical.log_prob gathers the normalised logits at the action
        log_probs = [n.gather(-1, i).squeeze(-1) for n, i in zip(norm, index)]
        if len(dims) > 1:
            actions = torch.cat(index, dim=1)
            log_prob = torch.stack(log_probs, dim=1).sum(dim=1)
        else:
            actions, log_prob = index[0].squeeze(-1), log_probs[0]
        return actions.reshape((-1, *self.action_space.shape)), values, log_prob

    def evaluate_actions(self, obs: Any, actions: Any) -> tuple[Any, Any, Any]:
        """Values, log-probabilities of ``actions`` and entropies, as
        ``ActorCriticPolicy.evaluate_actions`` (the same operations in the same order, so the
        same gradients)."""
        dims = self._fast_dims()
        if dims is None:
            return super().evaluate_actions(obs, actions)
        import torch
        from torch.nn import functional as F

        latent_pi, latent_vf = self._latents(obs)
        norm = self._normalised_logits(latent_pi, dims)
        per_dim = torch.unbind(actions, dim=1) if len(dims) > 1 else [actions]
        log_prob = self._log_prob(norm, per_dim)
        values = F.linear(latent_vf, self.value_net.weight, self.value_net.bias)
        entropies = []
        for logits in norm:
            clamped = torch.clamp(logits, min=torch.finfo(logits.dtype).min)
            entropies.append(-(clamped * F.softmax(logits, dim=-1)).sum(-1))
        entropy = torch.stack(entropies, dim=1).sum(dim=1) if len(dims) > 1 else entropies[0]
        return values, log_prob, entropy
