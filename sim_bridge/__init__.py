"""The robot stand-in: a PyBullet world served over ROS (core: simulation.py; ROS: node.py)."""
