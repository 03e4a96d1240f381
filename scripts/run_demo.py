#!/usr/bin/env python3
"""The pgp-fetch demo: the whole graph fetches the hidden target on a default scene.

Starts sim_bridge, perception, belief, planner and executor (config/graph.yaml) with the
shipped models, calls the executor's Fetch action, prints each step, saves a bag of the
run and a summary figure, and exits 0 when the target really is in the goal region
(judged here, by the evaluation, from /sim/ground_truth; no robot-side node reads it).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

from pgp_interfaces.action import Fetch
from pgp_interfaces.msg import GroundTruth
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import Image
from std_msgs.msg import String

from pgp_executor.action_client import RaceFreeActionClient
from pgp_executor.summary_figure import StepPanel, save_summary
from pgp_launch.config import GraphConfig, load_graph_config
from pgp_launch.graph import Graph
from pgp_planner.plan_request import METHODS
from pgp_ros.client import RosClient, wait_for
from pgp_ros.images import image_to_numpy
from pgp_ros.time import to_duration
from pgp_world import SCENARIOS

REPO = Path(__file__).resolve().parent.parent


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--graph", type=Path, default=REPO / "config" / "graph.yaml")
    parser.add_argument("--scenario", default="unknown_classes", choices=SCENARIOS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--method", default="pgp", choices=METHODS)
    parser.add_argument("--simulations", type=int, default=60, help="per planning call")
    parser.add_argument("--max-steps", type=int, default=8)
    parser.add_argument("--timeout", type=float, default=600.0, help="episode wall time, s")
    parser.add_argument("--output", type=Path, default=REPO / "output" / "demo")
    parser.add_argument("--no-record", action="store_true", help="do not record a bag")
    return parser.parse_args()


def demo_graph(config: GraphConfig, scenario: str, seed: int) -> GraphConfig:
    """The graph with the scene and every scenario-dependent node set to ``scenario``."""
    nodes = []
    for node in config.nodes:
        parameters = dict(node.parameters)
        if "scenario" in parameters:
            parameters["scenario"] = scenario
        if node.name == "sim_bridge":
            parameters["seed"] = seed
        nodes.append(dataclasses.replace(node, parameters=parameters))
    return dataclasses.replace(config, nodes=tuple(nodes))


class Watcher:
    """Prints the executor's steps and keeps the overlay image seen after each."""

    def __init__(self, client: RosClient) -> None:
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.overlay: Image | None = None
        self.truth: GroundTruth | None = None
        self.panels: list[StepPanel] = []
        node = client.node
        node.create_subscription(Image, "/perception/overlay", self._overlay, 2)
        node.create_subscription(GroundTruth, "/sim/ground_truth", self._truth, latched)
        node.create_subscription(String, "/executor/steps", self._step, 10)

    def _overlay(self, msg: Image) -> None:
        self.overlay = msg

    def _truth(self, msg: GroundTruth) -> None:
        self.truth = msg

    def _step(self, msg: String) -> None:
        print(f"  {msg.data}", flush=True)
        # "step N: KIND value V planned in ... P(target in goal) P"
        caption = msg.data.split(" value")[0]
        self.panel(caption, float(msg.data.rsplit(" ", 1)[-1]))

    def panel(self, caption: str, probability: float) -> None:
        if self.overlay is not None:
            self.panels.append(StepPanel(image_to_numpy(self.overlay), caption, probability))


def main() -> int:
    args = parse_args()
    config = demo_graph(load_graph_config(args.graph), args.scenario, args.seed)
    if args.no_record:
        config = config.with_record(False)
    start = time.monotonic()
    with Graph(config) as graph:
        client = RosClient(graph.domain_id, name="pgp_demo")
        try:
            watcher = Watcher(client)
            fetch = RaceFreeActionClient(client.node, Fetch, "/pgp_executor/fetch")
            if not fetch.wait_for_server(timeout_sec=60.0):
                print("the executor's Fetch action never appeared", file=sys.stderr)
                return 1
            wait_for(lambda: watcher.overlay is not None, 120.0, "perception's first overlay")
            watcher.panel("initial view", 0.0)
            print(f"fetching on {args.scenario} seed {args.seed} with {args.method}, "
                  f"{args.simulations} simulations per step", flush=True)
            goal = Fetch.Goal(method=args.method, num_simulations=args.simulations,
                              max_steps=args.max_steps, deadline=to_duration(args.timeout))
            states: list[str] = []

            def feedback(msg) -> None:
                state = msg.feedback.state
                if not states or states[-1] != state:
                    states.append(state)
                    print(f"[executor] {state}", flush=True)

            sent = fetch.send_goal_async(goal, feedback_callback=feedback)
            wait_for(sent.done, 30.0, "the Fetch goal to be accepted")
            done = sent.result().get_result_async()
            wait_for(done.done, args.timeout + 60.0, "the episode to end")
            result = done.result().result
            wait_for(lambda: watcher.truth is not None, 10.0, "the evaluation's ground truth")
            truth = watcher.truth
        finally:
            client.close()
        bag = graph.bag_path
    wall = time.monotonic() - start
    success = bool(truth.target_in_goal and not truth.object_fallen)
    print(f"executor: {'success' if result.success else 'no success'} after {result.steps} "
          f"steps ({result.error_msg}); ground truth: target in goal {truth.target_in_goal}, "
          f"object fallen {truth.object_fallen}; wall time {wall:.0f} s")
    figure = args.output / f"summary_{args.scenario}_seed{args.seed}.png"
    save_summary(watcher.panels, f"{args.scenario} seed {args.seed}, {args.method}: "
                 f"{'fetched' if success else 'not fetched'} in {result.steps} steps", figure)
    print(f"summary figure: {figure}")
    if bag is not None:
        print(f"bag of the run: {bag}")
    return 0 if success else 1


if __name__ == "__main__":
    sys.exit(main())
