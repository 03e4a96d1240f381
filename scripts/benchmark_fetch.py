"""Fetching-domain speed: step time kinematic vs dynamic, sampling, simulations/s, an episode,
and the planning calls of issue 15 side by side.

Run: .venv/bin/python scripts/benchmark_fetch.py [--steps 20] [--simulations 20]
[--episode-seed 3]. Prints one line per figure (medians over the given counts).

.venv/bin/python scripts/benchmark_fetch.py --calls 5 [--call-simulations 100]: only the
planning calls, on the demo's first frame (unknown classes, scene seed 0, 20 particles;
run it with OMP_NUM_THREADS=1, as the planner node runs): unguided and PGP-guided (the
shipped networks, with PlannerConfig's defaults, the paper's PGP), PGP with the planner
settings of config/graph.yaml (what `make run` calls: rollout_mix), each serial (the
baseline) and on 2 root-parallel workers kept warm across calls (parallel_service, as
the demo's planner runs), each over --calls search seeds; wall and CPU seconds per call
(median, max).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

from pgp_fetch import (
    FetchConfig,
    FetchDomain,
    initial_belief,
)
from pgp_fetch.scene import state_from_world
from pgp_launch.config import load_graph_config
from pgp_planner.fetch_episode import plan_fetch, run_fetch_episode
from pgp_planner.parallel_service import make_planner
from pgp_planner.plan_request import PlanRequest
from pgp_planner.planner_config import PlannerConfig
from pgp_planner.pomcpow.domain import History
from pgp_planner.pomcpow.rng import FastRng
from pgp_world import World

REPO = Path(__file__).resolve().parent.parent


def _true_start(seed: int):
    world = World()
    world.reset("known_classes", seed)
    state = state_from_world(world)
    world.close()
    return state


def step_times(execution: str, start, steps: int) -> tuple[float, float]:
    """Median seconds of PICK steps and of PLACE steps."""
    domain = FetchDomain(FetchConfig(execution=execution))
    rng = FastRng(0)
    picks, places = [], []
    try:
        for i in range(steps):
            pick = domain.sample_pick(start, rng, i % 3)
            t = time.perf_counter()
            held, *_ = domain.step(start, pick, rng)
            picks.append(time.perf_counter() - t)
            place = domain.sample_action(held, rng)
            t = time.perf_counter()
            domain.step(held, place, rng)
            places.append(time.perf_counter() - t)
    finally:
        domain.close()
    return statistics.median(picks), statistics.median(places)


def sampling_times(start, n: int) -> tuple[float, float]:
    domain = FetchDomain()
    rng = FastRng(1)
    try:
        picks = []
        for i in range(n):
            t = time.perf_counter()
            pick = domain.sample_pick(start, rng, i % 3)
            picks.append(time.perf_counter() - t)
        held, *_ = domain.step(start, pick, rng)
        places = []
        for _ in range(n):
            t = time.perf_counter()
            domain.sample_action(held, rng)
            places.append(time.perf_counter() - t)
    finally:
        domain.close()
    return statistics.median(picks), statistics.median(places)


def _timed(call: Callable[[], object]) -> tuple[float, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    call()
    return time.perf_counter() - wall, time.process_time() - cpu


def _report(name: str, times: list[tuple[float, float]], note: str = "") -> None:
    walls, cpus = [w for w, _ in times], [c for _, c in times]
    print(f"{name:34s} wall median {statistics.median(walls):6.2f} s (max {max(walls):6.2f}), "
          f"CPU of this process {statistics.median(cpus):6.2f} s {note}")


def planning_calls(calls: int, simulations: int, scenario: str = "unknown_classes",
                   scene_seed: int = 0) -> None:
    """The four planning calls of issue 15's targets, in one run: unguided and PGP, each
    serial (the baseline) and on 2 warm root-parallel workers (PlannerConfig.workers,
    as the demo's planner node runs)."""
    world = World()
    world.reset(scenario, scene_seed)
    start = state_from_world(world)
    world.close()
    demo = demo_planner_settings()
    for workers in (1, 2):
        planner = make_planner(PlannerConfig(scenario=scenario, workers=workers,
                                             model_pgp="models/fetch/pgp_unknown"))
        demo_planner = make_planner(PlannerConfig(scenario=scenario, workers=workers,
                                                  model_pgp="models/fetch/pgp_unknown", **demo))
        belief = initial_belief(scenario, start.objects[1:], 20, np.random.default_rng(0),
                                joints=start.joints, domain=planner.domain)
        _, o0 = planner.domain.observe(start)
        history = History([o0], [])
        planner.plan(PlanRequest(belief, history, 2, None, "pgp", 0))  # warm the networks
        demo_planner.plan(PlanRequest(belief, history, 2, None, "pgp", 0))
        label = "serial" if workers == 1 else f"{workers} workers"
        for name, method, runner in (("unguided", "unguided", planner),
                                     ("pgp", "pgp", planner),
                                     ("pgp as the demo graph", "pgp", demo_planner)):
            requests = [PlanRequest(belief, history, simulations, None, method, seed)
                        for seed in range(1, calls + 1)]
            times = [_timed(partial(runner.plan, r)) for r in requests]
            _report(f"{name} {label}, {simulations} sims", times,
                    "" if workers == 1 else "(the workers' CPU is not counted)")
        planner.close()
        demo_planner.close()


def demo_planner_settings() -> dict[str, object]:
    """The search settings config/graph.yaml gives the planner node beyond the defaults
    (rollout_mix, goal_place_first, ...): the call `make run` makes."""
    spec = next(n for n in load_graph_config(REPO / "config" / "graph.yaml").nodes
                if n.module == "pgp_planner.node")
    fields = {f.name for f in dataclasses.fields(PlannerConfig)} - {"workers", "scenario"}
    return {k: v for k, v in spec.parameters.items() if k in fields and not k.startswith("model")}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--steps", type=int, default=20)
    parser.add_argument("--simulations", type=int, default=20)
    parser.add_argument("--particles", type=int, default=20)
    parser.add_argument("--episode-seed", type=int, default=3)
    parser.add_argument("--calls", type=int, default=0,
                        help="only time this many planning calls per method")
    parser.add_argument("--call-simulations", type=int, default=100)
    args = parser.parse_args()
    if args.calls:
        planning_calls(args.calls, args.call_simulations)
        return
    start = _true_start(args.episode_seed)
    for execution in ("kinematic", "dynamic"):
        pick, place = step_times(execution, start, args.steps)
        print(f"step {execution:9s}: PICK {pick * 1e3:.1f} ms, PLACE {place * 1e3:.1f} ms "
              f"(median of {args.steps})")
    pick, place = sampling_times(start, args.steps)
    print(f"sample PICK {pick * 1e3:.1f} ms, PLACE {place * 1e3:.1f} ms (median, incl. IK, "
          "checks, motion)")
    domain = FetchDomain()
    t = time.perf_counter()
    belief = initial_belief("known_classes", start.objects[1:], args.particles,
                            np.random.default_rng(0), joints=start.joints, domain=domain)
    print(f"initial belief: {args.particles} particles in {time.perf_counter() - t:.2f} s")
    options = domain.config.search_options(num_simulations=args.simulations)
    result = plan_fetch(domain, belief, None, options)
    domain.close()
    print(f"search: {result.simulations} simulations in {result.elapsed_s:.2f} s = "
          f"{result.simulations / result.elapsed_s:.2f} simulations/s (unguided, horizon 8)")
    config = FetchConfig()
    t = time.perf_counter()
    episode = run_fetch_episode(args.episode_seed, config.search_options(num_simulations=8),
                                n_particles=10, config=config)
    kinds = " ".join(f"{a.kind}({a.object_index})" if a.kind == "PICK" else a.kind
                     for a in episode.history.actions)
    print(f"episode seed {args.episode_seed} (8 sims/step, 10 particles): "
          f"success={episode.success} steps={episode.steps} return={sum(episode.rewards):.0f} "
          f"in {time.perf_counter() - t:.1f} s: {kinds}")


if __name__ == "__main__":
    main()
