"""Light-dark episodes planned by guided POMCPOW (or unguided, for the baseline), with
the appendix's per-method UCB constants and widening."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from pgp_planner.domains.light_dark_filter import LightDarkFilter
from pgp_planner.domains.light_dark_problem import sample_light_dark
from pgp_planner.episode import Episode, run_episode
from pgp_planner.learning import hparams
from pgp_planner.learning.checkpoint import load_checkpoint
from pgp_planner.learning.guide import NetworkGuide
from pgp_planner.learning.models import PolicyNetwork, ValueNetwork
from pgp_planner.learning.pipeline import POLICY_FILE, VALUE_FILE
from pgp_planner.pomcpow.hooks import MixedEvaluator, RandomProposal, RolloutEvaluator
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.pomcpow.search import POMCPOW

UNGUIDED = "unguided"
RANDOM = "random"
"""A policy directory that means: propose with the domain's random sampler."""


def method_options(method: str, simulations: int, wave_size: int = 1,
                   virtual_loss: float = 1.0) -> POMCPOWOptions:
    """Search options of a method: its UCB constant (hparams; 50 for every light-dark
    method) and the shared widening."""
    exploration = (hparams.UNGUIDED_EXPLORATION if method == UNGUIDED
                   else hparams.SETTINGS[method].exploration)
    k_a, alpha_a, k_o, alpha_o = hparams.WIDENING
    return POMCPOWOptions(num_simulations=simulations, exploration=exploration,
                          k_action=k_a, alpha_action=alpha_a, k_observation=k_o,
                          alpha_observation=alpha_o, wave_size=wave_size,
                          virtual_loss=virtual_loss)


def load_networks(model_dir: Path) -> tuple[ValueNetwork, PolicyNetwork]:
    """value.pt and policy.pt of one trained method."""
    value, _ = load_checkpoint(Path(model_dir) / VALUE_FILE)
    policy, _ = load_checkpoint(Path(model_dir) / POLICY_FILE)
    if not isinstance(value, ValueNetwork) or not isinstance(policy, PolicyNetwork):
        raise ValueError(f"{model_dir}: expected a value and a policy checkpoint")
    return value, policy


def with_output(value: ValueNetwork, scale: float | None,
                offset: float | None) -> ValueNetwork:
    """A copy of value whose search values are scale * score + offset (None: keep)."""
    return _with_config(value, output_scale=value.config.output_scale if scale is None
                        else scale,
                        output_offset=value.config.output_offset if offset is None else offset)


def with_failure_horizon(value: ValueNetwork, horizon: int) -> ValueNetwork:
    """A copy of value whose success link reads failures as -(horizon - steps)."""
    if value.config.success_link is None:
        raise ValueError("a failure horizon needs a value with a success link")
    return _with_config(value, failure_horizon=horizon)


def with_success_return(value: ValueNetwork,
                        fit: tuple[float, float, float]) -> ValueNetwork:
    """A copy of value whose success link reads a success's return-to-go from its score
    (ValueConfig.success_return, calibration.fit_success_return)."""
    if value.config.success_link is None:
        raise ValueError("a success return needs a value with a success link")
    return _with_config(value, success_return=tuple(fit))


def _with_config(value: ValueNetwork, **changes: object) -> ValueNetwork:
    """A copy of value (same weights) whose config has changes."""
    copy = ValueNetwork(value.config)
    copy.load_state_dict(value.state_dict())
    copy.config = replace(value.config, **changes)
    return copy.eval()


def run_guided_episode(seed: int, options: POMCPOWOptions,
                       networks: tuple[ValueNetwork, PolicyNetwork | None] | None,
                       prior_fraction: float = 0.0, rollout_mix: float = 0.0) -> Episode:
    """One episode on the same problem as run_light_dark_episode(seed); networks None
    plans unguided (random proposals, rollouts); a None policy proposes at random;
    prior_fraction of the policy's proposals come from the random proposal instead;
    rollout_mix > 0 mixes a rollout's return into every leaf value (MixedEvaluator)."""
    setup = sample_light_dark(np.random.default_rng([seed, 0]))
    domain = setup.domain
    if networks is None:
        planner = POMCPOW(domain, options)
    else:
        guide = NetworkGuide(*networks, random_proposal=RandomProposal(domain),
                             prior_fraction=prior_fraction)
        evaluator = guide if not rollout_mix else MixedEvaluator(
            guide, RolloutEvaluator(domain, options.discount), rollout_mix)
        planner = POMCPOW(domain, options, proposal=guide, evaluator=evaluator)
    return run_episode(setup, planner, LightDarkFilter(domain), seed)
