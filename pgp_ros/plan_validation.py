"""Validation at the door for Plan goals: beliefs, joint states, histories, budgets.

Everything a goal carries is checked here and converted into the planning service's
PlanRequest; a malformed goal raises MessageRejected with its Plan error code.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pgp_interfaces.action import Plan
from pgp_interfaces.msg import Belief, ManipulationAction
from sensor_msgs.msg import JointState

from pgp_planner.domains.fetch.types import FetchAction, FetchObservation, FetchState, ObjectPose
from pgp_planner.plan_request import PlanRequest
from pgp_planner.pomcpow import History, ParticleBelief
from pgp_ros.fetch_msgs import action_from_msg, observation_from_msg, yaw_of
from pgp_ros.images import ImageFormatError
from pgp_ros.validation import JointLimits, MessageRejected

PLANNER_IMAGE_SIZE = (64, 64)


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _object_pose(obj, where: str) -> ObjectPose:
    code = Plan.Result
    p, q, s = obj.pose.position, obj.pose.orientation, obj.size
    if not _finite(p.x, p.y, p.z, q.x, q.y, q.z, q.w, s.x, s.y, s.z):
        raise MessageRejected(code.NON_FINITE_VALUE, f"{where}: non-finite pose or size")
    if abs(math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2) - 1.0) > 1e-3:
        raise MessageRejected(code.INVALID_BELIEF, f"{where}: orientation is not a unit quaternion")
    if min(s.x, s.y, s.z) <= 0.0:
        raise MessageRejected(code.INVALID_BELIEF, f"{where}: size must be positive")
    if not obj.class_name:
        raise MessageRejected(code.INVALID_BELIEF, f"{where}: empty class_name")
    return ObjectPose(class_name=obj.class_name, is_target=bool(obj.is_target),
                      position=np.array([p.x, p.y, p.z]), yaw=yaw_of(q),
                      size=np.array([s.x, s.y, s.z]))


def belief_particles(msg: Belief, joints: np.ndarray) -> ParticleBelief:
    """Check a Belief and turn it into FetchState particles at the observed joints."""
    code = Plan.Result
    if msg.header.frame_id != "world":
        raise MessageRejected(code.INVALID_BELIEF,
                              f"belief frame must be 'world', got {msg.header.frame_id!r}")
    if not msg.particles:
        raise MessageRejected(code.EMPTY_PARTICLES, "the belief has no particles")
    counts = {len(p.objects) for p in msg.particles}
    if len(counts) != 1 or 0 in counts:
        raise MessageRejected(code.INVALID_BELIEF,
                              f"every particle needs the same, positive number of objects; "
                              f"got counts {sorted(counts)}")
    states, weights = [], []
    for i, particle in enumerate(msg.particles):
        if not _finite(particle.weight):
            raise MessageRejected(code.NON_FINITE_VALUE, f"particle {i}: non-finite weight")
        if particle.weight < 0.0:
            raise MessageRejected(code.INVALID_BELIEF, f"particle {i}: negative weight")
        if not -1 <= particle.held_object < len(particle.objects):
            raise MessageRejected(code.INVALID_BELIEF,
                                  f"particle {i}: held_object {particle.held_object} out of range")
        objects = tuple(_object_pose(o, f"particle {i} object {j}")
                        for j, o in enumerate(particle.objects))
        states.append(FetchState(objects=objects, held=int(particle.held_object),
                                 joints=joints.copy()))
        weights.append(float(particle.weight))
    if sum(weights) <= 0.0:
        raise MessageRejected(code.INVALID_BELIEF, "particle weights sum to zero")
    return ParticleBelief(states, np.asarray(weights) / sum(weights))


def arm_joints(msg: JointState, limits: JointLimits) -> np.ndarray:
    """The arm's joint positions in the core's order, from a JointState."""
    code = Plan.Result.INVALID_JOINT_STATE
    names = list(msg.name)
    if sorted(names) != sorted(limits.names) or len(msg.position) != len(names):
        raise MessageRejected(code, f"joint_state must name exactly {list(limits.names)} "
                                    f"with one position each; got {names}")
    q = np.array([msg.position[names.index(n)] for n in limits.names], dtype=float)
    if not np.all(np.isfinite(q)):
        raise MessageRejected(code, "joint_state has a non-finite position")
    return q


def _observation(msg, where: str) -> FetchObservation:
    code = Plan.Result.INVALID_HISTORY
    for image, encoding in ((msg.rgb, "rgb8"), (msg.depth, "32FC1")):
        if image.encoding != encoding or (image.width, image.height) != PLANNER_IMAGE_SIZE:
            raise MessageRejected(
                code, f"{where}: planner observations are {PLANNER_IMAGE_SIZE[0]}x"
                      f"{PLANNER_IMAGE_SIZE[1]} {encoding}; got {image.width}x{image.height} "
                      f"{image.encoding!r}")
    try:
        return observation_from_msg(msg)
    except ImageFormatError as err:
        raise MessageRejected(code, f"{where}: {err}") from err


def _action(msg, where: str) -> FetchAction:
    code = Plan.Result.INVALID_HISTORY
    if msg.type not in (ManipulationAction.PICK, ManipulationAction.PLACE):
        raise MessageRejected(code, f"{where}: action type must be PICK (0) or PLACE (1)")
    values = [msg.contact_point.x, msg.contact_point.y, msg.contact_point.z,
              msg.contact_normal.x, msg.contact_normal.y, msg.contact_normal.z,
              msg.place_position.x, msg.place_position.y, msg.place_position.z,
              msg.place_dyaw, *msg.joint_goal]
    if not _finite(*values):
        raise MessageRejected(code, f"{where}: non-finite action value")
    return action_from_msg(msg)


def plan_request(goal: Plan.Goal, limits: JointLimits, max_simulations: int,
                 methods: Sequence[str]) -> PlanRequest:
    """Check a Plan goal completely and convert it for the planning service."""
    code = Plan.Result
    if goal.method not in methods:
        raise MessageRejected(code.UNKNOWN_METHOD,
                              f"unknown method {goal.method!r}; known: {', '.join(methods)}")
    if goal.num_simulations == 0:
        raise MessageRejected(code.ZERO_BUDGET, "num_simulations must be > 0")
    if goal.num_simulations > max_simulations:
        raise MessageRejected(code.ZERO_BUDGET,
                              f"num_simulations {goal.num_simulations} > {max_simulations}")
    deadline = goal.deadline.sec + goal.deadline.nanosec * 1e-9
    if deadline < 0:
        raise MessageRejected(code.ZERO_BUDGET, "deadline must be >= 0")
    joints = arm_joints(goal.joint_state, limits)
    belief = belief_particles(goal.belief, joints)
    observations = [_observation(goal.initial_observation, "initial_observation")]
    actions = []
    for i, step in enumerate(goal.history):
        actions.append(_action(step.action, f"history[{i}].action"))
        observations.append(_observation(step.observation, f"history[{i}].observation"))
    return PlanRequest(belief=belief, history=History(observations, actions),
                       num_simulations=int(goal.num_simulations),
                       deadline_s=deadline if deadline > 0 else None,
                       method=goal.method, seed=int(goal.seed))
