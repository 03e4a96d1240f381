"""What an observation at the light is worth: in tree data, to a scripted policy, to a planner.

Three figures, each printed as one line:

- per data directory: the share of trajectories that observe within 0.5 of the light
  (x = 4) after the tree's root, and the success rate with and without such an
  observation (labels that credit information should favour the first);
- --scripted N: two history-only policies on N rooms from the true start, both
  heading for the goal from a Thompson draw of the Kalman estimate
  (domains.light_dark_rollout): from o0 on, or after walking to the light first;
- --episodes N --models A B ...: guided episodes (100 simulations, wave 8) per
  checkpoint directory, with how often the true state got within 1 of the light.

    .venv/bin/python scripts/probe_light_information.py --data runs/ld/spread_300 \
        runs/ld/spread_est_300 --scripted 400 \
        --models runs/ld/r11/grid/pgp_100_s0 runs/ld/r13/pgp_100_s0 --episodes 30
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from pgp_planner.domains.light_dark_problem import sample_light_dark
from pgp_planner.domains.light_dark_rollout import PositionEstimate
from pgp_planner.learning.checkpoint import load_checkpoint
from pgp_planner.learning.episodes import load_networks, method_options, run_guided_episode
from pgp_planner.learning.pipeline import VALUE_FILE
from pgp_planner.learning.prefixes import PrefixTable
from pgp_planner.pomcpow.rng import FastRng

LIGHT_X = 4.0


def data_line(directory: Path) -> str:
    """Share of trajectories that observe at the light, and success with / without."""
    table = PrefixTable.load(directory, len(list(directory.glob("tree_*.npz"))))
    xs = table.tokens[:, 0::2, 0]  # the observations' x, o0 first
    steps = np.arange(xs.shape[1])
    after_root = (steps[None] > table.starts[:, None]) & (steps[None] <= table.lengths[:, None])
    lit = (after_root & (np.abs(xs - LIGHT_X) < 0.5)).any(1)
    return (f"{directory}: {len(lit)} trajectories, {lit.mean():.3f} observe at the light; "
            f"success {table.success[lit].mean():.3f} with, {table.success[~lit].mean():.3f}"
            " without")


def scripted_line(rooms: int) -> str:
    """Success and steps of the estimate policy from o0, and after the light first."""
    lines = []
    for light_first in (False, True):
        outcomes = []
        for seed in range(rooms):
            setup = sample_light_dark(np.random.default_rng([seed, 0]))
            room, rng = setup.domain, FastRng(seed)
            state, estimate = setup.state, PositionEstimate(setup.domain, setup.observation)
            lit, steps, terminal = not light_first, 0, False
            while steps < setup.horizon and not terminal:
                lit = lit or estimate.x >= LIGHT_X - 0.3
                action = estimate.action(rng) if lit else (
                    min(room.config.max_step, LIGHT_X - estimate.x), 0.0)
                state, observation, _, terminal = room.step(state, action, rng)
                estimate.update(action, observation)
                steps += 1
            outcomes.append((terminal, steps))
        done = np.array(outcomes)
        wins = done[:, 0] == 1
        lines.append(f"{'light first' if light_first else 'from o0'}: success "
                     f"{wins.mean():.3f}, steps of successes {done[wins, 1].mean():.1f}")
    return f"scripted, {rooms} rooms: " + "; ".join(lines)


def episodes_line(model: Path, episodes: int, first_seed: int) -> str:
    """Guided episodes of one checkpoint directory and how often they reach the light."""
    method = load_checkpoint(model / VALUE_FILE)[1]["method"]
    options = method_options(method, 100, wave_size=8)
    networks = load_networks(model)
    outcomes = []
    for seed in range(first_seed, first_seed + episodes):
        episode = run_guided_episode(seed, options, networks)
        outcomes.append((episode.success, episode.steps, episode.states[:, 0].max()))
    done = np.array(outcomes, dtype=float)
    wins = done[:, 0] == 1
    return (f"{model} ({method}), rooms {first_seed}-{first_seed + episodes - 1}: success "
            f"{wins.mean():.3f}, steps of successes {done[wins, 1].mean():.1f}, "
            f"{(done[:, 2] > LIGHT_X - 1).mean():.3f} of episodes within 1 of the light")


def main() -> None:
    """Parse and print the asked-for lines."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, nargs="*", default=[])
    parser.add_argument("--scripted", type=int, default=0, help="rooms (0: skip)")
    parser.add_argument("--models", type=Path, nargs="*", default=[])
    parser.add_argument("--episodes", type=int, default=30)
    parser.add_argument("--first-seed", type=int, default=10900,
                        help="first validation room")
    args = parser.parse_args()
    torch.set_num_threads(1)
    for directory in args.data:
        print(data_line(directory))
    if args.scripted:
        print(scripted_line(args.scripted))
    for model in args.models:
        print(episodes_line(model, args.episodes, args.first_seed))


if __name__ == "__main__":
    main()
