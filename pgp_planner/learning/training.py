"""Training loops for the value (V~ / Q~) and policy networks, with held-out early
stopping, tqdm progress and TensorBoard logs.

Steps draw fresh random batches (pairs, prefixes or decisions) from the training rows;
every eval_every steps a fixed held-out set is scored, the best weights are kept, and
training stops after patience evaluations without improvement.
"""

from __future__ import annotations

import copy
import math
import warnings
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from pgp_planner.learning import hparams
from pgp_planner.learning.labels import Pairs, PairSampler, SiblingPairSampler, return_to_go
from pgp_planner.learning.losses import (
    bradley_terry,
    candidate_weights,
    cvae_elbo,
    value_mse,
    weighted_cvae,
)
from pgp_planner.learning.models import PolicyConfig, PolicyNetwork, ValueConfig, ValueNetwork
from pgp_planner.learning.prefixes import PrefixTable, Samples, join_samples
from pgp_planner.learning.row_batches import (
    candidate_scores,
    decisions_in,
    draw_rows,
    pairs_within,
    prefix_scores,
    reads_rows,
    row_batch,
    sibling_scores,
)


@dataclass(frozen=True)
class TrainConfig:
    """One training run; defaults from appendix B.2 via hparams for the data size."""

    steps: int
    batch_size: int
    learning_rate: float
    weight_decay: float = hparams.WEIGHT_DECAY
    eval_every: int = 50
    patience: int = 5
    held_out: float = 0.1
    """Fraction of trajectories held out for early stopping."""
    eval_size: int = 2048
    """Held-out pairs / prefixes / decisions scored at each evaluation."""
    seed: int = 0
    optimizer: str = "adamw"
    """"adamw" (light-dark, with weight_decay) or "adam" (fetching)."""
    milestones: tuple[int, ...] = ()
    """MultiStep learning-rate drops (fetching: 4000), each by lr_gamma."""
    lr_gamma: float = 0.1
    temperature: float = hparams.TEMPERATURE
    """tau of the preference policy's candidate weights softmax(Q~ / tau)."""
    candidates: int = hparams.CANDIDATES
    """Random candidate actions beside the true one (preference policy)."""
    beta: float | None = None
    """CVAE KL weight; None: the method's (hparams.SETTINGS)."""
    policy_histories: str = "all"
    """Whose decisions train a preference policy: "all" trajectories' or only the
    "successful" ones' (as imitation does); their candidates are weighted alike."""
    policy_candidates: str = "data"
    """Where a preference policy's candidates come from: "data" (random actions of the
    data) or "siblings" (fetching: the other actions the search tried at the same tree
    node first, so the weights compare alternatives in one scene)."""
    sibling_pairs: float = 0.0
    """Share of each preference value batch drawn as sibling pairs (fetching: two actions
    the search tried at one tree node, labels.SiblingPairSampler), the rest random pairs
    of the data; early stopping then scores the held-out pairs of both kinds in the same
    shares. 0 is the paper's loss on random pairs."""
    sibling_batch: int | None = None
    """Sibling pairs drawn per step, their loss still weighted by sibling_pairs; None:
    round(sibling_pairs * batch_size), in place of as many random pairs. A sibling pair
    is a pass over its own history (two prefixes apart, light-dark's 1024 of a 2048-pair
    batch cost 5.5 s a step against 0.1 s for the row batch; one pass over h, a, a' since
    round 12: docs/learning.md); a few dozen give the loss the same share at a fraction of
    the cost."""
    rows_per_step: int = 64
    """Trajectories per value step when a causal vector encoder scores all their prefixes
    in one pass (learning/row_batches.py); batch_size is then the pairs (or regressed
    prefixes) drawn among them."""


