"""Fetching search trees for the learning step, in the planner core's tree-file format.

Actions are stored as 8-D tokens and observations as flat RGB-D + grasp-bit vectors
(see types.py), which tree_arrays reads through numpy's __array__ protocol. Definition:
N trees are the first N planning calls, in (episode seed, step) order, of unguided
episodes of the manifest's scenario with seeds seed, seed + 1, ..., as pgp_planner.tree_data.collect
defines them for light-dark; each episode depends only on its seed.
"""

from __future__ import annotations

import warnings
from contextlib import closing
from dataclasses import asdict
from functools import partial
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pgp_fetch.belief import BeliefGenerationError
from pgp_fetch.config import FetchConfig
from pgp_planner.evaluation_backends import run_jobs
from pgp_planner.fetch_episode import run_fetch_episode
from pgp_planner.pomcpow.domain import History
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.pomcpow.search import SearchResult
from pgp_planner.tree_data.collect import write_trees
from pgp_planner.tree_data.export import tree_arrays
from pgp_planner.tree_data.manifest import Manifest, code_version

DEFINITION = " ".join(__doc__.split("Definition:")[1].split())


def fetch_episode_trees(seed: int, options: POMCPOWOptions, n_particles: int,
                        config: FetchConfig, scenario: str = "known_classes"
                        ) -> list[dict[str, np.ndarray]]:
    """Every tree of one unguided episode, as export arrays, in step order; none for a
    scene where no initial belief can be drawn (BeliefGenerationError: no pose for the
    hidden target passes the tests), so one such scene does not end a collection."""
    trees: list[dict[str, np.ndarray]] = []

    def keep(step: int, history: History, result: SearchResult) -> None:
        trees.append(tree_arrays(history, result, seed))

    try:
        run_fetch_episode(seed, options, n_particles=n_particles, scenario=scenario,
                          config=config, record=True, on_search=keep)
    except BeliefGenerationError as error:
        warnings.warn(f"episode {seed} gives no trees: {error}", stacklevel=1)
    return trees


def collect_fetch_trees(out_dir: Path, num_trees: int, options: POMCPOWOptions, *,
                        seed: int = 0, n_particles: int = 20, workers: int = 1,
                        config: FetchConfig | None = None,
                        scenario: str = "known_classes", progress: bool = False,
                        backend: str = "local", address: str | None = None) -> Manifest:
    """Write num_trees tree files and manifest.json into out_dir; return the manifest.
    Episodes run on backend (evaluation_backends: "local" over workers processes, "ray"
    as tasks, on the cluster at address if given); trees are written here, in seed
    order, so the files do not depend on where the episodes ran."""
    if num_trees <= 0:
        raise ValueError("num_trees must be positive")
    config = config or FetchConfig()
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = Manifest(domain={"name": f"fetch_{scenario}", "config": asdict(config),
                                "n_particles": n_particles},
                        options=asdict(options), seed=seed, definition=DEFINITION,
                        code_version=code_version())
    run = partial(fetch_episode_trees, options=options, n_particles=n_particles,
                  config=config, scenario=scenario)
    seeds = range(seed, seed + num_trees)
    bar = tqdm(total=num_trees, desc=f"trees ({scenario})", unit="tree", disable=not progress)
    with closing(run_jobs(run, seeds, backend, workers, address)) as episodes:
        write_trees(episodes, out_dir, manifest, num_trees, bar)
    bar.close()
    manifest.write(out_dir)
    return manifest
