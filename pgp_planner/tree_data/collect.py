"""Collect N light-dark search trees with unguided POMCPOW over a worker pool.

Two layouts; each tree depends only on its episode seed, so the data do not depend on the
number of workers.

Definition (layout "episodes"): N trees are the first N planning calls, in (episode seed,
step) order, of unguided episodes with seeds seed, seed + 1, ...; each episode runs to
completion (success or horizon) and every one of its planning calls is one tree; trees
beyond N of the last episode are dropped.

Definition (layout "spread"): tree i comes from episode seed + i: an unguided episode at
the search options' budget runs to completion, one of its planning steps is drawn
uniformly (from the episode seed), and a recorded search at tree_simulations is run
from that step's belief and history. N trees are N different rooms, each seen once at
some point of an episode, and their labels come from a deeper search.
"""

from __future__ import annotations

import multiprocessing
from dataclasses import asdict
from functools import partial
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pgp_planner.domains.light_dark import LightDarkConfig
from pgp_planner.domains.light_dark_problem import run_light_dark_episode, sample_light_dark
from pgp_planner.domains.light_dark_rollout import ROLLOUTS, EstimateRollout
from pgp_planner.episode import step_seed
from pgp_planner.pomcpow.domain import History, ParticleBelief
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.pomcpow.search import POMCPOW, SearchResult
from pgp_planner.tree_data.export import tree_arrays, write_tree
from pgp_planner.tree_data.manifest import Manifest, TreeFile, code_version

LAYOUTS = ("episodes", "spread")
DEFINITIONS = {
    layout: __doc__.split(f'Definition (layout "{layout}"): ')[1].split("\n\n")[0]
    .replace("\n", " ").strip()
    for layout in LAYOUTS}

TreeArrays = dict[str, np.ndarray]


def episode_trees(seed: int, options: POMCPOWOptions) -> list[TreeArrays]:
    """Every tree of one episode, as export arrays, in step order."""
    trees: list[TreeArrays] = []

    def keep(step: int, history: History, result: SearchResult) -> None:
        trees.append(tree_arrays(history, result, seed))

    run_light_dark_episode(seed, options, record=True, on_search=keep)
    return trees


def spread_tree(seed: int, options: POMCPOWOptions, tree_simulations: int,
                rollout: str = "random") -> list[TreeArrays]:
    """The one tree of episode seed in the "spread" layout; rollout is the recorded
    search's rollout policy (light_dark_rollout.ROLLOUTS; the episode before it is
    always unguided with random rollouts)."""
    episode = run_light_dark_episode(seed, options)
    step = int(np.random.default_rng([seed, 3]).integers(episode.steps))
    setup = sample_light_dark(np.random.default_rng([seed, 0]))
    history = History(list(map(tuple, episode.observations[:step + 1])),
                      list(map(tuple, episode.actions[:step])))
    evaluator = (EstimateRollout(setup.domain, options.discount) if rollout == "estimate"
                 else None)
    planner = POMCPOW(setup.domain, options, evaluator=evaluator)
    result = planner.search(ParticleBelief(episode.beliefs[step]), history,
                            seed=step_seed(seed, 10_000 + step),
                            max_depth=min(options.max_depth, setup.horizon - step),
                            num_simulations=tree_simulations, record=True)
    return [tree_arrays(history, result, seed)]


def collect_trees(out_dir: Path, num_trees: int, options: POMCPOWOptions, seed: int = 0,
                  workers: int = 1, progress: bool = True, layout: str = "episodes",
                  tree_simulations: int | None = None, rollout: str = "random") -> Manifest:
    """Write num_trees tree files and manifest.json into out_dir; return the manifest.
    tree_simulations is the recorded search's budget in the "spread" layout (default:
    the options' own), rollout its rollout policy (ROLLOUTS; "estimate" needs spread)."""
    if num_trees <= 0:
        raise ValueError("num_trees must be positive")
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}")
    if rollout not in ROLLOUTS:
        raise ValueError(f"rollout must be one of {ROLLOUTS}")
    if rollout != "random" and layout != "spread":
        raise ValueError("a rollout other than random needs the spread layout")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = Manifest(domain={"name": "light_dark", "config": asdict(LightDarkConfig())},
                        options=asdict(options), seed=seed, definition=DEFINITIONS[layout],
                        code_version=code_version(), layout=layout,
                        tree_simulations=tree_simulations or options.num_simulations,
                        rollout=rollout)
    seeds = range(seed, seed + num_trees)  # every episode gives at least one tree
    run = (partial(episode_trees, options=options) if layout == "episodes" else
           partial(spread_tree, options=options,
                   tree_simulations=tree_simulations or options.num_simulations,
                   rollout=rollout))
    with tqdm(total=num_trees, unit="tree", disable=not progress) as bar:
        if workers <= 1:
            write_trees(map(run, seeds), out_dir, manifest, num_trees, bar)
        else:
            with multiprocessing.get_context("spawn").Pool(workers) as pool:
                write_trees(pool.imap(run, seeds), out_dir, manifest, num_trees, bar)
    manifest.write(out_dir)
    return manifest


def write_trees(episodes, out_dir: Path, manifest: Manifest, num_trees: int,
                bar: tqdm) -> None:
    """Write trees from episodes in order until num_trees are written."""
    for trees in episodes:
        for arrays in trees[:num_trees - len(manifest.files)]:
            name = f"tree_{len(manifest.files):06d}.npz"
            write_tree(out_dir / name, arrays)
            manifest.files.append(TreeFile(
                name, int(arrays["episode_seed"]), int(arrays["step"]),
                len(arrays["success"]), int(arrays["success"].sum()),
                len(arrays["actions"])))
            bar.update(1)
        if len(manifest.files) >= num_trees:
            return
