"""A causal encoder read incrementally over a tree gives the summaries of reading each
node's whole history; the guide's policy conditions and values come out the same."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from pgp_planner.learning.episodes import load_networks
from pgp_planner.learning.guide import NetworkGuide, vector_batch
from pgp_planner.learning.incremental import Extension, PrefixCache
from pgp_planner.learning.models import (
    HistoryEncoder,
    HistoryEncoderConfig,
    PolicyConfig,
    PolicyNetwork,
    ValueConfig,
    ValueNetwork,
)
from pgp_planner.learning.tokens import collate
from pgp_planner.pomcpow import History
from pgp_planner.pomcpow.hooks import Leaf
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.pomcpow.tree import SearchTree
from tests.learning.helpers import single_threaded

single_threaded()


@pytest.mark.parametrize("heads", [1, 2])
def test_cached_prefixes_give_the_full_forward(heads: int) -> None:
    torch.manual_seed(heads)
    encoder = HistoryEncoder(HistoryEncoderConfig(width=16, feedforward=32, heads=heads,
                                                  max_tokens=21)).eval()
    rng = np.random.default_rng(heads)
    root = rng.normal(size=(5, 2)).astype(np.float32)
    cache = PrefixCache(encoder, capacity=3)  # grows while encoding
    cache.extend([Extension(None, root, [(0, 5)])])
    step = [rng.normal(size=(2, 2)).astype(np.float32) for _ in range(5)]
    # a chain 1 -> 3 -> 4 encoded in one row beside node 2, then 5 below 4 and 6 below 2
    cache.extend([Extension(0, np.concatenate(step[:3]), [(1, 2), (3, 4), (4, 6)]),
                  Extension(0, step[3], [(2, 2)])])
    cache.extend([Extension(4, step[4], [(5, 2)]), Extension(2, step[0], [(6, 2)])])
    histories = {0: root, 1: np.concatenate([root, step[0]]),
                 2: np.concatenate([root, step[3]]),
                 3: np.concatenate([root, *step[:2]]), 4: np.concatenate([root, *step[:3]]),
                 5: np.concatenate([root, *step[:3], step[4]]),
                 6: np.concatenate([root, step[3], step[0]])}
    with torch.no_grad():
        full = encoder(collate([histories[n] for n in range(7)]))
    np.testing.assert_allclose(cache.summaries(range(7)).numpy(), full.numpy(), atol=1e-5)
    with pytest.raises(ValueError, match="longer than"):
        cache.extend([Extension(5, np.zeros((12, 2), np.float32), [(7, 12)])])
    # a row that ends at the last position beside a longer row that starts early
    deep = np.concatenate([histories[5], np.ones((8, 2), np.float32)])  # 21 tokens
    cache.extend([Extension(5, deep[13:], [(8, 8)]), Extension(0, deep[5:], [(9, 16)])])
    with torch.no_grad():
        np.testing.assert_allclose(cache.summaries([8, 9]).numpy(),
                                   encoder(collate([deep, deep])).numpy(), atol=1e-5)


def test_a_bidirectional_encoder_is_not_read_incrementally() -> None:
    encoder = HistoryEncoder(HistoryEncoderConfig(width=8, feedforward=16, causal=False))
    with pytest.raises(ValueError, match="causal"):
        PrefixCache(encoder)


def _random_tree(rng: np.random.Generator, size: int) -> tuple[SearchTree, list[int]]:
    """A tree of size random nodes below a two-step executed prefix, and its node ids."""
    tree = SearchTree(History([(0.5, 4.0), (1.0, 3.5)], [(0.5, -0.5)]))
    nodes = [0]
    for _ in range(size):
        parent = nodes[rng.integers(len(nodes))]
        action, observation = tuple(rng.normal(size=2)), tuple(rng.normal(size=2))
        nodes.append(tree.add_belief(tree.add_action(parent, action), observation))
    return tree, nodes


def _assert_guide_reads_whole_histories(value: ValueNetwork, policy: PolicyNetwork,
                                        seed: int) -> None:
    """The guide's values and policy conditions over a random tree, encoded in waves of
    4 leaves, equal the networks' forward passes on each node's whole history."""
    guide = NetworkGuide(value, policy)
    tree, nodes = _random_tree(np.random.default_rng(seed), 12)
    leaves = [Leaf(n, int(tree.b_parent[n]), (0.0, 0.0), 3, False) for n in nodes[1:]]
    rng = FastRng(seed)
    values = np.concatenate([guide.evaluate(tree, leaves[i:i + 4], rng).values
                             for i in range(0, len(leaves), 4)])
    histories = [tree.history(n) for n in nodes[1:]]
    with torch.no_grad():
        expected = value(vector_batch(histories)).numpy()
        conditions = policy.condition(vector_batch([tree.history(n) for n in nodes]))
    np.testing.assert_allclose(values, value.config.in_search(expected.astype(np.float64)),
                               atol=1e-5 * max(1.0, abs(value.config.output_scale)))
    for node, condition in zip(nodes, conditions, strict=True):
        # every node was encoded for the policy with the values: no pass on demand
        assert guide._conditions_for(tree, node)[0] == [node]
        np.testing.assert_allclose(guide._conditions_for(tree, node)[1][0].numpy(),
                                   condition.numpy(), atol=1e-5)
    # the wave's first proposals were decoded with the values
    assert all(len(guide._pending[n]) == guide.block for n in nodes[1:])


@pytest.mark.parametrize("policy_width", [16, 8])
def test_the_guide_reads_a_tree_incrementally_as_whole_histories(policy_width: int) -> None:
    """Encoders of one shape share a cache (one pass for both), others have one each."""
    torch.manual_seed(0)
    config = HistoryEncoderConfig(width=16, feedforward=32)
    value = ValueNetwork(ValueConfig(encoder=config, output_scale=2.0)).eval()
    policy = PolicyNetwork(PolicyConfig(encoder=replace(config, width=policy_width),
                                        latent=4, hidden=8)).eval()
    guide = NetworkGuide(value, policy)
    assert (guide._value_cache is guide._policy_cache) == (policy_width == 16)
    _assert_guide_reads_whole_histories(value, policy, 0)


SHIPPED = sorted(Path(__file__).resolve().parents[2].glob("models/light_dark/*/value.pt"))


@pytest.mark.parametrize("model", [p.parent for p in SHIPPED], ids=lambda p: p.name)
def test_shipped_networks_read_incrementally_as_whole_histories(model: Path) -> None:
    """The shipped checkpoints load and the fused incremental pass gives their outputs."""
    value, policy = load_networks(model)
    _assert_guide_reads_whole_histories(value, policy, 1)
