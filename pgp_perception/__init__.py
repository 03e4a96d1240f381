"""pgp_perception: Mask R-CNN with Monte-Carlo dropout for p(c | o) and per-class PointNet
pose estimators for p(q | c, o), trained from scratch on synthetic renders of pgp_world.

The core modules import no rclpy; node.py adapts them to ROS.
"""
