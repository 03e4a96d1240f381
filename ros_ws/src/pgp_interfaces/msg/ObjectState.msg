# One object in a hypothesised (or, on /sim/ground_truth, the true) world state.

# Stable object name within the scene, e.g. "object_0".
string name
# Class name, e.g. "target", "non_target", "hammer", "box".
string class_name
# True for the classes the robot must fetch (red), false for non-targets (green).
bool is_target
# Pose of the object frame (bounding-box centre) in the enclosing message's frame.
geometry_msgs/Pose pose
# Bounding-box size along the object's x, y, z axes, metres.
geometry_msgs/Vector3 size
