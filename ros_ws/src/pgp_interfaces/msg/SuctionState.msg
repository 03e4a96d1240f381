# The suction cup as the robot senses it. Published by sim_bridge on /suction/state.

std_msgs/Header header
# True when the cup touches an object (the grasp-contact bit of observations).
bool grasp_contact
# True when an object is held by the cup.
bool holding
