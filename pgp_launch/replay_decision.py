"""A bag of camera frames replayed into real perception, belief and planner processes,
and the planner's decision on it.

The three nodes are the demo graph's (``config/graph.yaml``, same modules, parameters and
environment), started by the launcher on a private domain with fixed seeds and no
respawn (a restarted node would forget what it saw). pgp_bag's Player plays the bag,
sim_bridge's /clock included, once every node subscribes. The initial belief comes from
the first frame perception processes; the Plan goal is built as the executor builds its
first one: that belief, the arm's joints and the planner's observation of the same frame
(object pixels of the detections' masks), no history, a budget only.
``scripts/record_replay_bag.py`` writes the decision next to its bag and
``tests/replay/test_replay_decision.py`` checks that a replay reproduces it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pgp_interfaces.action import Plan
from pgp_interfaces.msg import Belief, DetectionArray, ManipulationAction, SuctionState
from rclpy.qos import DurabilityPolicy, QoSProfile
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Image, JointState

from pgp_bag.player import Player, PlayerConfig
from pgp_bag.reader import BagReader, open_verified
from pgp_bag.types import message_class
from pgp_fetch import FetchConfig, planner_observation
from pgp_fetch.messages import observation_to_msg
from pgp_launch.config import GraphConfig, load_graph_config
from pgp_launch.graph import REPO_ROOT, Graph
from pgp_ros.action_client import RaceFreeActionClient
from pgp_ros.client import RosClient, wait_for
from pgp_ros.images import image_to_numpy
from pgp_ros.time import to_seconds

DEMO_GRAPH = REPO_ROOT / "config" / "graph.yaml"
REPLAYED_NODES = ("pgp_perception", "pgp_belief", "pgp_planner")
DECISION_FILE = "decision.json"


@dataclass(frozen=True)
class ReplaySettings:
    """The fixed seeds and planning budget of a replay; recorded with its decision."""

    method: str = "pgp"
    num_simulations: int = 8
    plan_seed: int = 7
    perception_seed: int = 0
    belief_seed: int = 0
    planner_workers: int = 1
    """The planner's `workers` in the replay (the demo graph's is overridden): a serial
    search is bit-for-bit repeatable, while root-parallel workers each carry their own
    physics history and agree on values only to about 1e-4."""


@dataclass(frozen=True)
class Decision:
    """The Plan result's chosen action on a replayed bag, and what produced it."""

    kind: str
    """PICK or PLACE."""
    object_index: int
    contact_point: list[float]
    contact_normal: list[float]
    place_position: list[float]
    place_dyaw: float
    joint_goal: list[float]
    value: float
    belief_stamp_ns: int
    """Stamp of the frame the belief (and the observation) came from."""
    particles: int
    settings: ReplaySettings

    def numbers(self) -> dict[str, list[float]]:
        """The action's numeric parameters and its value, by name, for comparisons."""
        return {"contact_point": self.contact_point, "contact_normal": self.contact_normal,
                "place_position": self.place_position, "place_dyaw": [self.place_dyaw],
                "joint_goal": self.joint_goal, "value": [self.value]}

    def save(self, path: Path) -> None:
        path.write_text(json.dumps(dataclasses.asdict(self), indent=2) + "\n")

    @classmethod
    def load(cls, path: Path) -> Decision:
        data = json.loads(path.read_text())
        return cls(**{**data, "settings": ReplaySettings(**data["settings"])})


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def replay_graph(settings: ReplaySettings, log_root: Path) -> GraphConfig:
    """The demo graph's perception, belief and planner with fixed seeds, without respawn
    or recording; the bag stands in for sim_bridge and publishes /clock."""
    demo = load_graph_config(DEMO_GRAPH)
    fixed = {"pgp_perception": {"seed": settings.perception_seed},
             "pgp_belief": {"seed": settings.belief_seed},
             "pgp_planner": {"workers": settings.planner_workers}}
    nodes = tuple(
        dataclasses.replace(n, respawn=False,
                            parameters={**n.parameters, **fixed.get(n.name, {})})
        for n in demo.nodes if n.name in REPLAYED_NODES)
    if missing := sorted(set(REPLAYED_NODES) - {n.name for n in nodes}):
        raise ValueError(f"{DEMO_GRAPH} has no node(s) {missing}")
    return dataclasses.replace(demo, nodes=nodes, clock_publisher=None, log_root=log_root,
                               ready_timeout_s=120.0).with_record(False)


