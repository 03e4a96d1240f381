"""Starting the pgp-fetch node graph: process supervision and the ROS environment."""
