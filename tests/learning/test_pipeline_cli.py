"""The whole pipeline on real (tiny) search trees: collect, train CLI, guided evaluation
CLI with CSV and figures, value map, and the summary statistics."""

from __future__ import annotations

import csv
from dataclasses import asdict, replace
from pathlib import Path

import pytest
import torch

from pgp_planner.cli import evaluate_guided, plot_value_map, train
from pgp_planner.evaluation_backends import run_jobs
from pgp_planner.learning.checkpoint import load_checkpoint, save_checkpoint
from pgp_planner.learning.episodes import UNGUIDED
from pgp_planner.learning.experiment import (
    EpisodeLog,
    Job,
    run_task,
    summarise_rows,
    tasks_for,
    with_search,
    write_csv,
)
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.stats import wilson_interval
from pgp_planner.tree_data.collect import collect_trees
from tests.learning.helpers import single_threaded

single_threaded()
TINY_FLAGS = ["--width", "16", "--layers", "1", "--feedforward", "32", "--value-steps", "4",
              "--policy-steps", "4", "--eval-every", "2", "--eval-size", "64",
              "--value-batch", "16", "--policy-batch", "8", "--quiet"]


@pytest.fixture(scope="module")
def trees(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("trees")
    collect_trees(out, 12, POMCPOWOptions(num_simulations=60), seed=1, progress=False)
    return out


def test_train_evaluate_and_plot_end_to_end(trees: Path, tmp_path: Path) -> None:
    models = tmp_path / "models"
    for method in ("pgp", "igp"):
        train.main(["--data", str(trees), "--trees", "12", "--method", method, "--seed", "0",
                    "--out", str(models / f"{method}_12_s0"), "--log-dir",
                    str(tmp_path / "tb" / method), *TINY_FLAGS])
    value, meta = load_checkpoint(models / "pgp_12_s0" / "value.pt")
    assert value.config.encoder.width == 16
    assert meta["data"]["trees"] == 12 and meta["data"]["directory"] == str(trees)
    assert meta["training"]["config"]["batch_size"] == 16 and meta["seed"] == 0
    assert any((tmp_path / "tb" / "pgp" / "value").iterdir())  # TensorBoard events
    # the preference value searches in reward units (its raw scores train the policy)
    link = meta["training"]["success_link"]
    assert value.config.success_link == (link["a"], link["b"])
    assert value.config.output_offset == link["failure_mean"]
    igp_value, igp_meta = load_checkpoint(models / "igp_12_s0" / "value.pt")
    assert "success_link" not in igp_meta["training"] and igp_value.config.output_scale == 100
    assert igp_value.config.success_link is None
    out = tmp_path / "eval"
    evaluate_guided.main(["--methods", "unguided", "pgp", "igp", "--trees", "12", "--seeds",
                          "0", "--models", str(models), "--episodes", "1", "--simulations",
                          "8", "--workers", "1", "--out", str(out)])
    with (out / "episodes.csv").open() as file:
        rows = list(csv.DictReader(file))
    assert len(rows) == 3 and {r["method"] for r in rows} == {"unguided", "pgp", "igp"}
    assert all(float(r["planning_time_s"]) > 0 and int(r["steps"]) >= 1 for r in rows)
    with (out / "summary.csv").open() as file:
        assert len(list(csv.DictReader(file))) == 3
    assert (out / "data_size.png").stat().st_size > 1000
    # resumable: a rerun keeps the rows there and runs only the episodes they lack;
    # another budget into the same --out is summarised apart
    evaluate_guided.main(["--methods", "unguided", "pgp", "--trees", "12", "--seeds", "0",
                          "--models", str(models), "--episodes", "2", "--simulations", "8",
                          "--workers", "1", "--out", str(out)])
    evaluate_guided.main(["--methods", "unguided", "--episodes", "1", "--simulations", "16",
                          "--workers", "1", "--out", str(out)])
    with (out / "episodes.csv").open() as file:
        again = list(csv.DictReader(file))
    assert again[:3] == rows and len(again) == 6
    assert sorted((r["method"], r["episode_seed"], r["simulations"]) for r in again[3:]) == [
        ("pgp", "1", "8"), ("unguided", "0", "16"), ("unguided", "1", "8")]
    with (out / "summary.csv").open() as file:
        budgets = {(r["method"], r["simulations"]): int(r["episodes"])
                   for r in csv.DictReader(file)}
    assert budgets == {("unguided", "8"): 2, ("unguided", "16"): 1, ("pgp", "8"): 2,
                       ("igp", "8"): 1}
    figure = tmp_path / "map.png"
    plot_value_map.main(["--models", str(models), "--methods", "pgp", "igp", "--trees", "12",
                         "--out", str(figure)])
    assert figure.stat().st_size > 1000
    panels = tmp_path / "panels.png"
    plot_value_map.main(["--panel", f"one={models / 'pgp_12_s0'}", "--panel",
                         f"two={models / 'igp_12_s0'}", "--then", "2", "0", "3", "4",
                         "--out", str(panels)])
    assert panels.stat().st_size > figure.stat().st_size / 2
    with pytest.raises(SystemExit):
        plot_value_map.main(["--panel", str(models / "pgp_12_s0"), "--out", str(panels)])


def test_summary_pools_training_seeds_with_wilson_intervals() -> None:
    rows = [{"method": "pgp", "trees": 10, "train_seed": s, "success": int(i < 3),
             "steps": 10 + i, "planning_time_s": 0.01} for s in (0, 1) for i in range(5)]
    (summary,) = summarise_rows(rows)
    expected = wilson_interval(6, 10)
    assert summary["episodes"] == 10 and summary["train_seeds"] == 2
    assert summary["success"] == expected.estimate and summary["success_low"] == expected.low
    assert summary["steps"] == pytest.approx(11.0)  # successes only: 10, 11, 12 twice


def test_backends_keep_item_order() -> None:
    assert list(run_jobs(abs, [-3, 2, -1], "local", workers=1)) == [3, 2, 1]
    with pytest.raises(ValueError):
        run_jobs(abs, [1], "nowhere")


def test_reused_uncalibrated_value_gets_the_success_link(trees: Path, tmp_path: Path) -> None:
    """A preference value saved before the success link (raw search output, a stale
    least-squares entry) is calibrated in place when --reuse-value trains its policy."""
    out = tmp_path / "pgp_12_s0"
    flags = ["--data", str(trees), "--trees", "12", "--method", "pgp", "--seed", "0",
             "--out", str(out), "--log-dir", str(tmp_path / "tb"), *TINY_FLAGS]
    train.main(flags)
    value, meta = load_checkpoint(out / "value.pt")
    fitted = meta["training"]["success_link"]
    old = {k: v for k, v in meta["training"].items() if k != "success_link"}
    value.config = replace(value.config, success_link=None, output_scale=1.0,
                           output_offset=0.0)
    save_checkpoint(out / "value.pt", value, method="pgp", seed=0, data=meta["data"],
                    training={**old, "reward_map": {"scale": 0.7, "offset": -9.0}})
    train.main([*flags, "--reuse-value"])
    again, again_meta = load_checkpoint(out / "value.pt")
    assert again_meta["training"]["success_link"] == fitted
    assert "reward_map" not in again_meta["training"]
    assert again.config.success_link == (fitted["a"], fitted["b"])
    assert torch.equal(again.state_dict()["head.weight"], value.state_dict()["head.weight"])


def test_an_older_episode_log_gains_new_job_fields_and_resumes(tmp_path: Path) -> None:
    """A log written before Job had a field keeps its rows (the field empty), still skips
    their episodes, and takes rows of the current columns; unrelated columns are refused."""
    old = Job("pgp", 10, 0, "models/pgp_10_s0")
    row = run_row(old, 7)
    path = tmp_path / "episodes.csv"
    write_csv(path, [{k: v for k, v in row.items() if k != "prior_fraction"}])
    log = EpisodeLog(path)
    tasks = tasks_for([old], 2, 7, 100, 8)
    assert log.pending(tasks) == tasks[1:]
    log.append(run_row(old, 8))
    again = EpisodeLog(path)
    assert [r["prior_fraction"] for r in again.rows] == ["", ""]
    assert again.pending(tasks) == []
    with pytest.raises(ValueError, match="columns differ"):
        again.append({"method": "pgp"})


def run_row(job: Job, seed: int) -> dict[str, object]:
    """The CSV row run_task would write for job's episode seed (outcome made up)."""
    return {**asdict(job), "episode_seed": seed, "simulations": 100, "wave_size": 8,
            "success": 1, "steps": 12, "planning_time_s": 0.04, "planning_calls": 12}


def test_search_variants_are_named_resumed_and_run(tmp_path: Path) -> None:
    """with_search names a guided job's rollout mix and widening in its variant and leaves
    unguided jobs alone; its rows resume from the CSV text; an episode under both runs
    with the shipped networks and records what it ran under."""
    shipped = Job("pgp", 100, 0, "models/light_dark/pgp_100_s0")
    job = with_search(shipped, 0.5, (1.0, 0.5, 0.5, 0.25))
    assert job.variant == "mix0.5_widen1-0.5-0.5-0.25"
    assert (job.rollout_mix, job.widening) == (0.5, (1.0, 0.5, 0.5, 0.25))
    assert with_search(shipped) == shipped
    unguided = Job(UNGUIDED, 0, 0, None)
    assert with_search(unguided, 0.5, (1.0, 0.5, 0.5, 0.25)) == unguided
    log = EpisodeLog(tmp_path / "episodes.csv")
    tasks = tasks_for([job, shipped], 1, 10_300, 20, 8)
    row = run_task(tasks[0])
    assert row["variant"] == job.variant and row["rollout_mix"] == 0.5
    assert row["success"] in (0, 1) and 1 <= row["steps"] <= row["planning_calls"]
    log.append(row)
    assert EpisodeLog(log.path).pending(tasks) == tasks[1:]
    with pytest.raises(SystemExit):
        evaluate_guided.main(["--rollout-mix", "1.5", "--out", str(tmp_path)])