# Subscriptions each replayed topic must have before the first message goes out: the
# nodes subscribe only once their models are loaded, after they joined the graph (the
# planner runs on wall time: /clock goes to perception and belief).
SUBSCRIBERS = {"/camera/color/image_raw": 1, "/camera/depth/image_raw": 1,
               "/camera/camera_info": 2, "/joint_states": 1, "/clock": 2}
_MATCH_SETTLE_S = 1.0


class _Recorded:
    """The bag's frames, joints and suction states, read from the file: the Plan goal is
    built from exactly what was replayed."""

    def __init__(self, bag: BagReader) -> None:
        self.frames: dict[int, dict[str, Image]] = {}
        self.joints: list[JointState] = []
        self.suction: list[SuctionState] = []
        roles = {"/camera/color/image_raw": "rgb", "/camera/depth/image_raw": "depth"}
        for m in bag.messages([*roles, "/joint_states", "/suction/state"]):
            msg = deserialize_message(m.data, message_class(m.msgtype))
            if m.topic in roles:
                self.frames.setdefault(_stamp_ns(msg), {})[roles[m.topic]] = msg
            else:
                (self.joints if m.topic == "/joint_states" else self.suction).append(msg)

    @staticmethod
    def latest_before(messages: list, stamp_ns: int, what: str):
        """The newest message stamped at or before ``stamp_ns`` (the frame's moment)."""
        earlier = [m for m in messages if _stamp_ns(m) <= stamp_ns]
        if not earlier:
            raise RuntimeError(f"the bag holds no {what} at or before the belief's frame")
        return max(earlier, key=_stamp_ns)

    def goal(self, belief: Belief, detections: DetectionArray | None,
             settings: ReplaySettings) -> Plan.Goal:
        """The first Plan goal of an episode on the belief's frame."""
        stamp = _stamp_ns(belief)
        frame = self.frames.get(stamp, {})
        if "rgb" not in frame or "depth" not in frame or detections is None:
            raise RuntimeError(f"no whole frame with detections stamped {stamp} ns, the "
                               "belief's stamp")
        rgb, depth = image_to_numpy(frame["rgb"]), image_to_numpy(frame["depth"])
        mask = np.zeros(depth.shape, dtype=bool)
        for d in detections.detections:
            mask |= image_to_numpy(d.mask) > 0
        suction = self.latest_before(self.suction, stamp, "/suction/state")
        observation = planner_observation(rgb, depth, mask, suction.grasp_contact, FetchConfig())
        joints = self.latest_before(self.joints, stamp, "/joint_states")
        return Plan.Goal(
            belief=belief, joint_state=JointState(name=list(joints.name),
                                                  position=list(joints.position)),
            initial_observation=observation_to_msg(observation,
                                                   to_seconds(frame["rgb"].header.stamp)),
            num_simulations=settings.num_simulations, method=settings.method,
            seed=settings.plan_seed)


class _Outputs:
    """The nodes' detections by stamp and their first belief."""

    def __init__(self, client: RosClient) -> None:
        self._lock = threading.Lock()
        self.detections: dict[int, DetectionArray] = {}
        self.belief: Belief | None = None
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        client.node.create_subscription(DetectionArray, "/perception/detections",
                                        self._detections, 10)
        client.node.create_subscription(Belief, "/belief", self._belief, latched)

    def _detections(self, msg: DetectionArray) -> None:
        with self._lock:
            self.detections[_stamp_ns(msg)] = msg

    def _belief(self, msg: Belief) -> None:
        with self._lock:
            self.belief = self.belief or msg

    def detections_of(self, belief: Belief) -> DetectionArray | None:
        with self._lock:
            return self.detections.get(_stamp_ns(belief))