@dataclass
class TrainResult:
    """The best model and how training went."""

    model: torch.nn.Module
    best_step: int
    best_metrics: dict[str, float]
    steps_run: int
    history: list[dict[str, float]]
    stopped_early: bool = False
    """True when patience ended training; False when the step budget did, i.e. the
    held-out score may still have been improving (the best step is then the last one)."""

    def summary(self, config: TrainConfig) -> dict[str, object]:
        """What a checkpoint records about training."""
        return {"config": asdict(config), "best_step": self.best_step,
                "best_metrics": self.best_metrics, "steps_run": self.steps_run,
                "stopped_early": self.stopped_early}


def _fit(model: torch.nn.Module, train_step: Callable[[np.random.Generator], torch.Tensor],
         evaluate: Callable[[], dict[str, float]], config: TrainConfig,
         log_dir: Path | None, progress: bool) -> TrainResult:
    """The shared loop; evaluate returns metrics with 'score' (higher is better)."""
    rng = np.random.default_rng([config.seed, 1])
    if config.optimizer == "adam":
        optimizer: torch.optim.Optimizer = torch.optim.Adam(model.parameters(),
                                                            lr=config.learning_rate)
    else:
        optimizer = torch.optim.AdamW(model.parameters(), lr=config.learning_rate,
                                      weight_decay=config.weight_decay)
    scheduler = torch.optim.lr_scheduler.MultiStepLR(optimizer, list(config.milestones),
                                                     config.lr_gamma)
    writer = SummaryWriter(str(log_dir)) if log_dir is not None else None
    best_score, best_step, best_state, best_metrics = -math.inf, 0, None, {}
    history: list[dict[str, float]] = []
    waited, step, stopped_early = 0, 0, False
    bar = tqdm(range(1, config.steps + 1), unit="step", disable=not progress)
    for step in bar:
        model.train()
        loss = train_step(rng)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()
        scheduler.step()
        if writer is not None:
            writer.add_scalar("train/loss", loss.item(), step)
        if step % config.eval_every and step != config.steps:
            continue
        metrics = evaluate()
        history.append({"step": step, "train_loss": loss.item(), **metrics})
        if writer is not None:
            for name, value in metrics.items():
                writer.add_scalar(f"held_out/{name}", value, step)
        bar.set_postfix(loss=f"{loss.item():.4f}", score=f"{metrics['score']:.4f}")
        if metrics["score"] > best_score:
            best_score, best_step, best_metrics = metrics["score"], step, metrics
            best_state, waited = copy.deepcopy(model.state_dict()), 0
        else:
            waited += 1
            if waited >= config.patience:
                stopped_early = True
                break
    if writer is not None:
        writer.close()
    if best_state is not None:
        model.load_state_dict(best_state)
    model.eval()
    if not stopped_early and best_step == step:
        warnings.warn(f"training ended at its step budget ({step}) with the held-out score "
                      "still improving: raise --value-steps / --policy-steps", stacklevel=2)
    return TrainResult(model, best_step, best_metrics, step, history, stopped_early)


def _seeded(seed: int) -> None:
    """Fix torch's global stream (initial weights, dropout, CVAE noise)."""
    torch.manual_seed(seed)


def pair_scores(model: ValueNetwork, table: PrefixTable,
                pairs: Pairs) -> tuple[torch.Tensor, torch.Tensor]:
    """Scores of both members of each pair (row_batches.prefix_scores)."""
    scores = prefix_scores(model, table, join_samples(pairs.first, pairs.second))
    return scores[:len(pairs.label)], scores[len(pairs.label):]


def pair_metrics(model: ValueNetwork, table: PrefixTable, pairs: Pairs) -> dict[str, float]:
    """Held-out Bradley-Terry loss and accuracy on the decisive (non-tie) pairs, sibling
    pairs too scored by rows: held-out pairs crowd into few rows (docs/learning.md,
    round 12)."""
    model.eval()
    with torch.no_grad():
        first, second = pair_scores(model, table, pairs)
        label = torch.as_tensor(pairs.label, dtype=torch.float32)
        loss = bradley_terry(first, second, label).item()
    decisive = pairs.label != 0.5
    correct = ((first - second).numpy() > 0) == (pairs.label > 0.5)
    accuracy = float(correct[decisive].mean()) if decisive.any() else math.nan
    return {"loss": loss, "pair_accuracy": accuracy, "score": accuracy}


