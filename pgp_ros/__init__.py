"""ROS plumbing shared by the nodes: message conversion and validation at the door.

Nothing here holds algorithm code; it turns messages into plain numpy/dataclass values
and back, and rejects malformed messages with a reason.
"""
