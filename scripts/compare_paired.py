"""Pool guided-episode CSVs by method and compare methods on the same episode seeds.

Reads episodes.csv files of pgp_planner.cli.evaluate_guided (or ablate_light_dark.py),
labels each row "<label>:<method>" from a LABEL=CSV argument, and prints per label and
method: pooled success [Wilson 95%], steps of successful episodes, per training seed the
solved count, and exact McNemar tests (paired by training seed and episode seed, or by
episode seed alone when the other side has one training seed, e.g. unguided) with the
mean step difference [95% t] over the pairs both sides solve, the fair comparison of
episode length (the pooled means cover different rooms).

    .venv/bin/python scripts/compare_paired.py new=runs/ld/x/episodes.csv \
        old=runs/ld/test_100/episodes.csv old=runs/ld/test_100_s12/episodes.csv \
        --compare new:pgp=old:igp new:pgp=old:unguided
    .venv/bin/python scripts/compare_paired.py --split r5=runs/ld/r5/test/episodes.csv \
        --compare r5:pgp@100x100=r5:igp@100x100 r5:pgp@100x100=r5:unguided@0x1000
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict

from pgp_planner.stats import mcnemar_exact, mean_interval, wilson_interval


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("csvs", nargs="+", metavar="LABEL=CSV")
    parser.add_argument("--compare", nargs="*", default=[], metavar="A=B")
    parser.add_argument("--split", action="store_true",
                        help="name by data size and budget too: <label>:<method>@<trees>x<sims>")
    args = parser.parse_args()
    outcome: dict[str, dict[tuple[int, int], tuple[int, int]]] = defaultdict(dict)
    for item in args.csvs:
        label, path = item.split("=", 1)
        with open(path, newline="") as f:
            for r in csv.DictReader(f):
                name = f"{label}:{r['method']}" + (f"/{r['variant']}" if r["variant"] else "")
                if args.split:
                    name += f"@{r['trees']}x{r['simulations']}"
                key = (int(r["train_seed"]), int(r["episode_seed"]))
                outcome[name][key] = (int(r["success"]), int(r["steps"]))
    for name, rows in outcome.items():
        wins = sum(s for s, _ in rows.values())
        steps = [n for s, n in rows.values() if s]
        per_seed: dict[int, list[int]] = defaultdict(list)
        for (seed, _), (s, _) in rows.items():
            per_seed[seed].append(s)
        seeds = ", ".join(f"s{k} {sum(v)}/{len(v)}" for k, v in sorted(per_seed.items()))
        step_text = str(mean_interval(steps)) if steps else "-"
        print(f"{name}: {wilson_interval(wins, len(rows))} ({wins}/{len(rows)}), steps of "
              f"successful {step_text}; {seeds}")
    for item in args.compare:
        a, b = item.split("=", 1)
        mine, other = outcome[a], outcome[b]
        other_seeds = {k[0] for k in other}
        only_a = only_b = n = 0
        step_differences: list[int] = []
        for (seed, episode), (s, steps) in mine.items():
            key = (seed, episode) if len(other_seeds) > 1 else (next(iter(other_seeds)), episode)
            if key not in other:
                continue
            n += 1
            t, other_steps = other[key]
            only_a += s and not t
            only_b += t and not s
            if s and t:
                step_differences.append(steps - other_steps)
        both = (f"; steps where both succeed ({len(step_differences)}): {a} minus {b} "
                f"{mean_interval(step_differences)}" if len(step_differences) > 1 else "")
        print(f"{a} vs {b} ({n} paired episodes): +{only_a} / -{only_b}, exact McNemar "
              f"p = {mcnemar_exact(only_a, only_b):.2g}{both}")


if __name__ == "__main__":
    main()
