# A PICK or PLACE action of the suction-gripper robot.

uint8 PICK=0
uint8 PLACE=1
# PICK or PLACE.
uint8 type

# PICK: index of the grasped object in the belief particles' object lists; -1 for PLACE.
int32 object_index -1
# PICK: the suction contact point on the object's top face, world frame.
geometry_msgs/Point contact_point
# PICK: the outward surface normal at contact_point (unit vector, world frame).
geometry_msgs/Vector3 contact_normal

# PLACE: where the held object's centre goes (x, y in world frame; z is the support
# height the object is set down on).
geometry_msgs/Point place_position
# PLACE: change of the held object's yaw about world z, radians.
float64 place_dyaw

# Joint-space goal of the arm that realises the action (IK solution), radians; may be
# empty when the receiver should solve IK itself.
float64[] joint_goal
