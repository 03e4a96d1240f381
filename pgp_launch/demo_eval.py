"""The closed-loop evaluation's bookkeeping: seed lists, the CSV of episodes, the summary.

scripts/evaluate_demo.py runs pgp_launch.demo.run_demo_episode once per (scenario, seed)
and keeps one CSV row per episode (``episode_row``); a rerun with the same CSV skips the
episodes already there (``done_keys``). ``summarize`` turns rows into per-(scenario,
method, simulations, record) figures: fetched k of n with a Wilson 95 % interval
(pgp_planner.stats.wilson_interval), false claims, wall-time median and p90, median
planning time per call. Nothing here needs ROS; see docs/demo_evaluation.md.
"""

from __future__ import annotations

import csv
import json
import statistics
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pgp_launch.demo import DemoSettings, EpisodeRecord
from pgp_planner.stats import wilson_interval

COLUMNS = (
    "scenario", "seed", "method", "simulations", "max_steps", "record",
    "success", "target_in_goal", "object_fallen", "claimed_success", "false_claim",
    "steps", "wall_s", "planning_time_mean_s", "planning_time_max_s", "planning_times_s",
    "error_code", "error_msg", "replans", "replan_reasons",
    "bag_bytes", "bag_bytes_per_min", "bag_path", "log_dir",
)
# The columns that name an episode: a rerun skips rows whose key is already in the CSV.
KEY_COLUMNS = ("scenario", "seed", "method", "simulations", "record")
GROUP_COLUMNS = ("scenario", "method", "simulations", "record")
LIST_SEP = ";"
REASON_SEP = " | "

Key = tuple[str, int, str, int, bool]


def parse_seeds(text: str) -> list[int]:
    """Seeds from "0-19", "3", "0,2,5-7" (ranges inclusive), in order, without repeats."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        low, sep, high = part.partition("-")
        try:
            first = int(low)
            last = int(high) if sep else first
        except ValueError:
            raise ValueError(f"not a seed or seed range: {part!r}") from None
        if first < 0 or last < first:
            raise ValueError(f"bad seed range {part!r}: need 0 <= first <= last")
        seeds.extend(s for s in range(first, last + 1) if s not in seeds)
    if not seeds:
        raise ValueError(f"no seeds in {text!r}")
    return seeds


def parse_scenarios(values: Iterable[str], known: Sequence[str]) -> list[str]:
    """Scenarios from repeated and comma-separated values, each one of ``known``."""
    scenarios: list[str] = []
    for value in values:
        for name in (v.strip() for v in value.split(",")):
            if not name:
                continue
            if name not in known:
                raise ValueError(f"unknown scenario {name!r}; known: {', '.join(known)}")
            if name not in scenarios:
                scenarios.append(name)
    if not scenarios:
        raise ValueError("no scenario given")
    return scenarios


def _bool(text: str) -> bool:
    if text.strip().lower() in ("true", "1", "yes"):
        return True
    if text.strip().lower() in ("false", "0", "no", ""):
        return False
    raise ValueError(f"not a boolean: {text!r}")


def _fmt_bool(value: bool) -> str:
    return "true" if value else "false"


def episode_key(scenario: str, seed: int, method: str, simulations: int, record: bool) -> Key:
    return (scenario, int(seed), method, int(simulations), bool(record))


def row_key(row: Mapping[str, str]) -> Key:
    return episode_key(row["scenario"], int(row["seed"]), row["method"],
                       int(row["simulations"]), _bool(row["record"]))


def episode_row(record: EpisodeRecord) -> dict[str, str]:
    """The CSV row of one episode (every value a string, booleans "true"/"false")."""
    s = record.settings
    times = record.planning_times_s
    per_min = (record.bag_bytes / (record.wall_s / 60.0)
               if record.bag_bytes is not None and record.wall_s > 0 else None)
    return {
        "scenario": s.scenario, "seed": str(s.seed), "method": s.method,
        "simulations": str(s.simulations), "max_steps": str(s.max_steps),
        "record": _fmt_bool(s.record),
        "success": _fmt_bool(record.success),
        "target_in_goal": _fmt_bool(record.target_in_goal),
        "object_fallen": _fmt_bool(record.object_fallen),
        "claimed_success": _fmt_bool(record.claimed_success),
        "false_claim": _fmt_bool(record.false_claim),
        "steps": str(record.steps),
        "wall_s": f"{record.wall_s:.1f}",
        "planning_time_mean_s": f"{statistics.fmean(times):.3f}" if times else "",
        "planning_time_max_s": f"{max(times):.3f}" if times else "",
        "planning_times_s": LIST_SEP.join(f"{t:.3f}" for t in times),
        "error_code": str(record.error_code),
        "error_msg": record.error_msg,
        "replans": str(len(record.replans)),
        "replan_reasons": REASON_SEP.join(record.replans),
        "bag_bytes": "" if record.bag_bytes is None else str(record.bag_bytes),
        "bag_bytes_per_min": "" if per_min is None else f"{per_min:.0f}",
        "bag_path": "" if record.bag_path is None else str(record.bag_path),
        "log_dir": str(record.log_dir),
    }


def read_rows(path: Path) -> list[dict[str, str]]:
    """The rows of an evaluation CSV; none when it does not exist yet."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def done_keys(path: Path) -> set[Key]:
    """The episodes already in the CSV, which a rerun skips."""
    return {row_key(row) for row in read_rows(path)}


