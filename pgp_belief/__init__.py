"""pgp_belief: the perception-driven belief generator and particle filter of unknown-class
fetching (SPEC section 4). The core imports no rclpy; node.py adapts it to ROS."""
