"""The executor: turns planned PICK/PLACE actions into motion and runs the episode loop
(core: observation.py, motion.py, loop.py; ROS: node.py)."""
