# The true simulated world state. Published only by sim_bridge on /sim/ground_truth for
# evaluation; no robot-side node (perception, belief, planner, executor) may read it.

std_msgs/Header header
string scenario
uint32 seed
ObjectState[] objects
# Index into objects of the object held by suction, or -1.
int32 held_object -1
# True when the target lies in the goal region.
bool target_in_goal
# True when an object has fallen (below the failure height).
bool object_fallen
