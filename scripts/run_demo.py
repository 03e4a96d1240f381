#!/usr/bin/env python3
"""The pgp-fetch demo: start the graph, watch it, save a camera snapshot, stop cleanly.

At this stage of the project the graph is the robot stand-in (sim_bridge) plus the bag
recorder; the demo prints stream rates, writes a PNG of the camera and exits 0 when
every stream arrived.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState

from pgp_launch.config import load_graph_config
from pgp_launch.graph import Graph
from pgp_ros.client import RosClient, wait_for
from pgp_ros.images import image_to_numpy
from pgp_ros.stream_monitor import StreamMonitor

REPO = Path(__file__).resolve().parent.parent
TOPICS = {
    "/camera/color/image_raw": Image,
    "/camera/depth/image_raw": Image,
    "/camera/camera_info": CameraInfo,
    "/joint_states": JointState,
    "/clock": Clock,
}


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--graph", type=Path, default=REPO / "config" / "graph.yaml")
    parser.add_argument("--scenario", default="unknown_classes",
                        choices=["known_classes", "unknown_classes"])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--duration", type=float, default=5.0, help="seconds to watch")
    parser.add_argument("--output", type=Path, default=REPO / "output" / "demo")
    parser.add_argument("--no-record", action="store_true", help="do not record a bag")
    return parser.parse_args()


def with_scene(config, scenario: str, seed: int):
    """The graph config with sim_bridge reset to ``scenario`` / ``seed`` at start-up."""
    nodes = tuple(
        dataclasses.replace(n, parameters={**n.parameters, "scenario": scenario, "seed": seed})
        if n.module == "sim_bridge.node" else n
        for n in config.nodes
    )
    return dataclasses.replace(config, nodes=nodes)


def save_snapshot(rgb_msg: Image, depth_msg: Image, path: Path) -> None:
    rgb, depth = image_to_numpy(rgb_msg), image_to_numpy(depth_msg)
    fig = Figure(figsize=(9, 3.6))
    axes = fig.subplots(1, 2)
    axes[0].imshow(rgb)
    axes[0].set_title("/camera/color/image_raw")
    shown = axes[1].imshow(np.ma.masked_invalid(depth), cmap="viridis")
    axes[1].set_title("/camera/depth/image_raw (m)")
    fig.colorbar(shown, ax=axes[1], fraction=0.046)
    for ax in axes:
        ax.axis("off")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)


def main() -> int:
    args = parse_args()
    config = with_scene(load_graph_config(args.graph), args.scenario, args.seed)
    if args.no_record:
        config = config.with_record(False)
    with Graph(config) as graph:
        client = RosClient(graph.domain_id, name="pgp_demo")
        try:
            monitor = StreamMonitor(client.node, TOPICS)
            wait_for(monitor.all_arrived, 30.0, "every camera/joint/clock stream")
            start = time.monotonic()
            time.sleep(args.duration)
            print(f"stream rates over {args.duration:.1f} s (wall):")
            for topic, log in monitor.logs.items():
                print(f"  {topic:<28} {log.rate(since=start):7.1f} Hz")
            rgb, depth = (monitor.logs[t].last for t in list(TOPICS)[:2])
            snapshot = args.output / f"snapshot_{args.scenario}_seed{args.seed}.png"
            save_snapshot(rgb, depth, snapshot)
            print(f"camera snapshot: {snapshot}")
        finally:
            client.close()
        bag = graph.bag_path
    if bag is not None:
        print(f"bag of the run: {bag}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
