# What the robot observes after an action.

# Camera images: rgb8 colour and 32FC1 depth in metres, same size.
sensor_msgs/Image rgb
sensor_msgs/Image depth
# True when the suction cup reports contact with an object.
bool grasp_contact