def value_samples(table: PrefixTable, method: str, rows: np.ndarray) -> Samples:
    """The value's samples of the given rows: preference nets score both endings (one net
    is V~ and Q~); IGP's V~ only h."""
    endings = ("observation", "action") if method != "igp" else ("observation",)
    return join_samples(*(table.samples(rows, e) for e in endings))


def train_value(table: PrefixTable, method: str, config: TrainConfig,
                model_config: ValueConfig | None = None, log_dir: Path | None = None,
                progress: bool = True) -> TrainResult:
    """V~ (and Q~) of one method: Bradley-Terry pairs (pgp, sf_pgp) or MSE (igp)."""
    settings = hparams.SETTINGS[method]
    _seeded(config.seed)
    train_rows, val_rows = table.split(config.held_out, config.seed)
    if settings.value_loss == "mse":
        model_config = model_config or ValueConfig(output_scale=hparams.RETURN_SCALE)
    model = ValueNetwork(model_config or ValueConfig())
    train = value_samples(table, method, train_rows)
    val = value_samples(table, method, val_rows)
    eval_rng = np.random.default_rng([config.seed, 2])
    by_rows = reads_rows(model, table)
    endings = ("observation", "action") if method != "igp" else ("observation",)
    successful = train_rows[table.success[train_rows]]
    partner_rows = train_rows if method != "sf_pgp" else train_rows[~table.success[train_rows]]
    if settings.value_loss == "preference":
        sampler = PairSampler(train, method)
        val_pairs = PairSampler(val, method).sample(config.eval_size, eval_rng)
        siblings = sibling_samplers(table, method, train_rows, val_rows, config)
        val_siblings = None if siblings is None else siblings[1].sample(config.eval_size,
                                                                        eval_rng)
        n_random = config.batch_size - round(config.sibling_pairs * config.batch_size)
        n_siblings = config.sibling_batch or config.batch_size - n_random
        share = 1.0 - n_random / config.batch_size

        def step(rng: np.random.Generator) -> torch.Tensor:
            if by_rows:
                rows = row_batch(table, draw_rows(successful, partner_rows,
                                                  config.rows_per_step, rng), endings)
                scores = model.every_prefix(rows.batch)[rows.index, rows.position]
                a, b, label = pairs_within(rows.prefixes, n_random, method, rng)
                loss = bradley_terry(scores[a], scores[b],
                                     torch.as_tensor(label, dtype=torch.float32))
                if siblings is None:
                    return loss
                pairs = siblings[0].sample(n_siblings, rng)
                # a step's sibling pairs lie in as many rows: one h, a, a' pass each
                first, second = sibling_scores(model, table, pairs)
                return (1 - share) * loss + share * bradley_terry(
                    first, second, torch.as_tensor(pairs.label, dtype=torch.float32))
            pairs = sampler.sample(n_random, rng)
            if siblings is not None:
                pairs = join_pairs(pairs, siblings[0].sample(n_siblings, rng))
            first, second = pair_scores(model, table, pairs)
            label = torch.as_tensor(pairs.label, dtype=torch.float32)
            if siblings is None or config.sibling_batch is None:
                return bradley_terry(first, second, label)
            return ((1 - share) * bradley_terry(first[:n_random], second[:n_random],
                                                label[:n_random])
                    + share * bradley_terry(first[n_random:], second[n_random:],
                                            label[n_random:]))

        def evaluate() -> dict[str, float]:
            metrics = pair_metrics(model, table, val_pairs)
            if val_siblings is None:
                return metrics
            sibling = pair_metrics(model, table, val_siblings)
            share = config.sibling_pairs
            return {**metrics, "sibling_loss": sibling["loss"],
                    "sibling_accuracy": sibling["pair_accuracy"],
                    "score": (1 - share) * metrics["score"] + share * sibling["score"]}
    else:
        scale = model.config.output_scale
        val_set = val.subset(eval_rng.integers(len(val), size=min(config.eval_size, len(val))))

        def targets(samples: Samples) -> torch.Tensor:
            rtg = return_to_go(samples.success, samples.remaining) / scale
            return torch.as_tensor(rtg, dtype=torch.float32)

        def step(rng: np.random.Generator) -> torch.Tensor:
            if by_rows:
                rows = row_batch(table, draw_rows(successful, train_rows,
                                                  config.rows_per_step, rng), endings)
                pick = rng.integers(len(rows.prefixes), size=config.batch_size)
                scores = model.every_prefix(rows.batch)[rows.index[pick], rows.position[pick]]
                return value_mse(scores, targets(rows.prefixes.subset(pick)))
            batch = train.subset(rng.integers(len(train), size=config.batch_size))
            return value_mse(model(table.batch(batch)), targets(batch))

        def evaluate() -> dict[str, float]:
            model.eval()
            with torch.no_grad():
                mse = value_mse(prefix_scores(model, table, val_set), targets(val_set)).item()
            return {"mse": mse, "score": -mse}
    return _fit(model, step, evaluate, config, log_dir, progress)


