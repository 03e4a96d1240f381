"""ROS 2 bags of the node graph (rosbag2 layout, mcap storage) through ``rosbags``."""
