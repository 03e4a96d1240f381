"""Light-dark value-training speed: ms per sibling-pair value step and s per held-out
evaluation, with sibling pairs scored as two prefixes apart or in one shared pass.

A value step of the sibling-pair recipe (docs/learning.md, rounds 9-12) is a row batch
of random pairs plus --sibling-batch sibling pairs, forward and backward; an evaluation
scores --eval-size held-out random pairs and as many sibling pairs (training scores
both by rows: a step's sibling pairs lie in as many distinct rows, where the shared pass
saves half the tokens, while held-out pairs crowd into few rows). Each way of scoring
runs on the same drawn batches, alternating --repeats times, so a shared machine's load
falls on all of them alike. Times are CPU seconds of this process (one torch thread),
median over the steps.

    .venv/bin/python scripts/benchmark_training.py --data runs/ld/spread_300 --trees 10
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from pgp_planner.learning import hparams
from pgp_planner.learning.labels import Pairs, PairSampler
from pgp_planner.learning.losses import bradley_terry
from pgp_planner.learning.models import HistoryEncoderConfig, ValueConfig, ValueNetwork
from pgp_planner.learning.prefixes import PrefixTable, join_samples
from pgp_planner.learning.row_batches import draw_rows, pairs_within, row_batch, sibling_scores
from pgp_planner.learning.training import (
    TrainConfig,
    pair_scores,
    sibling_samplers,
    value_samples,
)

PairScorer = Callable[[ValueNetwork, PrefixTable, Pairs], tuple[torch.Tensor, torch.Tensor]]


def padded_pairs(model: ValueNetwork, table: PrefixTable,
                 pairs: Pairs) -> tuple[torch.Tensor, torch.Tensor]:
    """Both members as padded prefixes, each its own pass (the scoring before round 12)."""
    return model(table.batch(pairs.first)), model(table.batch(pairs.second))


SCORERS: dict[str, PairScorer] = {"padded prefixes": padded_pairs,
                                  "rows (prefix_scores)": pair_scores,
                                  "shared pass (sibling_scores)": sibling_scores}


def cpu_time(run: Callable[..., object], *args: object) -> float:
    start = time.process_time()
    run(*args)
    return time.process_time() - start


def value_step(model: ValueNetwork, table: PrefixTable, scorer: PairScorer, step) -> None:
    """One sibling-pair value step's forward and backward: the row batch's random pairs
    and the sibling pairs, their losses weighted half and half."""
    rows, (a, b, label), pairs = step
    scores = model.every_prefix(rows.batch)[rows.index, rows.position]
    loss = bradley_terry(scores[a], scores[b], torch.as_tensor(label).float())
    first, second = scorer(model, table, pairs)
    sibling = bradley_terry(first, second, torch.as_tensor(pairs.label).float())
    (0.5 * loss + 0.5 * sibling).backward()


def sibling_part(model: ValueNetwork, table: PrefixTable, scorer: PairScorer, step) -> None:
    """The sibling pairs of a step alone, forward and backward."""
    first, second = scorer(model, table, step[2])
    (first - second).sum().backward()


def evaluation(model: ValueNetwork, table: PrefixTable, scorer: PairScorer, held_out,
               held_out_siblings) -> None:
    """Score the held-out random pairs (padded prefixes before round 12, rows since) and
    sibling pairs, as an early-stopping evaluation does."""
    with torch.no_grad():
        (padded_pairs if scorer is padded_pairs else pair_scores)(model, table, held_out)
        scorer(model, table, held_out_siblings)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--trees", type=int, default=10)
    parser.add_argument("--method", choices=("pgp", "sf_pgp"), default="pgp")
    parser.add_argument("--width", type=int, default=64)
    parser.add_argument("--feedforward", type=int, default=256)
    parser.add_argument("--rows-per-step", type=int, default=32)
    parser.add_argument("--sibling-batch", type=int, default=64)
    parser.add_argument("--eval-size", type=int, default=2048)
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    torch.set_num_threads(1)
    table = PrefixTable.load(args.data, args.trees)
    config = TrainConfig(steps=1, batch_size=hparams.value_batch_size(args.trees),
                         learning_rate=3e-4, sibling_pairs=0.5,
                         sibling_batch=args.sibling_batch)
    train_rows, val_rows = table.split(config.held_out, config.seed)
    siblings, val_siblings = sibling_samplers(table, args.method, train_rows, val_rows, config)
    model = ValueNetwork(ValueConfig(encoder=HistoryEncoderConfig(
        width=args.width, feedforward=args.feedforward)))
    rng = np.random.default_rng(0)
    successful = train_rows[table.success[train_rows]]
    n_random = config.batch_size - round(config.sibling_pairs * config.batch_size)
    steps = []
    for _ in range(args.steps):
        rows = row_batch(table, draw_rows(successful, train_rows, args.rows_per_step, rng),
                         ("observation", "action"))
        steps.append((rows, pairs_within(rows.prefixes, n_random, args.method, rng),
                      siblings.sample(args.sibling_batch, rng)))
    held_out = PairSampler(value_samples(table, args.method, val_rows), args.method).sample(
        args.eval_size, rng)
    held_out_siblings = val_siblings.sample(args.eval_size, rng)
    lengths = join_samples(held_out_siblings.first, held_out_siblings.second).length
    print(f"{args.trees} trees, width {args.width}: value batch {config.batch_size} pairs in "
          f"{args.rows_per_step} rows + {args.sibling_batch} sibling pairs; held-out "
          f"{args.eval_size} + {args.eval_size} pairs (sibling prefix length mean "
          f"{lengths.mean():.1f}, max {lengths.max()})")
    times: dict[str, dict[str, list[float]]] = {
        name: {"step": [], "siblings": [], "evaluation": []} for name in SCORERS}
    for _ in range(args.repeats):
        for name, scorer in SCORERS.items():
            model.train()
            for step in steps:
                times[name]["step"].append(cpu_time(value_step, model, table, scorer, step))
                times[name]["siblings"].append(
                    cpu_time(sibling_part, model, table, scorer, step))
            model.eval()
            times[name]["evaluation"].append(
                cpu_time(evaluation, model, table, scorer, held_out, held_out_siblings))
    print("| sibling pairs scored as | value step, ms | its sibling part, ms | "
          "held-out evaluation, s |")
    print("| --- | --- | --- | --- |")
    for name, spent in times.items():
        print(f"| {name} | {1e3 * np.median(spent['step']):.0f} | "
              f"{1e3 * np.median(spent['siblings']):.0f} | "
              f"{np.median(spent['evaluation']):.2f} |")


if __name__ == "__main__":
    main()
