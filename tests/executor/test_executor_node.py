"""The executor's Execute action as a real node against a real sim_bridge process.

The test publishes the belief (from a local copy of the scene) that the belief node would
publish: the executor takes its scene estimate from /belief. The estimate puts box 1
1 cm too high, as perception's poses can be off by that much: the guarded descent must
still find the top face."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from pgp_interfaces.action import Execute
from pgp_interfaces.msg import Belief, GroundTruth, ManipulationAction, ObjectState, Particle
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile

from pgp_executor.action_client import RaceFreeActionClient
from pgp_planner.domains.fetch.domain import FetchDomain
from pgp_planner.domains.fetch.types import FetchState, ObjectPose
from pgp_planner.pomcpow import FastRng
from pgp_ros.fetch_msgs import action_to_msg
from pgp_world import World
from pgp_world.transforms import quaternion_to_matrix
from tests.ros_harness import NodeProcess, wait_for, wait_future

pytestmark = pytest.mark.ros
SCENARIO, SEED = "known_classes", 3
ESTIMATE_ERROR = 0.01  # m, box 1's estimated height above its real one
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture(scope="module")
def graph(domain, tmp_path_factory) -> Iterator[dict[str, NodeProcess]]:
    work = tmp_path_factory.mktemp("executor")
    nodes = {
        "sim_bridge": NodeProcess("sim_bridge.node", "sim_bridge",
                                  {"scenario": SCENARIO, "seed": SEED, "image_width": 80,
                                   "image_height": 60}, domain.domain_id, work),
        "pgp_executor": NodeProcess("pgp_executor.node", "pgp_executor",
                                    {"scenario": SCENARIO, "use_sim_time": True},
                                    domain.domain_id, work),
    }
    yield nodes
    for node in nodes.values():
        assert node.stop() == 0, node.log()


@pytest.fixture(scope="module")
def scene() -> tuple[FetchState, World]:
    world = World()
    truth = world.reset(SCENARIO, SEED)
    objects = tuple(
        ObjectPose(o.class_name, o.is_target, o.position,
                   math.atan2(*quaternion_to_matrix(o.orientation)[[1, 0], 0]), o.size)
        for o in truth.objects)
    raised = objects[1]
    objects = (objects[0], ObjectPose(raised.class_name, raised.is_target,
                                      raised.position + np.array([0.0, 0.0, ESTIMATE_ERROR]),
                                      raised.yaw, raised.size), *objects[2:])
    state = FetchState(objects, -1, world.joint_positions())
    yield state, world
    world.close()


def belief_msg(state: FetchState) -> Belief:
    msg = Belief()
    msg.header.frame_id = "world"
    particle = Particle(held_object=state.held, weight=1.0)
    for i, o in enumerate(state.objects):
        qz, qw = math.sin(o.yaw / 2), math.cos(o.yaw / 2)
        particle.objects.append(ObjectState(
            name=f"object_{i}", class_name=o.class_name, is_target=o.is_target,
            pose=Pose(position=Point(x=o.position[0], y=o.position[1], z=o.position[2]),
                      orientation=Quaternion(z=qz, w=qw)),
            size=Vector3(x=o.size[0], y=o.size[1], z=o.size[2])))
    msg.particles = [particle]
    return msg


@pytest.fixture(scope="module")
def execute(ros_client, graph, scene) -> ActionClient:
    publisher = ros_client.node.create_publisher(Belief, "/belief", LATCHED)
    publisher.publish(belief_msg(scene[0]))
    ros_client.belief_publisher = publisher  # keep it alive for the module
    client = RaceFreeActionClient(ros_client.node, Execute, "/pgp_executor/execute")
    assert client.wait_for_server(timeout_sec=60.0), graph["pgp_executor"].log()
    probe = ManipulationAction(type=ManipulationAction.PICK, object_index=7)
    wait_for(lambda: "no belief" not in run(client, probe).error_msg, 20.0,
             "the executor to receive the latched belief")
    return client


def run(client: ActionClient, action: ManipulationAction, feedback=None):
    handle = wait_future(client.send_goal_async(Execute.Goal(action=action),
                                                feedback_callback=feedback), 10.0, "acceptance")
    return wait_future(handle.get_result_async(), 120.0, "execution").result


def test_impossible_actions_are_refused_with_their_code(execute):
    far = ManipulationAction(type=ManipulationAction.PICK, object_index=1,
                             contact_point=Point(x=2.0, y=0.0, z=0.7),
                             contact_normal=Vector3(z=1.0))
    assert run(execute, far).error_code == Execute.Result.NO_IK_SOLUTION
    missing = ManipulationAction(type=ManipulationAction.PICK, object_index=7)
    assert run(execute, missing).error_code == Execute.Result.INVALID_ACTION
    place = ManipulationAction(type=ManipulationAction.PLACE,
                               place_position=Point(x=0.55, y=0.0, z=0.64))
    result = run(execute, place)
    assert result.error_code == Execute.Result.INVALID_ACTION and "nothing held" in result.error_msg


def test_a_pick_grasps_and_lifts_the_object(execute, scene, ros_client):
    state, _ = scene
    domain = FetchDomain(scenario=SCENARIO)
    action = domain.sample_pick(state, FastRng(2), index=1)
    domain.close()
    assert action is not None
    truths: list[GroundTruth] = []
    ros_client.node.create_subscription(GroundTruth, "/sim/ground_truth", truths.append, LATCHED)
    feedback: list = []
    result = run(execute, action_to_msg(action), feedback.append)
    assert result.success, result.error_msg
    assert result.grasp_contact
    assert [f.feedback.stage for f in feedback][:1] == ["approach"]
    count = len(truths)
    wait_for(lambda: len(truths) > count, 10.0, "ground truth after the pick")
    assert truths[-1].held_object == 1
    real_z = state.objects[1].position[2] - ESTIMATE_ERROR
    assert truths[-1].objects[1].pose.position.z > real_z + 0.05
    assert not truths[-1].object_fallen
