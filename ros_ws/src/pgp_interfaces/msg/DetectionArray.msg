# All objects detected in one RGB-D frame.

# Stamp of the source image; frame_id is the frame the pose samples are expressed in.
std_msgs/Header header
Detection[] detections
