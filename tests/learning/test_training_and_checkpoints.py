"""A few training steps lower the loss and beat chance on held-out pairs; checkpoints
round-trip exactly and describe themselves."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from pgp_planner.learning.calibration import (
    fit_reward_map,
    fit_success_link,
    fit_success_return,
    in_reward_units,
    with_success_link,
)
from pgp_planner.learning.checkpoint import load_checkpoint, save_checkpoint
from pgp_planner.learning.labels import PairSampler, return_to_go
from pgp_planner.learning.models import PolicyNetwork, ValueNetwork
from pgp_planner.learning.training import pair_metrics, train_policy, train_value
from tests.learning.helpers import (
    quick,
    sided_table,
    single_threaded,
    table_from,
    tiny_policy,
    tiny_value,
)

single_threaded()


@pytest.mark.parametrize("causal", [True, False], ids=["whole_rows", "one_pass_per_prefix"])
def test_preference_training_beats_chance_on_held_out_pairs(causal: bool) -> None:
    table = sided_table()
    held_out = sided_table(90, seed=1)
    pairs = PairSampler(held_out.samples(np.arange(len(held_out)), "observation"),
                        "sf_pgp").sample(400, np.random.default_rng(3))
    config = replace(tiny_value(), encoder=replace(tiny_value().encoder, causal=causal))
    torch.manual_seed(0)
    before = pair_metrics(ValueNetwork(config), held_out, pairs)
    result = train_value(table, "sf_pgp", quick(60), config, progress=False)
    after = pair_metrics(result.model, held_out, pairs)
    assert after["loss"] < before["loss"]
    assert after["pair_accuracy"] > 0.9  # chance is 0.5
    assert result.history[-1]["train_loss"] < result.history[0]["train_loss"] + 0.1
    pgp = train_value(table, "pgp", quick(40), config, progress=False)
    assert pgp.best_metrics["pair_accuracy"] > 0.75


def test_a_light_dark_value_trains_on_sibling_pairs() -> None:
    """TrainConfig.sibling_pairs on light-dark's whole-row batches: a share of each batch
    compares two actions tried at one tree node. At every root here (o0 of its tree) the
    action (1, 0) succeeds and (-1, 0) fails: Q~ learns to rank them."""
    rng = np.random.default_rng(0)
    trajectories = []
    for _ in range(60):
        o0 = rng.normal(size=2)
        for good in (True, False, True, False):
            step = [1.0, 0.0] if good else [-1.0, 0.0]
            obs = o0 + np.cumsum([[0.0, 0.0], step, step], axis=0)
            trajectories.append((obs, np.array([step, step]), good))
    table = table_from(trajectories)
    config = replace(quick(60), sibling_pairs=0.5)
    result = train_value(table, "pgp", config, tiny_value(), progress=False)
    assert result.best_metrics["sibling_accuracy"] > 0.9
    few = train_value(table, "pgp", replace(config, sibling_batch=4), tiny_value(),
                      progress=False)  # a few sibling pairs a step, the same loss share
    assert few.best_metrics["sibling_accuracy"] > 0.9
    with pytest.raises(ValueError, match="sibling_pairs"):
        train_value(table, "pgp", replace(config, sibling_pairs=1.5), tiny_value(),
                    progress=False)
    for bad in (replace(config, sibling_batch=0),
                replace(config, sibling_pairs=0.0, sibling_batch=8)):
        with pytest.raises(ValueError, match="sibling_batch"):
            train_value(table, "pgp", bad, tiny_value(), progress=False)


def test_igp_value_and_policy_losses_fall() -> None:
    table = sided_table(action=(1.5, 0.0))
    value = train_value(table, "igp", quick(60), tiny_value(100.0), progress=False)
    assert value.history[-1]["mse"] < 0.5 * value.history[0]["mse"]
    policy = train_policy(table, "igp", quick(60), model_config=tiny_policy(),
                          progress=False)
    assert policy.history[-1]["loss"] < 0.5 * policy.history[0]["loss"]


def test_preference_policy_trains_with_a_q_network() -> None:
    table = sided_table()
    q = train_value(table, "pgp", quick(20), tiny_value(), progress=False).model
    policy = train_policy(table, "pgp", quick(40), q_network=q, model_config=tiny_policy(),
                          progress=False)
    assert policy.history[-1]["loss"] < policy.history[0]["loss"]
    spread = policy.history[-1]
    assert spread["proposal_sd_min"] <= min(spread["proposal_sd_0"], spread["proposal_sd_1"])
    assert 0.0 < spread["proposal_norm"] <= 2.0 + 1e-6


def test_a_preference_policy_can_learn_from_successful_histories_only() -> None:
    """policy_histories="successful" keeps the weighted loss but reads only the decisions
    of successful trajectories: it trains where successes exist, and a table without any
    has no policy data for it (where "all" would still train)."""
    table = sided_table()
    q = train_value(table, "pgp", quick(20), tiny_value(), progress=False).model
    config = replace(quick(40), policy_histories="successful")
    policy = train_policy(table, "pgp", config, q_network=q, model_config=tiny_policy(),
                          progress=False)
    assert policy.history[-1]["loss"] < policy.history[0]["loss"]
    failures = table_from([(np.zeros((3, 2)), np.zeros((2, 2)), False)] * 20)
    train_policy(failures, "pgp", quick(2), q_network=q, model_config=tiny_policy(),
                 progress=False)
    with pytest.raises(ValueError, match="no policy data"):
        train_policy(failures, "pgp", config, q_network=q, model_config=tiny_policy(),
                     progress=False)
    with pytest.raises(ValueError, match="policy_histories"):
        train_policy(table, "pgp", replace(config, policy_histories="some"), q_network=q,
                     model_config=tiny_policy(), progress=False)


def test_training_records_whether_patience_or_the_step_budget_ended_it() -> None:
    table = sided_table()
    with pytest.warns(UserWarning, match="step budget"):
        short = train_value(table, "sf_pgp", replace(quick(20), eval_every=10, patience=50),
                            tiny_value(), progress=False)
    assert not short.stopped_early and short.best_step == short.steps_run
    assert short.summary(quick(20))["stopped_early"] is False
    flat = train_value(table, "sf_pgp", replace(quick(200), learning_rate=0.0, eval_every=5,
                                                patience=2), tiny_value(), progress=False)
    assert flat.stopped_early and flat.steps_run < 200


def test_checkpoint_round_trip_gives_identical_outputs(tmp_path: Path) -> None:
    table = sided_table(30)
    batch = table.batch(table.samples(np.arange(len(table)), "observation"))
    torch.manual_seed(0)
    value = ValueNetwork(tiny_value(100.0)).eval()
    policy = PolicyNetwork(tiny_policy()).eval()
    data = {"directory": "x", "trees": 10}
    for model in (value, policy):
        path = save_checkpoint(tmp_path / f"{type(model).__name__}.pt", model, method="igp",
                               seed=7, data=data, training={"steps": 3})
        loaded, meta = load_checkpoint(path)
        assert type(loaded) is type(model) and loaded.config == model.config
        assert meta["seed"] == 7 and meta["data"] == data and meta["method"] == "igp"
        assert meta["code_version"] and meta["training"] == {"steps": 3}
        with torch.no_grad():
            if isinstance(model, ValueNetwork):
                assert torch.equal(model(batch), loaded(batch))
            else:
                condition = model.condition(batch)
                assert torch.equal(condition, loaded.condition(batch))
                g1, g2 = torch.Generator().manual_seed(1), torch.Generator().manual_seed(1)
                assert torch.equal(model.sample(condition, 3, g1),
                                   loaded.sample(condition, 3, g2))


def test_least_squares_map_is_exact_in_the_mean() -> None:
    """The affine ablation map (fit_reward_map) matches the mean return-to-go and ranks
    like the raw score."""
    table = sided_table()
    model = train_value(table, "sf_pgp", quick(60), tiny_value(), progress=False).model
    prefixes = table.samples(np.arange(len(table)), "observation")
    with torch.no_grad():
        raw = model(table.batch(prefixes)).double().numpy()
    scale, offset = fit_reward_map(model, table, np.arange(len(table)))
    target = return_to_go(prefixes.success, prefixes.remaining)
    assert len(prefixes) <= 20_000  # every prefix enters the fit
    assert scale > 0 and (scale * raw + offset).mean() == pytest.approx(target.mean(), abs=1e-6)


def test_success_link_is_calibrated_in_the_large_and_round_trips(tmp_path: Path) -> None:
    """Platt scaling's maximum-likelihood fit predicts as many successes as there are; the
    search value is m_fail + (m_success - m_fail) * P(success), rises with the score, and
    survives a checkpoint."""
    table = sided_table()
    model = train_value(table, "pgp", quick(60), tiny_value(), progress=False).model
    prefixes = table.samples(np.arange(len(table)), "observation")
    with torch.no_grad():
        raw = model(table.batch(prefixes)).double().numpy()
    link = in_reward_units(model, table)  # the pipeline's map
    with torch.no_grad():  # the network's own output (what training reads) stays raw
        assert torch.allclose(model(table.batch(prefixes)).double(), torch.from_numpy(raw))
    assert link == fit_success_link(model, table, np.arange(len(table)))
    p = 1.0 / (1.0 + np.exp(-(link["a"] * raw + link["b"])))
    assert link["a"] > 0 and p.mean() == pytest.approx(prefixes.success.mean(), abs=1e-6)
    with_success_link(model, link)
    grid = np.linspace(raw.min(), raw.max(), 9)
    values = model.config.in_search(grid)
    assert np.all(np.diff(values) > 0)
    assert link["failure_mean"] < values.min() < values.max() < link["success_mean"]
    path = save_checkpoint(tmp_path / "value.pt", model, method="pgp", seed=0, data={},
                           training={"success_link": link})
    loaded, _ = load_checkpoint(path)
    assert loaded.config.success_link == model.config.success_link
    assert np.allclose(loaded.config.in_search(grid), values)


def test_a_success_return_read_from_the_score_favours_the_nearer_success(
        tmp_path: Path) -> None:
    """fit_success_return is the least-squares line of the successful prefixes' return-to-go
    on the raw score, capped at their best; under it a success's worth rises with the score
    (where the successes' mean gives every success the same worth), the failures keep
    their mean, and the reading survives a checkpoint."""
    table = sided_table()
    model = train_value(table, "pgp", quick(60), tiny_value(), progress=False).model
    link = in_reward_units(model, table)
    prefixes = table.samples(np.arange(len(table)), "observation")
    with torch.no_grad():
        raw = model(table.batch(prefixes)).double().numpy()
    won = prefixes.success
    rtg = return_to_go(won, prefixes.remaining)[won]
    slope, intercept, ceiling = fit_success_return(model, table, np.arange(len(table)))
    assert (slope, intercept) == pytest.approx(tuple(np.polyfit(raw[won], rtg, 1)))
    assert ceiling == rtg.max()
    config = replace(model.config, success_return=(2.0, 90.0, 99.0))
    scores = np.array([0.0, 1.0, 10.0])
    p = 1.0 / (1.0 + np.exp(-(link["a"] * scores + link["b"])))
    expected = p * np.minimum(90.0 + 2.0 * scores, 99.0) + (1 - p) * link["failure_mean"]
    np.testing.assert_allclose(config.in_search(scores), expected)
    sure = replace(config, success_link=(0.0, 50.0))  # P(success) = 1 everywhere
    assert np.all(np.diff(sure.in_search(scores)) > 0)
    assert np.ptp(replace(sure, success_return=None).in_search(scores)) == 0.0
    model.config = config
    path = save_checkpoint(tmp_path / "value.pt", model, method="pgp", seed=0, data={},
                           training={"success_link": link})
    loaded, _ = load_checkpoint(path)
    assert loaded.config.success_return == (2.0, 90.0, 99.0)
