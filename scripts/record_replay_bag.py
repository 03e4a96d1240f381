#!/usr/bin/env python3
"""Record the replay-test bag and the decision the planner takes on it.

1. sim_bridge alone on the demo's default scene (config/graph.yaml: unknown_classes,
   seed 0, 320x240 at 5 Hz) is recorded by the launcher's recorder (camera, joints,
   suction, /clock).
2. The recording is trimmed to start at a /camera/camera_info that follows the first
   joint and suction states (perception rejects a frame that comes before any
   intrinsics; the belief reads the arm's joints) and to end with the ``--frames``-th
   whole camera frame after it, so the committed bag stays near 1 MB; the messages are
   the recorded bytes with their receive times.
3. The bag is replayed into real perception, belief and planner processes with fixed
   seeds (pgp_launch.replay_decision) and the Plan result's chosen action is written to
   ``<bag>/decision.json``; tests/replay/test_replay_decision.py checks that a replay
   reproduces it. Re-run this whenever perception, belief or planner models change.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import tempfile
from pathlib import Path

from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image

from pgp_bag.reader import BagMessage, BagReader, open_verified
from pgp_bag.types import message_class
from pgp_bag.writer import BagWriter
from pgp_launch.config import RECORDER_NODE, load_graph_config
from pgp_launch.graph import Graph
from pgp_launch.replay_decision import (
    DECISION_FILE,
    DEMO_GRAPH,
    ReplaySettings,
    replay_decision,
)
from pgp_ros.client import RosClient, wait_for

REPO = Path(__file__).resolve().parent.parent
TOPICS = ("/camera/color/image_raw", "/camera/depth/image_raw", "/camera/camera_info",
          "/joint_states", "/clock", "/suction/state")
FRAME_TOPICS = TOPICS[:2]
INFO = "/camera/camera_info"
MAX_BAG_BYTES = 2_000_000


def parse_args() -> argparse.Namespace:
    defaults = ReplaySettings()
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--output", type=Path, default=REPO / "bags" / "demo_frames",
                        help="bag folder; replaced if it exists")
    parser.add_argument("--frames", type=int, default=2, help="whole camera frames kept")
    parser.add_argument("--method", default=defaults.method)
    parser.add_argument("--simulations", type=int, default=defaults.num_simulations)
    parser.add_argument("--plan-seed", type=int, default=defaults.plan_seed)
    parser.add_argument("--decide-only", action="store_true",
                        help="keep the recorded bag; only replay it and rewrite the decision "
                             "(after a change of perception, belief or planner)")
    return parser.parse_args()


def record_raw(path: Path, frames: int, log_root: Path) -> None:
    """Record the demo's sim_bridge until a few more frames than needed were published
    after the recorder subscribed to every topic (discovery takes a while)."""
    demo = load_graph_config(DEMO_GRAPH)
    config = dataclasses.replace(
        demo, nodes=tuple(n for n in demo.nodes if n.name == demo.clock_publisher),
        record=dataclasses.replace(demo.record, enable=True, topics=TOPICS, exclude=()),
        log_root=log_root)
    with Graph(config, bag_path=path, announce=lambda _: None) as graph:
        client = RosClient(graph.domain_id, name="record_probe")
        try:
            node = client.node

            def recording() -> bool:
                return all(any(s.node_name == RECORDER_NODE
                               for s in node.get_subscriptions_info_by_topic(t))
                           for t in TOPICS)
            wait_for(recording, 60.0, "the recorder's subscriptions")
            images: list[Image] = []
            node.create_subscription(Image, FRAME_TOPICS[0], images.append, 10)
            wait_for(lambda: len(images) >= frames + 4, 60.0, f"{frames + 4} camera images")
        finally:
            client.close()


def _stamp_ns(message: BagMessage) -> int:
    header = deserialize_message(message.data, message_class(message.msgtype)).header
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def trimmed(messages: list[BagMessage], frames: int) -> list[BagMessage]:
    """From the first camera_info received after a joint state and a suction state (the
    belief and the Plan goal read the arm and the cup at the frame) to the end of the
    ``frames``-th whole frame after it; half frames cut by the start are left out."""
    seen: set[str] = set()
    start = None
    for i, m in enumerate(messages):
        if m.topic == INFO and {"/joint_states", "/suction/state"} <= seen:
            start = i
            break
        seen.add(m.topic)
    if start is None:
        raise RuntimeError("no camera_info after the first joint and suction states")
    parts: dict[int, set[str]] = {}
    for end in range(start, len(messages)):
        if messages[end].topic in FRAME_TOPICS:
            parts.setdefault(_stamp_ns(messages[end]), set()).add(messages[end].topic)
            whole = [s for s, topics in parts.items() if len(topics) == len(FRAME_TOPICS)]
            if len(whole) == frames:
                return [m for m in messages[start:end + 1]
                        if m.topic not in FRAME_TOPICS or _stamp_ns(m) in whole]
    raise RuntimeError(f"the recording holds fewer than {frames} whole frames after the start")


def write_trimmed(raw: Path, output: Path, frames: int) -> int:
    """Write the trimmed copy of ``raw`` to ``output``; its size in bytes."""
    with open_verified(raw) as reader:
        topics = reader.topics
        kept = trimmed(list(reader.messages()), frames)
    writer = BagWriter(output)
    for name in TOPICS:
        writer.add_topic(name, topics[name].msgtype, topics[name].offered_qos)
    for m in kept:
        writer.write(m.topic, m.timestamp_ns, m.data)
    writer.close()
    with BagReader(output) as reader:
        counts = {t.name: t.count for t in reader.topics.values()}
    size = sum(f.stat().st_size for f in output.iterdir())
    print(f"bag {output}: {counts}, {size / 1e6:.2f} MB", flush=True)
    return size


def main() -> int:
    args = parse_args()
    settings = ReplaySettings(method=args.method, num_simulations=args.simulations,
                              plan_seed=args.plan_seed)
    if not args.decide_only:
        if args.output.exists():
            shutil.rmtree(args.output)
        with tempfile.TemporaryDirectory(prefix="record_replay_") as tmp:
            raw = Path(tmp) / "raw"
            record_raw(raw, args.frames, Path(tmp) / "logs")
            size = write_trimmed(raw, args.output, args.frames)
        if size > MAX_BAG_BYTES:
            print(f"the bag is {size} bytes, over {MAX_BAG_BYTES}: use fewer --frames",
                  file=sys.stderr)
            return 1
    decision = replay_decision(args.output, settings, REPO / "logs")
    decision.save(args.output / DECISION_FILE)
    print(f"decision: {decision.kind} object {decision.object_index}, value "
          f"{decision.value:.2f}, on the frame stamped {decision.belief_stamp_ns} ns "
          f"({decision.particles} particles); written to {args.output / DECISION_FILE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
