"""One CSV row per fetching evaluation run (method, scenario), merged across runs.

`evaluate_fetch` writes a JSON summary per run; its episodes are reduced here to the
cells of the light-dark summary (`experiment.outcome_cells`), so both domains report the
same intervals and plot with the same helpers. Rows are keyed by (method, scenario,
simulations): a rerun replaces its row instead of adding a second one.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path

from pgp_planner.learning.experiment import outcome_cells, read_csv, write_csv

KEY = ("method", "scenario", "simulations")


def summary_row(result: dict[str, object]) -> dict[str, object]:
    """The CSV row of one evaluate_fetch JSON summary, from its per-episode outcomes
    (episodes without a planning time, where no action was feasible, count as failures
    and add no time)."""
    episodes = list(result["episodes_detail"])
    times = [float(e["planning_s_per_call"]) for e in episodes if "planning_s_per_call" in e]
    cells = outcome_cells([bool(e["success"]) for e in episodes],
                          [float(e["steps"] or 0) for e in episodes], times)
    return {"method": result["method"],
            "scenario": result.get("scenario", "known_classes"),
            "model": result.get("model") or "",
            "episodes": len(episodes),
            "successes": sum(bool(e["success"]) for e in episodes),
            **cells,
            "simulations": result["simulations"],
            "particles": result["particles"],
            "exploration": result["exploration"],
            "first_seed": result["first_seed"]}


def merge_rows(path: Path, rows: Iterable[dict[str, object]]) -> list[dict[str, object]]:
    """Write rows into the CSV at path, replacing rows with the same KEY; returns the
    merged rows (CSV cells are compared as text, so 12 and "12" are the same key)."""
    merged = {tuple(str(r[k]) for k in KEY): r
              for r in (read_csv(path) if Path(path).exists() else [])}
    for row in rows:
        merged[tuple(str(row[k]) for k in KEY)] = row
    result = list(merged.values())
    write_csv(Path(path), result)
    return result


def rows_from_json(paths: Iterable[Path]) -> list[dict[str, object]]:
    """summary_row of each evaluate_fetch JSON file."""
    return [summary_row(json.loads(Path(p).read_text())) for p in paths]