def _decision(result: Plan.Result, belief: Belief, settings: ReplaySettings) -> Decision:
    a = result.action

    def xyz(v) -> list[float]:
        return [float(v.x), float(v.y), float(v.z)]

    return Decision(
        kind="PICK" if a.type == ManipulationAction.PICK else "PLACE",
        object_index=int(a.object_index), contact_point=xyz(a.contact_point),
        contact_normal=xyz(a.contact_normal), place_position=xyz(a.place_position),
        place_dyaw=float(a.place_dyaw), joint_goal=[float(q) for q in a.joint_goal],
        value=float(result.value), belief_stamp_ns=_stamp_ns(belief),
        particles=len(belief.particles), settings=settings)


def _wait_for_subscribers(player: Player, timeout_s: float, log_dir: Path) -> None:
    def ready() -> bool:
        return all(player.publishers[t].get_subscription_count() >= n
                   for t, n in SUBSCRIBERS.items() if t in player.publishers)
    wait_for(ready, timeout_s, f"the nodes' subscriptions to the bag's topics; logs in {log_dir}")
    # Discovery is not symmetric: this side can see a subscription before that side has
    # matched this publisher, and a best-effort camera message sent then is dropped.
    time.sleep(_MATCH_SETTLE_S)


def replay_decision(bag_path: Path, settings: ReplaySettings, log_root: Path,
                    timeout_s: float = 120.0) -> Decision:
    """Replay the bag into fresh nodes and return the planner's first decision on it.

    The bag is played by pgp_bag's Player on the recorded schedule from this process,
    once every node subscribes to its topics (a frame sent earlier would be lost)."""
    with open_verified(bag_path) as bag, \
            Graph(replay_graph(settings, log_root), announce=lambda _: None) as graph:
        recorded = _Recorded(bag)
        client = RosClient(graph.domain_id, name="replay_probe")
        try:
            outputs = _Outputs(client)
            planner = RaceFreeActionClient(client.node, Plan, "/pgp_planner/plan")
            player = Player(client.node, bag, PlayerConfig())
            _wait_for_subscribers(player, timeout_s, graph.log_dir)
            if not planner.wait_for_server(timeout_sec=timeout_s):
                raise RuntimeError(f"no Plan action server; logs in {graph.log_dir}")
            player.play()
            wait_for(lambda: outputs.belief is not None, timeout_s,
                     f"the belief from the replayed frames; logs in {graph.log_dir}")
            belief = outputs.belief
            goal = recorded.goal(belief, outputs.detections_of(belief), settings)
            sent = planner.send_goal_async(goal)
            wait_for(sent.done, 30.0, "the Plan goal's acceptance")
            done = sent.result().get_result_async()
            wait_for(done.done, timeout_s, "the plan")
            result = done.result().result
            if result.error_code != Plan.Result.NONE:
                raise RuntimeError(f"Plan failed ({result.error_code}): {result.error_msg}")
            return _decision(result, belief, settings)
        finally:
            client.close()


def main() -> None:
    """``python -m pgp_launch.replay_decision BAG --like DECISION --out JSON``: replay with
    a recorded decision's settings in a process of its own (the replay test runs it so,
    keeping its DDS participants and shared-memory clean-up out of the test process)."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("bag", type=Path)
    parser.add_argument("--like", type=Path, required=True,
                        help="a decision.json whose settings to replay with")
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--log-root", type=Path, default=Path("logs"))
    args = parser.parse_args()
    settings = Decision.load(args.like).settings
    replay_decision(args.bag, settings, args.log_root).save(args.out)


if __name__ == "__main__":
    main()
