"""The demo evaluation's bookkeeping without a graph: seeds, CSV rows, resume, summary."""

from __future__ import annotations

import csv
import importlib.util
import json
from pathlib import Path

import pytest

from pgp_launch.demo import DemoSettings, EpisodeRecord, replan_reasons
from pgp_launch.demo_eval import (
    COLUMNS,
    append_row,
    crash_row,
    done_keys,
    episode_key,
    episode_row,
    parse_scenarios,
    parse_seeds,
    read_rows,
    summarize,
    summary_paths,
    write_summary,
)
from pgp_planner.stats import wilson_interval

REPO = Path(__file__).resolve().parents[2]


def record(seed: int, *, in_goal: bool = True, fallen: bool = False, claimed: bool = True,
           wall: float = 100.0, planning: tuple[float, ...] = (1.0, 2.0),
           scenario: str = "unknown_classes", record_bag: bool = True,
           replans: tuple[str, ...] = ()) -> EpisodeRecord:
    return EpisodeRecord(
        settings=DemoSettings(scenario=scenario, seed=seed, record=record_bag),
        target_in_goal=in_goal, object_fallen=fallen, claimed_success=claimed,
        steps=len(planning), wall_s=wall, error_code=0 if claimed else 302,
        error_msg="done" if claimed else "horizon reached",
        log_dir=Path(f"/logs/run{seed}"), planning_times_s=list(planning),
        replans=list(replans),
        bag_path=Path(f"/bags/run{seed}") if record_bag else None,
        bag_bytes=6_000_000 if record_bag else None,
    )


# ----- seeds and scenarios -----
def test_seed_ranges_and_lists() -> None:
    assert parse_seeds("0-19") == list(range(20))
    assert parse_seeds("3") == [3]
    assert parse_seeds("0,2,5-7") == [0, 2, 5, 6, 7]
    assert parse_seeds(" 100-102 , 1 ") == [100, 101, 102, 1]
    assert parse_seeds("1-3,2-4") == [1, 2, 3, 4]  # no repeats, first-seen order


@pytest.mark.parametrize("bad", ["", "a", "5-2", "-3", "1-", "1-2-3", ","])
def test_bad_seeds_are_refused(bad: str) -> None:
    with pytest.raises(ValueError):
        parse_seeds(bad)


def test_scenarios_repeatable_or_comma_list() -> None:
    known = ("known_classes", "unknown_classes")
    assert parse_scenarios(["unknown_classes"], known) == ["unknown_classes"]
    assert parse_scenarios(["known_classes,unknown_classes", "known_classes"], known) == [
        "known_classes", "unknown_classes"]
    with pytest.raises(ValueError, match="unknown scenario"):
        parse_scenarios(["kitchen"], known)


# ----- the defaults are make run's -----
def test_the_episode_defaults_are_the_demos() -> None:
    s = DemoSettings()
    assert (s.scenario, s.seed, s.method, s.simulations, s.max_steps, s.record) == (
        "unknown_classes", 0, "pgp", 60, 8, True)
    assert s.graph == REPO / "config" / "graph.yaml"


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module


def test_the_cli_defaults_match_the_demo(monkeypatch: pytest.MonkeyPatch) -> None:
    evaluate = _load_script("evaluate_demo")
    args = evaluate.parse_args([])
    demo_defaults = DemoSettings()
    assert args.scenarios == [demo_defaults.scenario] and args.seed_list == list(range(20))
    assert (args.method, args.simulations, args.no_record, args.graph) == (
        demo_defaults.method, demo_defaults.simulations, False, demo_defaults.graph)
    args = evaluate.parse_args(["--scenario", "known_classes", "--scenario",
                                "unknown_classes", "--seeds", "100-101", "--no-record"])
    assert args.scenarios == ["known_classes", "unknown_classes"]
    assert args.seed_list == [100, 101] and args.no_record
    monkeypatch.setattr("sys.argv", ["run_demo.py"])
    demo = _load_script("run_demo").parse_args()
    assert (demo.scenario, demo.seed, demo.method, demo.simulations, demo.max_steps,
            demo.no_record, demo.graph) == ("unknown_classes", 0, args.method,
                                            args.simulations, 8, False, args.graph)


