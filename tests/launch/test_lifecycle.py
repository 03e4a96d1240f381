"""Managed nodes: the launcher configures and activates perception and the planner, each
serves once active, transitions work both ways, and a failed configure is reported with
its reason; /diagnostics carries every managed node's health."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import replace
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState
from pgp_interfaces.msg import DetectionArray
from rclpy.qos import DurabilityPolicy, QoSProfile

from pgp_launch.config import GraphConfig, NodeSpec
from pgp_launch.graph import Graph
from pgp_launch.lifecycle import LifecycleManager, NodeConfigureError
from pgp_ros.client import RosClient, wait_for, wait_future

pytestmark = pytest.mark.ros

PERCEPTION = {"mc_samples": 2, "poses_per_class": 2, "max_rate_hz": 1.0}


def _graph(perception: dict, planner: bool = True) -> GraphConfig:
    nodes = [NodeSpec("sim_bridge", "sim_bridge.node",
                      {"image_width": 96, "image_height": 72, "camera_rate_hz": 2.0,
                       "goal_camera_enable": False}),
             NodeSpec("pgp_perception", "pgp_perception.node", perception, managed=True)]
    if planner:  # configured once perception is active, as in config/graph.yaml
        nodes.append(NodeSpec("pgp_planner", "pgp_planner.node", {}, managed=True,
                              configure_after=("pgp_perception",)))
    return GraphConfig(nodes=tuple(nodes), use_sim_time=True, clock_publisher="sim_bridge",
                       ready_timeout_s=60.0, configure_timeout_s=180.0)


def test_the_launcher_brings_managed_nodes_up_and_they_serve(tmp_path: Path) -> None:
    announced: list[str] = []
    with Graph(_graph(PERCEPTION), log_root=tmp_path, announce=announced.append) as graph:
        up = [a.split()[0] for a in announced if a.endswith("configured and active")]
        assert up == ["pgp_perception", "pgp_planner"]
        client = RosClient(graph.domain_id, name="lifecycle_probe")
        manager = LifecycleManager(graph.domain_id)
        try:
            for name in ("pgp_perception", "pgp_planner"):
                assert manager.state(name) == State.PRIMARY_STATE_ACTIVE, name
            # queries from several threads at once, as the launcher's bring-up threads
            # make them (own clients made and destroyed beside each other once killed one)
            with ThreadPoolExecutor(4) as pool:
                states = list(pool.map(manager.state, ["pgp_perception", "pgp_planner"] * 8))
            assert states == [State.PRIMARY_STATE_ACTIVE] * 16
            statuses: list[DiagnosticStatus] = []
            latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            client.node.create_subscription(DiagnosticStatus, "/pgp_planner/status",
                                            statuses.append, latched)
            wait_for(lambda: statuses and statuses[-1].message == "serving", 10.0,
                     "the planner's status 'serving'")
            detections: list = []
            client.node.create_subscription(DetectionArray, "/perception/detections",
                                            detections.append, 10)
            wait_for(lambda: detections, 60.0, "detections from the active perception")
            health: dict[str, DiagnosticStatus] = {}
            client.node.create_subscription(
                DiagnosticArray, "/diagnostics",
                lambda m: health.update({s.name: s for s in m.status}), 10)
            wait_for(lambda: {"pgp_perception", "pgp_planner"} <= health.keys(), 10.0,
                     "/diagnostics of both managed nodes")
            keys = {v.key: v.value for v in health["pgp_perception"].values}
            assert {"rate_hz", "latency_ms_median", "queue", "last_error"} <= keys.keys()
            assert int(keys["done"]) >= 1 and float(keys["latency_ms_median"]) > 0

            # A configure of a node already active (the launcher repeats a step that got
            # no answer within 15 s) is refused, and the node lives on in its state.
            for name in ("pgp_perception", "pgp_planner"):
                again = client.node.create_client(ChangeState, f"/{name}/change_state")
                assert again.wait_for_service(timeout_sec=5.0)
                answer = wait_future(again.call_async(ChangeState.Request(
                    transition=Transition(id=Transition.TRANSITION_CONFIGURE))), 10.0,
                    "a second configure")
                assert not answer.success
                assert manager.state(name) == State.PRIMARY_STATE_ACTIVE, name
            # Deactivate: perception stops; activate again: it serves again.
            change = client.node.create_client(ChangeState, "/pgp_perception/change_state")
            assert change.wait_for_service(timeout_sec=5.0)
            answer = wait_future(change.call_async(ChangeState.Request(
                transition=Transition(id=Transition.TRANSITION_DEACTIVATE))), 10.0, "deactivate")
            assert answer.success
            assert manager.state("pgp_perception") == State.PRIMARY_STATE_INACTIVE
            manager.bring_up("pgp_perception", 30.0)
            seen = len(detections)
            wait_for(lambda: len(detections) > seen, 60.0, "detections after reactivation")
        finally:
            manager.close()
            client.close()


def test_a_failed_configure_is_reported_with_its_reason(tmp_path: Path) -> None:
    broken = {**PERCEPTION, "detector_path": "models/perception/no_such_detector.pt"}
    announced: list[str] = []
    graph = Graph(replace(_graph(broken), configure_timeout_s=90.0),
                  log_root=tmp_path, announce=announced.append)
    with pytest.raises(NodeConfigureError) as caught, graph:
        pass
    assert caught.value.name == "pgp_perception"
    # The planner, configured after perception, was never configured.
    assert not any(a.startswith("pgp_planner") for a in announced)
    assert "pgp_planner configured" not in (graph.log_dir / "pgp_planner.log").read_text()
    assert "configure failed" in str(caught.value)
    assert "no_such_detector.pt" in caught.value.reason
    assert any("pgp_perception failed to come up" in a and "pgp_perception.log" in a
               for a in announced)
