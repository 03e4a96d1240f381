"""The fetching evaluation table (hand-made results with known intervals), its figure,
and the PLACE value map (grid shape, the network really ranks the candidates)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch
from torch import nn

from pgp_fetch.config import FetchConfig
from pgp_fetch.types import FetchState, ObjectPose
from pgp_planner.cli import fetch_eval_table
from pgp_planner.learning.experiment import read_csv, write_csv
from pgp_planner.learning.fetch_data import candidates_batch
from pgp_planner.learning.fetch_eval import failure_kinds
from pgp_planner.learning.fetch_guide import load_fetch_networks
from pgp_planner.learning.fetch_value_map import (
    occluder,
    place_grid,
    place_value_grid,
    plot_place_value_maps,
)
from pgp_planner.learning.tokens import TokenBatch
from pgp_planner.pomcpow.domain import History
from tests.learning.helpers import single_threaded

CONFIG = FetchConfig()
OBSERVATION = 16385


def result(method: str, successes: list[bool], steps: list[int]) -> dict[str, object]:
    """An evaluate_fetch summary; the last episode found no feasible action (no time)."""
    episodes = [{"seed": 1000 + i, "success": ok, "steps": n, "planning_s_per_call": 0.1 * n,
                 "failure": "" if ok else "horizon"}
                for i, (ok, n) in enumerate(zip(successes, steps, strict=True))]
    episodes.append({"seed": 1000 + len(episodes), "success": False, "steps": None,
                     "no_feasible_action": True})
    return {"method": method, "scenario": "known_classes", "model": None,
            "episodes": len(episodes), "first_seed": 1000, "simulations": 12,
            "particles": 10, "exploration": 100, "episodes_detail": episodes}


def test_table_rows_have_wilson_and_t_intervals_and_reruns_replace_rows(
        tmp_path: Path) -> None:
    unguided = result("unguided", [True, False, True, False, True, False, False],
                      [4, 8, 6, 8, 8, 8, 8])
    pgp = result("pgp", [True, False, False, False, False, False, False], [5, 8, 8, 8, 8, 8, 8])
    files = []
    for name, data in (("u", unguided), ("p", pgp)):
        files.append(tmp_path / f"{name}.json")
        files[-1].write_text(json.dumps(data))
    table, figure = tmp_path / "eval.csv", tmp_path / "eval.png"
    fetch_eval_table.main([*map(str, files), "--csv", str(table), "--figure", str(figure)])
    fetch_eval_table.main([str(files[0]), "--csv", str(table), "--figure", str(figure)])
    rows = {r["method"]: r for r in read_csv(table)}
    assert len(rows) == 2 and figure.stat().st_size > 1000
    row = rows["unguided"]
    assert (row["episodes"], row["successes"], row["simulations"]) == ("8", "3", "12")
    # Wilson 3/8 by hand: centre 0.41555, half-width 0.27871
    assert float(row["success"]) == 0.375
    assert float(row["success_low"]) == pytest.approx(0.13684, abs=1e-4)
    assert float(row["success_high"]) == pytest.approx(0.69426, abs=1e-4)
    # steps of the successes 4, 6, 8: mean 6, sd 2, t(0.975, 2) = 4.3027
    half = 4.302653 * 2 / math.sqrt(3)
    assert float(row["steps"]) == 6.0
    assert float(row["steps_low"]) == pytest.approx(6 - half, abs=1e-4)
    # planning time: the 7 episodes that planned (0.1 s per step of each)
    assert float(row["time_s"]) == pytest.approx(0.1 * np.mean([4, 8, 6, 8, 8, 8, 8]))
    one = rows["pgp"]  # one success: a mean without bounds
    assert float(one["steps"]) == 5.0 and math.isnan(float(one["steps_low"]))


def test_runs_on_the_same_scenes_are_paired_and_every_episode_is_listed(
        tmp_path: Path) -> None:
    """fetch_eval_table --episodes-csv / --paired-csv: one row per episode of every run, and
    for every two runs the scenes only one fetched with the exact McNemar p; two readings of
    one method at one budget are two rows of the summary, not one."""
    from pgp_planner.stats import mcnemar_exact

    unguided = result("unguided", [True, False, True, False, True, False, False],
                      [4, 8, 6, 8, 8, 8, 8])
    pgp = result("pgp", [True, True, True, True, True, False, True], [3, 4, 3, 5, 4, 8, 2])
    pgp["model"] = "models/fetch/pgp_unknown"
    candidates = dict(pgp, reading="candidates")
    files = []
    for name, data in (("u", unguided), ("p", pgp), ("c", candidates)):
        files.append(tmp_path / f"{name}.json")
        files[-1].write_text(json.dumps(data))
    table, episodes, paired = (tmp_path / n for n in ("t.csv", "e.csv", "p.csv"))
    fetch_eval_table.main([*map(str, files), "--csv", str(table), "--figure",
                           str(tmp_path / "f.png"), "--episodes-csv", str(episodes),
                           "--paired-csv", str(paired)])
    assert len(read_csv(table)) == 3
    older = [{k: v for k, v in r.items() if k != "rollout_mix"} for r in read_csv(table)]
    write_csv(table, older)  # as a CSV written before the column existed
    mixed = tmp_path / "m.json"
    mixed.write_text(json.dumps(dict(pgp, rollout_mix=0.5)))
    fetch_eval_table.main([str(mixed), "--csv", str(table), "--figure", str(tmp_path / "f.png")])
    assert sorted(r["rollout_mix"] for r in read_csv(table)) == ["", "", "", "0.5"]
    listed = read_csv(episodes)
    assert len(listed) == 3 * 8 and {r["run"] for r in listed} == {
        "unguided 12 sims", "pgp 12 sims pgp_unknown", "pgp 12 sims candidates pgp_unknown"}
    assert [r["failure"] for r in listed[:8]] == ["", "horizon", "", "horizon", "",
                                                 "horizon", "horizon", ""]
    first = next(r for r in read_csv(paired) if r["first"] == "unguided 12 sims"
                 and r["second"] == "pgp 12 sims pgp_unknown")
    # unguided fetched scenes 0, 2, 4; PGP all but 5 and 7: only PGP fetched 1, 3 and 6
    assert (first["scenes"], first["only_first"], first["only_second"]) == ("8", "0", "3")
    assert float(first["p"]) == pytest.approx(mcnemar_exact(0, 3)) == pytest.approx(0.25)


class PrefersPoint(nn.Module):
    """A stand-in Q~ that scores the candidate PLACE token by its distance to a point."""

    def __init__(self, point: tuple[float, float]) -> None:
        super().__init__()
        self.point = torch.tensor(point)

    def forward(self, batch: TokenBatch) -> torch.Tensor:
        assert bool(batch.mask.all()) and len(batch.images) == 2  # o0, o1 encoded once
        candidate = batch.values[:, -1]
        assert bool((candidate[:, 0] == 1.0).all())  # PLACE tokens
        return -(candidate[:, 1:3] - self.point).norm(dim=1)


def history() -> History:
    """o0, a PICK token, o1 (the batcher reads any array-like observations and actions)."""
    images = [np.zeros(OBSERVATION, dtype=np.float32), np.full(OBSERVATION, 0.5, np.float32)]
    pick = np.array([0.0, 0.5, 0.0, 0.68, 0.0, 0.0, 1.0, 0.0])
    return History([images[0]], []).extended([pick], [images[1]])


def test_value_map_follows_the_network() -> None:
    single_threaded()
    xs, ys, inside = place_grid(CONFIG)
    assert inside.shape == (len(ys), len(xs)) and 0 < inside.sum() < inside.size
    for point in ((0.45, 0.2), (0.15, -0.2)):
        grid = place_value_grid(PrefersPoint(point), history(), xs, ys, 0.08, CONFIG)
        row, col = np.unravel_index(np.argmax(grid), grid.shape)
        assert (xs[col], ys[row]) == pytest.approx(point, abs=0.006)


def test_shipped_network_gives_finite_varying_place_values(tmp_path: Path) -> None:
    single_threaded()
    value, _ = load_fetch_networks(Path("models/fetch/pgp_known"))
    xs, ys = np.linspace(0.1, 0.7, 7), np.linspace(-0.25, 0.25, 5)
    grid = place_value_grid(value, history(), xs, ys, 0.08, CONFIG)
    assert grid.shape == (5, 7) and np.isfinite(grid).all() and np.ptp(grid) > 1e-6
    batch = candidates_batch(history(), np.zeros((3, 8), dtype=np.float32))
    assert batch.mask.shape == (3, 4) and batch.image_index[:, 0::2].tolist() == [[0, 1]] * 3
    objects = (ObjectPose("target_box", True, np.array([0.6, -0.09, 0.64]), 0.0,
                          np.array([0.033, 0.033, 0.08])),
               ObjectPose("box", False, np.array([0.53, -0.06, 0.64]), 0.3,
                          np.array([0.045, 0.045, 0.08])),
               ObjectPose("box", False, np.array([0.47, 0.2, 0.64]), 0.0,
                          np.array([0.045, 0.045, 0.08])))
    assert occluder(FetchState(objects, -1, np.zeros(6))) == 1
    state = FetchState(objects, 1, np.zeros(6))
    figure = plot_place_value_maps({"pgp": value}, history(), state, tmp_path / "map.png")
    assert figure.stat().st_size > 1000


def test_every_model_the_demo_graph_names_is_that_methods_fetching_networks() -> None:
    single_threaded()
    from pgp_launch.config import load_graph_config
    from pgp_planner.learning.checkpoint import load_checkpoint
    from pgp_planner.learning.fetch_data import history_batch

    graph = load_graph_config(Path("config/graph.yaml"))
    planner = next(n for n in graph.nodes if n.name == "pgp_planner")
    folders = {m: planner.parameters[f"model_{m}"] for m in ("pgp", "sf_pgp", "igp")}
    assert folders == {m: f"models/fetch/{m}_unknown" for m in folders}
    for method, folder in folders.items():
        value, policy = load_fetch_networks(Path(folder))
        for name in ("value.pt", "policy.pt"):
            _, meta = load_checkpoint(Path(folder) / name)
            assert meta["method"] == method and meta["data"]["trees"] == 256
        with torch.no_grad():
            scores = value(history_batch([history(), History([history().observations[0]])]))
        assert torch.isfinite(scores).all() and scores[0] != scores[1]
        assert policy.config.encoder == value.config.encoder


def test_moving_the_occluder_aside_brings_the_hidden_target_into_view() -> None:
    """target_points_after_place (the line-of-sight probe's test): in unknown_classes
    scene 1 the box in front hides the tool completely where it stands; moved 14 cm to
    the side it no longer does."""
    from pgp_fetch import FetchDomain
    from pgp_planner.fetch_episode import Environment
    from pgp_planner.learning.fetch_value_map import occluder, target_points_after_place

    config = FetchConfig()
    env = Environment("unknown_classes", 1, config)
    state = env.state
    env.close()
    domain = FetchDomain(config, "unknown_classes")
    try:
        index = occluder(state)
        assert not state.objects[index].is_target
        assert target_points_after_place(domain, state, index,
                                         state.objects[index].position) == 0
        aside = state.objects[index].position + np.array([0.0, 0.14, 0.0])
        assert target_points_after_place(domain, state, index, aside) >= 5
    finally:
        domain.close()


def test_a_scene_without_an_initial_belief_is_a_failed_row_not_a_lost_batch() -> None:
    """An unknown_classes scene where no hidden-target pose passes the belief's tests
    (here: no draws allowed) ends its episode as a failure with the reason, and gives a
    tree collection no trees instead of raising."""
    from pgp_planner.learning.fetch_eval import FetchEvalJob, run_fetch_eval_episode
    from pgp_planner.tree_data.fetch import fetch_episode_trees

    config = FetchConfig(belief_tries=0, horizon=2)
    options = config.search_options(num_simulations=2)
    row = run_fetch_eval_episode(FetchEvalJob(7, options, "unknown_classes", 2, config))
    assert row["success"] is False and row["steps"] is None
    assert "no hidden target pose" in row["no_belief"]
    with pytest.warns(UserWarning, match="episode 7 gives no trees"):
        assert fetch_episode_trees(7, options, 2, config, "unknown_classes") == []


def test_failure_kinds_count_each_episode_once_per_kind_of_cause() -> None:
    rows = [{"success": True, "failure": ""},
            {"success": False, "failure": "toppled: box; toppled: box (target)"},
            {"success": False, "failure": "fallen: box; non-target on goal: box"},
            {"success": False, "failure": "horizon"},
            {"success": False, "no_feasible_action": True},
            {"success": False, "no_belief": "no particle passed"}]
    assert failure_kinds(rows) == {"toppled": 1, "fallen": 1, "non-target on goal": 1,
                                   "horizon": 1, "no feasible action": 1, "no belief": 1}
