"""Losses of section 2: Bradley-Terry preferences, MSE values, CVAE ELBO, and the
preference-weighted CVAE of the PGP policy."""

from __future__ import annotations

import torch
import torch.nn.functional as F  # noqa: N812

from pgp_planner.learning.models import PolicyNetwork


def bradley_terry(score_first: torch.Tensor, score_second: torch.Tensor,
                  label: torch.Tensor) -> torch.Tensor:
    """-[p log sigmoid(V1 - V2) + (1 - p) log sigmoid(V2 - V1)], averaged."""
    return F.binary_cross_entropy_with_logits(score_first - score_second, label)


def value_mse(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """IGP's value regression."""
    return F.mse_loss(prediction, target)


def cvae_terms(policy: PolicyNetwork, actions: torch.Tensor,
               condition: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-sample reconstruction (squared error) and KL(q(z | a, c) || N(0, I)); actions
    and condition may carry extra leading dimensions (candidates)."""
    mean, log_var = policy.encode(actions, condition)
    z = mean + torch.randn_like(mean) * (0.5 * log_var).exp()
    reconstruction = (policy.decode(z, condition) - actions).pow(2).sum(-1)
    return reconstruction, _kl_to_prior(mean, log_var)


def _kl_to_prior(mean: torch.Tensor, log_var: torch.Tensor) -> torch.Tensor:
    """KL(N(mean, exp(log_var)) || N(0, I)), summed over the latent (last) dimension."""
    return 0.5 * (mean.pow(2) + log_var.exp() - 1.0 - log_var).sum(-1)


def cvae_elbo(policy: PolicyNetwork, actions: torch.Tensor, condition: torch.Tensor,
              beta: float) -> torch.Tensor:
    """Negative ELBO of imitation (beta = 0.25 for IGP), averaged."""
    reconstruction, kl = cvae_terms(policy, actions, condition)
    return (reconstruction + beta * kl).mean()


def cvae_log_likelihood(policy: PolicyNetwork, actions: torch.Tensor,
                        condition: torch.Tensor) -> torch.Tensor:
    """Per-action ELBO of log pi(a | c) up to a constant, for ranking candidate actions:
    -(||decode(z, c) - a||^2 / 2 + KL(q(z | a, c) || N(0, I))) at z = the posterior mean
    (a unit-variance Gaussian decoder, so the bound does not depend on the KL weight beta
    the policy was trained with, and no noise reorders close candidates)."""
    mean, log_var = policy.encode(actions, condition)
    reconstruction = (policy.decode(mean, condition) - actions).pow(2).sum(-1)
    return -(0.5 * reconstruction + _kl_to_prior(mean, log_var))


def candidate_weights(q_values: torch.Tensor, temperature: float) -> torch.Tensor:
    """softmax(Q~ / tau) over the candidates of each history (last dimension)."""
    return torch.softmax(q_values / temperature, dim=-1)


def weighted_cvae(policy: PolicyNetwork, candidates: torch.Tensor, condition: torch.Tensor,
                  weights: torch.Tensor, beta: float) -> torch.Tensor:
    """PGP's policy loss: the candidates' negative ELBOs weighted by their preference
    (candidates (B, K, d), condition (B, c), weights (B, K) summing to 1)."""
    expanded = condition.unsqueeze(1).expand(-1, candidates.shape[1], -1)
    reconstruction, kl = cvae_terms(policy, candidates, expanded)
    return (weights * (reconstruction + beta * kl)).sum(-1).mean()