def sibling_samplers(table: PrefixTable, method: str, train_rows: np.ndarray,
                     val_rows: np.ndarray, config: TrainConfig
                     ) -> tuple[SiblingPairSampler, SiblingPairSampler] | None:
    """Sibling pair samplers of the (h, a) prefixes of the training and held-out rows, or
    None when config.sibling_pairs is 0."""
    if not 0.0 <= config.sibling_pairs <= 1.0:
        raise ValueError("sibling_pairs must be in [0, 1]")
    if config.sibling_batch is not None and (config.sibling_batch < 1
                                             or config.sibling_pairs == 0.0):
        raise ValueError("sibling_batch must be a positive count, with sibling_pairs > 0")
    if config.sibling_pairs == 0.0:
        return None
    if not hasattr(table, "action_nodes"):
        raise ValueError("sibling pairs need a table with tree nodes")

    def sampler(rows: np.ndarray) -> SiblingPairSampler:
        samples = table.samples(rows, "action")
        return SiblingPairSampler(samples, *table.action_nodes(samples), method)

    return sampler(train_rows), sampler(val_rows)


def join_pairs(a: Pairs, b: Pairs) -> Pairs:
    """The pairs of a, then those of b."""
    return Pairs(join_samples(a.first, b.first), join_samples(a.second, b.second),
                 np.concatenate([a.label, b.label]))


def preference_candidates(table: PrefixTable, samples: Samples, q_network: ValueNetwork,
                          rng: np.random.Generator,
                          temperature: float = hparams.TEMPERATURE,
                          count: int = hparams.CANDIDATES, siblings: bool = False
                          ) -> tuple[torch.Tensor, torch.Tensor]:
    """The true next action plus count others (the tree node's siblings first, with
    siblings), and their softmax(Q~ / tau) weights."""
    true = table.next_actions(samples)[:, None, :]
    candidates = np.concatenate(
        [true, table.candidates(samples, count, rng, siblings)], axis=1).astype(np.float32)
    if reads_rows(q_network, table):
        q = candidate_scores(q_network, table, samples, candidates)
    else:
        with torch.no_grad():
            q = q_network(table.batch_with_actions(samples, candidates)).view(len(samples), -1)
    weights = candidate_weights(q, temperature)
    return torch.from_numpy(candidates), weights


def proposal_spread(policy: PolicyNetwork, condition: torch.Tensor,
                    samples: int = 16) -> dict[str, float]:
    """How far the proposals of one history spread (a diagnostic, not a stopping score):
    the standard deviation of each action dimension over samples decoded from the prior,
    averaged over histories, and the mean proposed |a|. A decoder that ignores its latent
    (posterior collapse, or an undertrained CVAE) proposes one point per history; the
    search then cannot branch in that direction."""
    actions = policy.sample(condition, samples)
    sd = actions.std(dim=1).mean(dim=0)
    out = {f"proposal_sd_{i}": float(v) for i, v in enumerate(sd)}
    out["proposal_sd_min"] = float(sd.min())
    out["proposal_norm"] = float(actions.norm(dim=-1).mean())
    return out


