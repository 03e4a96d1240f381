"""QoS between rclpy and the bag's ``offered_qos_profiles`` (enum values are rmw's in both).

The recorder stores what the publishers offered; the player offers the same reliability,
durability and history depth again, so late-joining and best-effort subscribers behave
as they did live. Deadline, lifespan and liveliness are stored but not replayed.
"""

from __future__ import annotations

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

_NS = 1_000_000_000
DEFAULT_DEPTH = 10


def _time(duration: Duration) -> QosTime:
    return QosTime(duration.nanoseconds // _NS, duration.nanoseconds % _NS)


def to_bag_qos(profile: QoSProfile) -> Qos:
    """The bag form of an rclpy profile (as reported by get_publishers_info_by_topic)."""
    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=_time(profile.deadline),
        lifespan=_time(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=_time(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def replay_profile(offered: list[Qos]) -> QoSProfile:
    """The publisher profile for replaying a topic recorded with ``offered`` profiles."""
    if not offered:
        return QoSProfile(depth=DEFAULT_DEPTH)
    first = offered[0]
    reliable = first.reliability != QosReliability.BEST_EFFORT
    latched = first.durability == QosDurability.TRANSIENT_LOCAL
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(1, first.depth) if first.history == QosHistory.KEEP_LAST else DEFAULT_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
        liveliness=LivelinessPolicy.AUTOMATIC,
    )


def subscription_profile(offered: list[QoSProfile], depth: int = 100) -> QoSProfile:
    """A profile that matches every publisher of ``offered`` (what rosbag2 record does).

    Reliable only if all publishers are reliable (a reliable reader does not match a
    best-effort writer), transient-local only if all are, so latched messages arrive.
    """
    reliable = bool(offered) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
