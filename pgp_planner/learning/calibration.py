"""Maps from a preference score to reward units.

Bradley-Terry scores are defined up to an offset and their scale is the log-odds of a
preference, while the search adds them to in-tree rewards (-1 per step, +100 on entering
the goal). fit_success_link reads the score as the log-odds of success (Platt scaling on
the training prefixes) and the search value as the expected return-to-go under it, the
map the pipeline stores; fit_reward_map, the least-squares affine map onto the
return-to-go, is kept for the ablations. Both leave the ranking the scores learned
unchanged (increasing when the scores rank at all).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from pgp_planner.learning.labels import return_to_go
from pgp_planner.learning.models import ValueNetwork
from pgp_planner.learning.prefixes import PrefixTable, Samples
from pgp_planner.learning.row_batches import prefix_scores


def _scored_prefixes(model: ValueNetwork, table: PrefixTable, rows: np.ndarray,
                     samples: int, seed: int, chunk: int = 1024) -> tuple[np.ndarray, Samples]:
    """Raw V~ of observation-ending prefixes of rows (a random subset of at most samples)."""
    prefixes = table.samples(rows, "observation")
    rng = np.random.default_rng([seed, 4])
    prefixes = prefixes.subset(rng.permutation(len(prefixes))[:samples])
    model.eval()
    with torch.no_grad():
        scores = prefix_scores(model, table, prefixes, chunk).double().numpy()
    return scores, prefixes


def fit_reward_map(model: ValueNetwork, table: PrefixTable, rows: np.ndarray,
                   samples: int = 20_000, seed: int = 0) -> tuple[float, float]:
    """(scale, offset) with scale * V~(h) + offset ~ return-to-go(h) on observation-ending
    prefixes of rows (a random subset of at most samples)."""
    scores, prefixes = _scored_prefixes(model, table, rows, samples, seed)
    target = return_to_go(prefixes.success, prefixes.remaining)
    scale, offset = np.polyfit(scores, target, 1)
    return float(scale), float(offset)


def fit_success_link(model: ValueNetwork, table: PrefixTable, rows: np.ndarray,
                     samples: int = 20_000, seed: int = 0,
                     iterations: int = 50) -> dict[str, float]:
    """Platt scaling: P(success | h) = sigmoid(a * V~(h) + b) by logistic regression on
    observation-ending prefixes of rows, and the two classes' mean return-to-go, so that
    search reads E[return-to-go | h] = m_fail + (m_success - m_fail) * P(success | h).

    Why not the least-squares map: a preference score ranks successes over failures but
    leaves failures unranked (within them it may even fall with the return-to-go), so an
    affine fit to the return-to-go can flatten it to a near-constant."""
    scores, prefixes = _scored_prefixes(model, table, rows, samples, seed)
    if prefixes.success.all() or not prefixes.success.any():
        raise ValueError("the success link needs prefixes of successes and of failures")
    success = prefixes.success.astype(float)
    design = np.stack([scores, np.ones_like(scores)], axis=1)
    weights = np.zeros(2)
    for _ in range(iterations):  # Newton's method on the log-likelihood (convex)
        p = 1.0 / (1.0 + np.exp(-design @ weights))
        hessian = design.T @ (design * (p * (1 - p))[:, None]) + 1e-9 * np.eye(2)
        step = np.linalg.solve(hessian, design.T @ (success - p))
        weights += step
        if np.abs(step).max() < 1e-10:
            break
    rtg = return_to_go(prefixes.success, prefixes.remaining)
    won, lost = rtg[prefixes.success].mean(), rtg[~prefixes.success].mean()
    return {"a": float(weights[0]), "b": float(weights[1]), "success_mean": float(won),
            "failure_mean": float(lost)}


def fit_success_return(model: ValueNetwork, table: PrefixTable, rows: np.ndarray,
                       samples: int = 20_000, seed: int = 0) -> tuple[float, float, float]:
    """(slope, intercept, ceiling) of the least-squares line return-to-go ~ intercept +
    slope * V~(h) over the successful observation-ending prefixes of rows, and their
    highest return-to-go (ValueConfig.success_return): how much sooner a higher-scored
    success arrives, which the successes' mean of fit_success_link leaves out."""
    scores, prefixes = _scored_prefixes(model, table, rows, samples, seed)
    won = prefixes.success
    if won.sum() < 2:
        raise ValueError("the success return needs at least two successful prefixes")
    rtg = return_to_go(won, prefixes.remaining)[won]
    slope, intercept = np.polyfit(scores[won], rtg, 1)
    return float(slope), float(intercept), float(rtg.max())


def in_reward_units(model: ValueNetwork, table: PrefixTable) -> dict[str, float]:
    """Set model's search output to the expected return-to-go under the success link
    fitted on every row of table (fit_success_link), and return the fit: the search sums
    a leaf's value with in-tree rewards, so the value must be in their units (evidence:
    docs/learning.md, "Round 5: values in reward units, data sizes"). Training is
    unaffected: the losses read the raw scores."""
    link = fit_success_link(model, table, np.arange(len(table)))
    with_success_link(model, link)
    return link


def with_success_link(model: ValueNetwork, link: dict[str, float]) -> None:
    """Set model's search output to fit_success_link's expected return-to-go."""
    model.config = replace(model.config, success_link=(link["a"], link["b"]),
                           output_scale=link["success_mean"] - link["failure_mean"],
                           output_offset=link["failure_mean"])
