# What perception believes about one detected object: a distribution over its class,
# p(c | o), and samples of its pose given each class, p(q | c, o).

# Candidate class names, e.g. "hammer", "drill", "driver", "box", "target", "non_target".
string[] class_names
# p(c | o) for each entry of class_names; sums to 1.
float64[] class_probabilities

# Pose samples in header.frame_id of the enclosing DetectionArray (object frame origin =
# centre of its bounding box, z up).
geometry_msgs/Pose[] pose_samples
# For each pose sample, the index into class_names of the class it was sampled for.
uint32[] pose_sample_class
# For each pose sample, its relative weight (unnormalised, >= 0).
float64[] pose_sample_weights
