"""An affine map from a preference score to reward units.

Bradley-Terry scores are defined up to an offset and their scale is the log-odds of a
preference, while the search adds them to in-tree rewards (-1 per step, +100 on entering
the goal). fit_reward_map finds the least-squares scale and offset that turn the scores
of held-in prefixes into their return-to-go, so a leaf's value and a reached goal are in
one currency; the ranking the scores learned is unchanged (the scale is positive when
they rank at all).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from pgp_planner.learning.labels import return_to_go
from pgp_planner.learning.models import ValueNetwork
from pgp_planner.learning.prefixes import PrefixTable


def fit_reward_map(model: ValueNetwork, table: PrefixTable, rows: np.ndarray,
                   samples: int = 20_000, seed: int = 0,
                   chunk: int = 1024) -> tuple[float, float]:
    """(scale, offset) with scale * V~(h) + offset ~ return-to-go(h) on observation-ending
    prefixes of rows (a random subset of at most samples)."""
    prefixes = table.samples(rows, "observation")
    rng = np.random.default_rng([seed, 4])
    prefixes = prefixes.subset(rng.permutation(len(prefixes))[:samples])
    model.eval()
    with torch.no_grad():
        scores = np.concatenate([
            model(table.batch(prefixes.subset(np.arange(i, min(i + chunk, len(prefixes))))))
            .double().numpy() for i in range(0, len(prefixes), chunk)])
    target = return_to_go(prefixes.success, prefixes.remaining)
    scale, offset = np.polyfit(scores, target, 1)
    return float(scale), float(offset)


def in_reward_units(model: ValueNetwork, table: PrefixTable) -> dict[str, float]:
    """Set model's search output (output_scale, output_offset) to the reward map fitted on
    every row of table, and return it. On light-dark a raw preference score beside the
    in-tree rewards misled the search's sums; in reward units PGP's value solved 81 of 100
    validation rooms against 73 raw (docs/learning.md, "Preference values in reward
    units"). Training is unaffected: the losses read the raw scores."""
    scale, offset = fit_reward_map(model, table, np.arange(len(table)))
    model.config = replace(model.config, output_scale=scale, output_offset=offset)
    return {"scale": scale, "offset": offset}