def train_policy(table: PrefixTable, method: str, config: TrainConfig,
                 q_network: ValueNetwork | None = None,
                 model_config: PolicyConfig | None = None, log_dir: Path | None = None,
                 progress: bool = True) -> TrainResult:
    """pi_theta of one method: imitation of successful actions (igp) or the
    preference-weighted CVAE over candidates scored by q_network (pgp, sf_pgp)."""
    settings = hparams.SETTINGS[method]
    imitation = settings.policy_loss == "imitation"
    if not imitation and q_network is None:
        raise ValueError(f"{method}'s policy needs the trained Q~ network")
    _seeded(config.seed)
    model = PolicyNetwork(model_config or PolicyConfig())
    if config.policy_histories not in ("all", "successful"):
        raise ValueError("policy_histories must be 'all' or 'successful'")
    successful_only = imitation or config.policy_histories == "successful"
    if config.policy_candidates not in ("data", "siblings"):
        raise ValueError("policy_candidates must be 'data' or 'siblings'")
    siblings = config.policy_candidates == "siblings"
    train_rows, val_rows = table.split(config.held_out, config.seed)
    if successful_only and not (table.success[train_rows].any()
                                and table.success[val_rows].any()):
        raise ValueError("no policy data (the policy reads successful trajectories only)")
    train = table.decisions(train_rows, successful_only=successful_only)
    val = table.decisions(val_rows, successful_only=successful_only)
    if not len(train) or not len(val):
        raise ValueError("no policy data")
    eval_rng = np.random.default_rng([config.seed, 2])
    val_set = val.subset(eval_rng.integers(len(val), size=min(config.eval_size, len(val))))
    val_candidates = (None if imitation else
                      preference_candidates(table, val_set, q_network, eval_rng,
                                            config.temperature, config.candidates,
                                            siblings))
    beta = settings.beta if config.beta is None else config.beta

    by_rows = reads_rows(model, table)
    policy_rows = train_rows[table.success[train_rows]] if successful_only else train_rows

    def loss_of(samples: Samples, candidates: tuple[torch.Tensor, torch.Tensor] | None,
                rng: np.random.Generator | None,
                condition: torch.Tensor | None = None) -> torch.Tensor:
        if condition is None:
            condition = model.condition(table.batch(samples))
        if imitation:
            actions = torch.from_numpy(table.next_actions(samples))
            return cvae_elbo(model, actions, condition, beta)
        actions, weights = candidates or preference_candidates(
            table, samples, q_network, rng, config.temperature, config.candidates,
            siblings)
        return weighted_cvae(model, actions, condition, weights, beta)

    def step(rng: np.random.Generator) -> torch.Tensor:
        if by_rows:  # the conditions of decisions from a quarter as many whole rows
            rows = policy_rows[rng.integers(len(policy_rows),
                                            size=max(4, config.batch_size // 4))]
            batch = row_batch(table, rows, ("observation",))
            pick = rng.choice(decisions_in(batch), size=config.batch_size)
            condition = model.history.every_token(batch.batch)[batch.index[pick],
                                                                batch.position[pick]]
            return loss_of(batch.prefixes.subset(pick), None, rng, condition)
        return loss_of(train.subset(rng.integers(len(train), size=config.batch_size)), None,
                       rng)

    def evaluate() -> dict[str, float]:
        model.eval()
        state = torch.random.get_rng_state()
        torch.manual_seed(config.seed)  # the same ELBO noise at every evaluation
        with torch.no_grad():
            condition = model.condition(table.batch(val_set))
            loss = loss_of(val_set, val_candidates, None, condition).item()
            spread = proposal_spread(model, condition)
        torch.random.set_rng_state(state)
        return {"loss": loss, "score": -loss, **spread}

    return _fit(model, step, evaluate, config, log_dir, progress)
