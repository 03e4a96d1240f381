"""The losses are minimal where they should be."""

from __future__ import annotations

import itertools

import torch

from pgp_planner.learning.losses import (
    bradley_terry,
    candidate_weights,
    cvae_elbo,
    cvae_terms,
    weighted_cvae,
)
from pgp_planner.learning.models import PolicyNetwork
from tests.learning.helpers import single_threaded, tiny_policy

single_threaded()


def _bt_gradient(gap: float, label: float) -> float:
    """d loss / d (V1 - V2) at a score gap."""
    first = torch.tensor([gap], requires_grad=True)
    bradley_terry(first, torch.zeros(1), torch.tensor([label])).backward()
    return first.grad.item()


def test_bradley_terry_minimum_is_the_label_log_odds() -> None:
    # the loss is convex in the gap, so a zero gradient is its minimum
    assert abs(_bt_gradient(0.0, 0.5)) < 1e-7  # a tie: equal scores
    log_odds = torch.logit(torch.tensor(0.8)).item()
    assert abs(_bt_gradient(log_odds, 0.8)) < 1e-6
    assert _bt_gradient(log_odds - 0.5, 0.8) < 0 < _bt_gradient(log_odds + 0.5, 0.8)
    gaps = torch.linspace(-5, 5, 11)
    losses = [bradley_terry(g[None], torch.zeros(1), torch.ones(1)).item() for g in gaps]
    assert all(a > b for a, b in itertools.pairwise(losses))  # p=1: more is better
    expected = -torch.nn.functional.logsigmoid(torch.tensor(2.0)).item()
    assert abs(bradley_terry(torch.tensor([3.0]), torch.tensor([1.0]), torch.ones(1)).item()
               - expected) < 1e-6


def test_kl_vanishes_for_the_prior_and_weights_select_candidates() -> None:
    torch.manual_seed(0)
    policy = PolicyNetwork(tiny_policy())
    condition = torch.randn(5, 16)
    actions = torch.randn(5, 2)
    with torch.no_grad():
        for p in policy.posterior.parameters():
            p.zero_()  # posterior mean 0, log-variance 0: q = N(0, I) = the prior
        _, kl = cvae_terms(policy, actions, condition)
    assert torch.allclose(kl, torch.zeros(5), atol=1e-6)

    q = torch.tensor([[0.00, 0.02, 0.01]])
    weights = candidate_weights(q, 0.005)
    assert weights.argmax().item() == 1 and weights[0, 1] > 0.85
    candidates = torch.randn(1, 3, 2)
    one_hot = torch.tensor([[0.0, 1.0, 0.0]])
    torch.manual_seed(1)
    weighted = weighted_cvae(policy, candidates, condition[:1], one_hot, 0.5)
    torch.manual_seed(1)
    terms = cvae_terms(policy, candidates, condition[:1, None].expand(1, 3, -1))
    assert torch.allclose(weighted, terms[0][0, 1] + 0.5 * terms[1][0, 1])


def test_elbo_is_lower_for_the_imitated_action() -> None:
    """A CVAE trained on one action reconstructs it better than another."""
    torch.manual_seed(0)
    policy = PolicyNetwork(tiny_policy())
    condition = torch.zeros(64, 16)
    target = torch.tensor([1.5, -0.5]).expand(64, 2)
    optimizer = torch.optim.Adam(policy.parameters(), lr=1e-2)
    for _ in range(150):
        optimizer.zero_grad()
        cvae_elbo(policy, target, condition, 0.25).backward()
        optimizer.step()
    policy.eval()
    with torch.no_grad():
        good = cvae_elbo(policy, target, condition, 0.25)
        bad = cvae_elbo(policy, -target, condition, 0.25)
        samples = policy.sample(condition[:1], 50)[0]
    assert good < 0.1 < bad
    assert (samples.mean(0) - target[0]).norm() < 0.2
    assert (samples.norm(dim=-1) <= 2.0 + 1e-6).all()
