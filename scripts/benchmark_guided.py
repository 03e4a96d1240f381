"""Guided search: does batching leaves change the result, and what does it save?

Runs the same seeded first-step searches of random light-dark problems with wave_size 1
(exact sequential POMCPOW) and wave_size 8 (8 leaves per network call, virtual loss 1),
and prints the root value and the chosen action's direction as mean [95% t CI] for
both, their difference, the network calls and the milliseconds per planning call.

    .venv/bin/python scripts/benchmark_guided.py --models runs/models/pgp_50_s0 \
        --method pgp --searches 100
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import torch

from pgp_planner.domains.light_dark_problem import sample_light_dark
from pgp_planner.learning.episodes import load_networks, method_options
from pgp_planner.learning.guide import NetworkGuide
from pgp_planner.pomcpow.domain import History
from pgp_planner.pomcpow.search import POMCPOW
from pgp_planner.stats import mean_interval


def searches(networks, method: str, wave: int, n: int, simulations: int) -> dict:
    """Root values, chosen-action angles, network calls and times of n searches."""
    values, angles, calls, times = [], [], [], []
    options = method_options(method, simulations, wave_size=wave)
    for seed in range(n):
        setup = sample_light_dark(np.random.default_rng([seed, 0]))
        guide = NetworkGuide(*networks)
        planner = POMCPOW(setup.domain, options, proposal=guide, evaluator=guide)
        start = time.perf_counter()
        result = planner.search(setup.belief, History([setup.observation], []), seed=seed,
                                 max_depth=30)
        times.append(time.perf_counter() - start)
        values.append(result.value)
        angles.append(math.atan2(result.action[1], result.action[0]))
        calls.append(guide.forward_calls)
    return {"value": values, "angle": angles, "calls": calls, "time": times}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", type=Path, required=True)
    parser.add_argument("--method", default="pgp")
    parser.add_argument("--searches", type=int, default=100)
    parser.add_argument("--simulations", type=int, default=100)
    args = parser.parse_args()
    torch.set_num_threads(1)
    networks = load_networks(args.models)
    runs = {w: searches(networks, args.method, w, args.searches, args.simulations)
            for w in (1, 8)}
    for key in ("value", "angle", "calls", "time"):
        cells = [f"wave {w}: {mean_interval(runs[w][key])}" for w in (1, 8)]
        print(f"{key:>6}  " + "   ".join(cells))
    for key in ("value", "angle"):
        a, b = np.array(runs[1][key]), np.array(runs[8][key])
        se = math.sqrt(a.var(ddof=1) / len(a) + b.var(ddof=1) / len(b))
        diff = b.mean() - a.mean()
        print(f"{key} difference (8 - 1): {diff:.3f} +- {1.96 * se:.3f} (95%), "
              f"{'agree' if abs(diff) <= 1.96 * se else 'DIFFER'}")
    print(f"ms per planning call: {1000 * np.mean(runs[1]['time']):.1f} (wave 1), "
          f"{1000 * np.mean(runs[8]['time']):.1f} (wave 8)")


if __name__ == "__main__":
    main()