# ----- rows and the CSV -----
def test_a_row_holds_truth_claim_and_costs() -> None:
    row = episode_row(record(4, planning=(1.0, 3.0), wall=120.0,
                             replans=("planning failed (x); planning again", "y planning again")))
    assert set(row) == set(COLUMNS)
    assert row["seed"] == "4" and row["record"] == "true" and row["success"] == "true"
    assert row["claimed_success"] == "true" and row["false_claim"] == "false"
    assert row["planning_time_mean_s"] == "2.000" and row["planning_time_max_s"] == "3.000"
    assert row["planning_times_s"] == "1.000;3.000"
    assert row["replans"] == "2" and " | " in row["replan_reasons"]
    assert row["bag_bytes"] == "6000000" and row["bag_bytes_per_min"] == "3000000"
    assert row["log_dir"] == "/logs/run4"


def test_false_claim_is_a_claim_the_ground_truth_denies() -> None:
    assert record(0, in_goal=False, claimed=True).false_claim
    assert record(0, in_goal=True, fallen=True, claimed=True).false_claim
    assert not record(0, in_goal=True, fallen=True, claimed=True).success
    assert not record(0, in_goal=False, claimed=False).false_claim
    assert not record(0, in_goal=True, claimed=True).false_claim
    # fetched without the executor knowing it: a success, no false claim
    quiet = record(0, in_goal=True, claimed=False)
    assert quiet.success and not quiet.false_claim


def test_no_bag_leaves_the_bag_columns_empty() -> None:
    row = episode_row(record(1, record_bag=False, planning=()))
    assert row["record"] == "false" and row["bag_bytes"] == row["bag_path"] == ""
    assert row["bag_bytes_per_min"] == "" and row["planning_time_mean_s"] == ""


def test_csv_round_trip_and_resume_keys(tmp_path: Path) -> None:
    path = tmp_path / "eval" / "demo_eval.csv"
    assert done_keys(path) == set() and read_rows(path) == []
    append_row(path, episode_row(record(0, replans=("a, \"quoted\" reason; planning again",))))
    append_row(path, episode_row(record(1, record_bag=False)))
    with path.open(newline="") as f:
        assert next(csv.reader(f)) == list(COLUMNS)  # one header, first
    rows = read_rows(path)
    assert [r["seed"] for r in rows] == ["0", "1"]
    assert rows[0]["replan_reasons"] == "a, \"quoted\" reason; planning again"
    keys = done_keys(path)
    assert keys == {episode_key("unknown_classes", 0, "pgp", 60, True),
                    episode_key("unknown_classes", 1, "pgp", 60, False)}
    # the resume key tells apart what the batch varies
    assert episode_key("unknown_classes", 1, "pgp", 60, True) not in keys
    assert episode_key("unknown_classes", 0, "pgp", 30, True) not in keys
    assert episode_key("known_classes", 0, "pgp", 60, True) not in keys


