#!/usr/bin/env python3
"""Plan a saved failed request again and say, particle by particle, why actions fail.

The planner node saves each request that found no feasible action under
``$ROS_LOG_DIR/failed_plans/`` (pgp_planner/failed_requests.py; the launcher's
ROS_LOG_DIR is ``logs/<run id>/ros``). This plans it again with
the planning service (the node's core, the demo graph's models) and then, for each of the
first --particles particles: what the cup holds, whether the arm (with what it holds)
already collides at the particle's joints (every motion from there is then refused), and
how many of --tries draws of the domain's random sampler give an action.

python scripts/replay_plan_request.py logs/<run id>/ros/failed_plans/plan_*.pkl
    [--particles 8] [--tries 4]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pgp_planner.failed_requests import load_failed_request
from pgp_planner.pomcpow import PlannerError
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.service import FetchPlanner, PlannerConfig, root_summary

REPO = Path(__file__).resolve().parent.parent


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("request", type=Path)
    parser.add_argument("--particles", type=int, default=8)
    parser.add_argument("--tries", type=int, default=4)
    args = parser.parse_args()
    failed = load_failed_request(args.request)
    request = failed.request
    suffix = "unknown" if failed.scenario == "unknown_classes" else "known"
    models = {f"model_{m}": str(REPO / "models" / "fetch" / f"{m}_{suffix}")
              for m in ("pgp", "sf_pgp", "igp")}
    planner = FetchPlanner(PlannerConfig(scenario=failed.scenario, **models))
    print(f"saved error: {failed.error}")
    print(f"{request.method}, {request.num_simulations} simulations, seed {request.seed}, "
          f"{len(request.belief)} particles, history of {len(request.history.actions)} actions")
    try:
        search = planner.plan(request)
        print(f"planned again: {search.action.kind} Q {search.value:.1f}; {root_summary(search)}")
    except PlannerError as err:
        print(f"planned again: {type(err).__name__}: {err}")
    domain = planner.domain
    checker = domain.planner.checker
    for k, state in enumerate(domain.belief_states(request.belief)[:args.particles]):
        domain.show(state)
        held = (f"holds object {state.held} ({state.objects[state.held].class_name}, "
                f"target {state.objects[state.held].is_target})" if state.held >= 0
                else "holds nothing")
        colliding = checker.collides(state.joints)
        feasible = sum(domain.sample_action(state, FastRng([request.seed, k, t])) is not None
                       for t in range(args.tries))
        print(f"particle {k}: {held}; arm in collision at its joints: {colliding}; "
              f"random sampler: {feasible} of {args.tries} draws feasible")
    domain.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
