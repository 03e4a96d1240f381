"""scripts/compare_paired.py pairs episodes by training seed and room, as the docs' tests read."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FIELDS = ["method", "trees", "simulations", "variant", "train_seed", "episode_seed",
          "success", "steps"]


def write_episodes(path: Path, method: str, outcomes: list[tuple[int, int, int, int]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS)
        writer.writeheader()
        for train_seed, room, success, steps in outcomes:
            writer.writerow({"method": method, "trees": 300, "simulations": 100, "variant": "",
                             "train_seed": train_seed, "episode_seed": room,
                             "success": success, "steps": steps})


def test_mcnemar_counts_and_steps_over_rooms_both_solve(tmp_path: Path) -> None:
    write_episodes(tmp_path / "a.csv", "pgp",
                   [(0, 1, 1, 10), (0, 2, 1, 12), (0, 3, 1, 9), (1, 1, 0, 30), (1, 2, 1, 14)])
    write_episodes(tmp_path / "b.csv", "igp",
                   [(0, 1, 1, 12), (0, 2, 0, 30), (0, 3, 1, 13), (1, 1, 1, 11), (1, 2, 1, 16)])
    out = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "compare_paired.py"),
         f"x={tmp_path / 'a.csv'}", f"x={tmp_path / 'b.csv'}", "--compare", "x:pgp=x:igp"],
        check=True, capture_output=True, text=True).stdout
    assert "x:pgp: " in out and "(4/5)" in out and "s0 3/3, s1 1/2" in out
    line = next(t for t in out.splitlines() if t.startswith("x:pgp vs x:igp"))
    assert "(5 paired episodes): +1 / -1" in line
    # rooms both solve: (0, 1) 10 - 12, (0, 3) 9 - 13, (1, 2) 14 - 16 -> mean -2.667
    assert "steps where both succeed (3): x:pgp minus x:igp -2.667" in line