def append_row(path: Path, row: Mapping[str, str]) -> None:
    """Append one row (the header first when the file is new), flushed at once so that a
    killed batch keeps every finished episode."""
    path.parent.mkdir(parents=True, exist_ok=True)
    new = not path.is_file() or path.stat().st_size == 0
    with path.open("a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        if new:
            writer.writeheader()
        writer.writerow({c: row.get(c, "") for c in COLUMNS})


@dataclass(frozen=True)
class GroupSummary:
    """One (scenario, method, simulations, record) group of episodes."""

    scenario: str
    method: str
    simulations: int
    record: bool
    episodes: int
    fetched: int
    fetched_rate: float
    wilson_low: float
    wilson_high: float
    false_claims: int
    wall_median_s: float
    wall_p90_s: float
    planning_median_s: float | None  # over every planning call of the group's episodes

    def line(self) -> str:
        planning = ("n/a" if self.planning_median_s is None
                    else f"{self.planning_median_s:.2f} s")
        return (f"{self.scenario} ({self.method}, {self.simulations} simulations, record "
                f"{_fmt_bool(self.record)}): fetched {self.fetched} of {self.episodes} "
                f"({self.fetched_rate:.0%}, Wilson 95% [{self.wilson_low:.2f}, "
                f"{self.wilson_high:.2f}]); false claims {self.false_claims}; wall time "
                f"median {self.wall_median_s:.0f} s, p90 {self.wall_p90_s:.0f} s; planning "
                f"median {planning} per call")


def summarize(rows: Iterable[Mapping[str, str]]) -> list[GroupSummary]:
    """Per-group figures of the rows, groups in first-seen order."""
    groups: dict[tuple[str, str, int, bool], list[Mapping[str, str]]] = {}
    for row in rows:
        key = (row["scenario"], row["method"], int(row["simulations"]), _bool(row["record"]))
        groups.setdefault(key, []).append(row)
    summaries = []
    for (scenario, method, simulations, record), members in groups.items():
        n = len(members)
        fetched = sum(_bool(r["success"]) for r in members)
        interval = wilson_interval(fetched, n)
        walls = [float(r["wall_s"]) for r in members]
        planning = [float(t) for r in members for t in r["planning_times_s"].split(LIST_SEP)
                    if t.strip()]
        summaries.append(GroupSummary(
            scenario=scenario, method=method, simulations=simulations, record=record,
            episodes=n, fetched=fetched, fetched_rate=interval.estimate,
            wilson_low=interval.low, wilson_high=interval.high,
            false_claims=sum(_bool(r["false_claim"]) for r in members),
            wall_median_s=float(np.median(walls)),
            wall_p90_s=float(np.percentile(walls, 90)),
            planning_median_s=float(np.median(planning)) if planning else None,
        ))
    return summaries


def summary_paths(csv_path: Path) -> tuple[Path, Path]:
    """Where the summary goes beside the CSV: ``<stem>.summary.txt`` and ``.json``."""
    return (csv_path.with_name(csv_path.stem + ".summary.txt"),
            csv_path.with_name(csv_path.stem + ".summary.json"))


def write_summary(csv_path: Path, summaries: Sequence[GroupSummary]) -> str:
    """Write the summary beside the CSV (text and JSON) and return the text."""
    text = "\n".join(s.line() for s in summaries) + "\n"
    txt, js = summary_paths(csv_path)
    txt.parent.mkdir(parents=True, exist_ok=True)
    txt.write_text(text)
    data: list[dict[str, Any]] = [asdict(s) for s in summaries]
    js.write_text(json.dumps(data, indent=2) + "\n")
    return text


def crash_row(settings: DemoSettings, wall_s: float, error: BaseException) -> dict[str, str]:
    """The row of an episode that raised before it had a result: not fetched, no claim,
    the ground-truth columns empty and the error in error_msg."""
    row = {c: "" for c in COLUMNS}
    row.update({
        "scenario": settings.scenario, "seed": str(settings.seed), "method": settings.method,
        "simulations": str(settings.simulations), "max_steps": str(settings.max_steps),
        "record": _fmt_bool(settings.record), "success": "false",
        "claimed_success": "false", "false_claim": "false", "steps": "0",
        "wall_s": f"{wall_s:.1f}", "replans": "0",
        "error_msg": f"episode did not run: {type(error).__name__}: {error}",
    })
    return row
