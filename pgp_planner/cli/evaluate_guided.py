"""Evaluate unguided, IGP, SF-PGP and PGP over data sizes, training seeds and episodes;
write episodes.csv, summary.csv and a Figure-2-style plot. Resumable: episodes.csv grows
one row per finished episode, and a rerun into the same --out runs only the episodes that
have no row there (runs at other budgets or data sizes may share one --out).

    python -m pgp_planner.cli.evaluate_guided --methods unguided igp sf_pgp pgp \
        --trees 10 50 --seeds 0 --models runs/models --episodes 50 --workers 2 \
        --out runs/eval_guided
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from tqdm import tqdm

from pgp_planner.evaluation_backends import BACKENDS, run_jobs
from pgp_planner.learning.episodes import UNGUIDED
from pgp_planner.learning.experiment import (
    EpisodeLog,
    grid_jobs,
    read_csv,
    run_task,
    summarise_rows,
    tasks_for,
    with_search,
    write_csv,
)
from pgp_planner.learning.figures import plot_data_size
from pgp_planner.learning.hparams import METHODS


def main(argv: list[str] | None = None) -> None:
    """Parse, run every episode of the grid, write the tables and the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", nargs="+", choices=(UNGUIDED, *METHODS),
                        default=[UNGUIDED, *METHODS])
    parser.add_argument("--trees", type=int, nargs="+", default=[10, 50])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds")
    parser.add_argument("--models", type=Path, default=Path("runs/models"),
                        help="holds <method>_<trees>_s<seed>/{value,policy}.pt")
    parser.add_argument("--episodes", type=int, default=50, help="per job (0: only --merge)")
    parser.add_argument("--first-seed", type=int, default=0, help="first episode seed")
    parser.add_argument("--simulations", type=int, default=100)
    parser.add_argument("--wave-size", type=int, default=8,
                        help="simulations whose leaves share one network call")
    parser.add_argument("--rollout-mix", type=float, default=0.0,
                        help="guided leaf value (1 - mix) V~ + mix * rollout return")
    parser.add_argument("--widening", type=float, nargs=4, metavar=("K_A", "ALPHA_A", "K_O",
                        "ALPHA_O"), help="guided progressive widening (default: hparams')")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--backend", choices=BACKENDS, default="local")
    parser.add_argument("--address", help="Ray cluster address (default: a local instance)")
    parser.add_argument("--out", type=Path, default=Path("runs/eval_guided"))
    parser.add_argument("--figure", type=Path, help="default: <out>/data_size.png")
    parser.add_argument("--merge", type=Path, nargs="*", default=[],
                        help="episodes.csv files of earlier runs to summarise with these")
    args = parser.parse_args(argv)
    if not 0.0 <= args.rollout_mix <= 1.0:
        parser.error("--rollout-mix must be in [0, 1]")
    jobs = grid_jobs(args.methods, args.trees, args.seeds, args.models) if args.episodes else []
    jobs = [with_search(job, args.rollout_mix, args.widening) for job in jobs]
    log = EpisodeLog(args.out / "episodes.csv")
    tasks = tasks_for(jobs, args.episodes, args.first_seed, args.simulations, args.wave_size)
    pending = log.pending(tasks)
    if len(pending) < len(tasks):
        print(f"{log.path}: {len(tasks) - len(pending)} of these {len(tasks)} episodes are "
              f"there already; running the other {len(pending)}")
    start = time.monotonic()
    for row in tqdm(run_jobs(run_task, pending, args.backend, args.workers, args.address),
                    total=len(pending), unit="episode"):
        log.append(row)
    rows = log.rows + [row for path in args.merge for row in read_csv(path)]
    summary = summarise_rows(rows)
    write_csv(args.out / "summary.csv", summary)
    plot_data_size(summary, args.figure or args.out / "data_size.png")
    for row in summary:
        print(f"{row['method']:>8} {row['trees']:>3} trees, {row['simulations']:>4} "
              f"simulations: success {row['success']:.3f} "
              f"[{row['success_low']:.3f}, {row['success_high']:.3f}] "
              f"({row['successes']}/{row['episodes']}), steps {row['steps']:.1f} "
              f"[{row['steps_low']:.1f}, {row['steps_high']:.1f}], "
              f"{1000 * row['time_s']:.1f} ms per call")
    print(f"wall {time.monotonic() - start:.0f} s, {args.workers} workers ({args.backend})")


if __name__ == "__main__":
    main()