def test_a_rerun_skips_the_episodes_in_the_csv(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    """The CLI runs only the missing episodes, prints the summary of the requested ones
    and writes that of every row in the CSV beside it."""
    evaluate = _load_script("evaluate_demo")
    path = tmp_path / "demo_eval.csv"
    append_row(path, episode_row(record(0)))
    append_row(path, episode_row(record(7)))  # not requested below: only in the file
    ran: list[int] = []

    def fake_episode(settings: DemoSettings, echo=None, announce=None) -> EpisodeRecord:
        ran.append(settings.seed)
        if settings.seed == 2:
            raise AssertionError("timed out waiting for the episode to end")
        return record(settings.seed, in_goal=False, claimed=True)

    monkeypatch.setattr(evaluate, "run_demo_episode", fake_episode)
    assert evaluate.main(["--seeds", "0-2", "--csv", str(path)]) == 0
    assert ran == [1, 2]
    rows = read_rows(path)
    assert [r["seed"] for r in rows] == ["0", "7", "1", "2"]
    crashed = rows[-1]
    assert crashed["success"] == "false" and crashed["target_in_goal"] == ""
    assert "did not run" in crashed["error_msg"] and "timed out" in crashed["error_msg"]
    printed = capsys.readouterr().out
    assert "fetched 1 of 3" in printed and "false claims 1" in printed
    text = summary_paths(path)[0].read_text()
    assert "fetched 2 of 4" in text and "false claims 1" in text
    ran.clear()
    assert evaluate.main(["--seeds", "0-2", "--csv", str(path)]) == 0
    assert ran == []  # everything already there


def test_a_crash_row_is_not_fetched_and_not_a_claim() -> None:
    row = crash_row(DemoSettings(seed=3), 12.34, RuntimeError("no executor"))
    assert set(row) == set(COLUMNS)
    assert (row["success"], row["claimed_success"], row["false_claim"]) == (
        "false", "false", "false")
    assert row["wall_s"] == "12.3" and "RuntimeError: no executor" in row["error_msg"]


# ----- the summary -----
def test_summary_maths_from_hand_made_records(tmp_path: Path) -> None:
    records = [
        record(0, wall=10.0, planning=(1.0, 2.0)),
        record(1, wall=20.0, planning=(3.0,)),
        record(2, in_goal=False, claimed=True, wall=30.0, planning=(4.0, 5.0)),  # false claim
        record(3, in_goal=False, claimed=False, wall=40.0, planning=()),
        record(4, fallen=True, claimed=True, wall=50.0, planning=(6.0,)),  # false claim
        record(0, scenario="known_classes", wall=5.0, planning=(0.5,)),
    ]
    (unknown, known) = summarize(episode_row(r) for r in records)
    assert (unknown.scenario, unknown.episodes, unknown.fetched) == ("unknown_classes", 5, 2)
    expected = wilson_interval(2, 5)
    assert (unknown.fetched_rate, unknown.wilson_low, unknown.wilson_high) == (
        expected.estimate, expected.low, expected.high)
    assert unknown.false_claims == 2
    assert unknown.wall_median_s == 30.0
    assert unknown.wall_p90_s == pytest.approx(46.0)  # linear between 40 and 50
    # pooled over every planning call: 1 2 3 4 5 6
    assert unknown.planning_median_s == pytest.approx(3.5)
    assert (known.episodes, known.fetched, known.false_claims) == (1, 1, 0)
    assert known.wilson_high == pytest.approx(1.0) and known.wilson_low < 1.0

    csv_path = tmp_path / "demo_eval.csv"
    text = write_summary(csv_path, [unknown, known])
    txt, js = summary_paths(csv_path)
    assert txt.read_text() == text and txt.name == "demo_eval.summary.txt"
    assert "fetched 2 of 5" in text and "false claims 2" in text
    data = json.loads(js.read_text())
    assert data[0]["fetched"] == 2 and data[1]["scenario"] == "known_classes"


def test_summary_groups_apart_what_differs() -> None:
    rows = [episode_row(record(0)), episode_row(record(0, record_bag=False))]
    assert [s.record for s in summarize(rows)] == [True, False]
    only_unplanned = summarize([episode_row(record(0, planning=()))])
    assert only_unplanned[0].planning_median_s is None
    assert "n/a" in only_unplanned[0].line()


# ----- replan reasons from the executor's log -----
def test_replan_reasons_come_from_the_executors_warnings(tmp_path: Path) -> None:
    log = tmp_path / "pgp_executor.log"
    log.write_text(
        "[launcher] start 1: python -m pgp_executor.node\n"
        "[INFO] [1712345678.123456789] [pgp_executor]: step 1: PICK value 3.0 ...\n"
        "[WARN] [1712345679.5] [pgp_executor]: planning failed (the planner was silent for "
        "15 s (restarted?); planning again); planning again (failure 1 of at most 3)\n"
        "[WARN] [1712345680.0] [pgp_executor]: PICK cup (Q 2.0) did not run (no path); "
        "planning again (failure 1 of at most 3)\n")
    reasons = replan_reasons(log)
    assert len(reasons) == 2
    assert reasons[0].startswith("planning failed (the planner was silent")
    assert reasons[1].startswith("PICK cup (Q 2.0) did not run")
    assert replan_reasons(tmp_path / "missing.log") == []


# ----- run_demo over the shared runner -----
@pytest.mark.parametrize(("in_goal", "code"), [(True, 0), (False, 1)])
def test_run_demo_prints_saves_the_figure_and_exits_on_the_ground_truth(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture,
        in_goal: bool, code: int) -> None:
    demo = _load_script("run_demo")
    seen: list[DemoSettings] = []

    def fake_episode(settings: DemoSettings, echo=None, announce=None) -> EpisodeRecord:
        seen.append(settings)
        return record(settings.seed, in_goal=in_goal, claimed=True)

    saved: list[tuple[str, Path]] = []
    monkeypatch.setattr(demo, "run_demo_episode", fake_episode)
    monkeypatch.setattr(demo, "save_summary",
                        lambda panels, title, path: saved.append((title, path)))
    monkeypatch.setattr("sys.argv", ["run_demo.py", "--seed", "3", "--output", str(tmp_path)])
    assert demo.main() == code
    assert seen == [DemoSettings(seed=3)]
    out = capsys.readouterr().out
    assert "executor: success after 2 steps" in out
    assert f"ground truth: target in goal {in_goal}, object fallen False" in out
    assert f"summary figure: {tmp_path / 'summary_unknown_classes_seed3.png'}" in out
    assert "bag of the run: /bags/run3" in out
    assert saved[0][0].endswith("fetched in 2 steps" if in_goal else "not fetched in 2 steps")
